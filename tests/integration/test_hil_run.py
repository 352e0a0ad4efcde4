"""``hil run``: the whole posture experiment over the simulated bus, its outputs and bad input."""
import json

import can
import pytest

from hil.cli import main


def _run(capsys, *argv):
    code = main(["run", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_hil_run_reports_logs_and_plots(tmp_path, capsys):
    log, png = tmp_path / "run.blf", tmp_path / "run.png"
    code, out, _ = _run(capsys, "--duration", "0.3", "--seed", "2", "--json", "--log", str(log), "--plot", str(png))
    assert code == 0
    s = json.loads(out)
    for key in ("balanced", "duration_s", "mean_abs_deviation_deg", "max_abs_deviation_deg",
                "bus_load_percent", "frames", "realtime_factor"):
        assert key in s
    assert s["duration_s"] == pytest.approx(0.3)
    # 1 kHz Sync, setpoint, joint state and corners (posture_leg.toml): ~4 frames per ms
    assert 4 * 290 <= s["frames"] <= 4 * 310 + 20
    assert 30 < s["bus_load_percent"] < 50
    assert s["brain"]["corner_frames"] >= 295 and s["brain"]["missing_frames"] == 0
    with can.BLFReader(str(log)) as reader:
        assert sum(1 for _ in reader) == s["frames"]
    assert png.stat().st_size > 10_000


def test_hil_run_is_deterministic(tmp_path, capsys):
    runs, logs = [], []
    for i in range(2):
        logs.append(tmp_path / f"run{i}.log")
        code, out, _ = _run(capsys, "--duration", "0.2", "--seed", "7", "--json", "--log", str(logs[-1]))
        assert code == 0
        s = json.loads(out)
        for volatile in ("realtime_factor", "wall_s"):
            s.pop(volatile)
        s.pop("log")
        runs.append(s)
    assert runs[0] == runs[1]
    # the log names a fixed channel, not the run's private in-process bus: same seed, same bytes
    assert logs[0].read_bytes() == logs[1].read_bytes()
    assert " hil-run " in logs[0].read_text().splitlines()[0]


@pytest.mark.parametrize("argv, message", [
    (["--duration", "-1"], "--duration must be a positive"),
    (["--controller", "/nonexistent/champion.json"], "--controller /nonexistent/champion.json"),
    (["--robot", "biped15"], "needs a posture plant"),
    (["--plot", "out.jpg"], "expected a .png"),
])
def test_hil_run_bad_input_is_one_line(capsys, argv, message):
    code, _, err = _run(capsys, *argv)
    assert code == 2
    assert message in err and err.count("\n") == 1


def test_hil_run_rejects_a_controller_of_the_wrong_schema(tmp_path, capsys):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"schema": "something-else", "schema_version": 9}))
    code, _, err = _run(capsys, "--controller", str(bad))
    assert code == 2 and err.count("\n") == 1


def test_brain_runs_of_odd_lengths_end(tmp_path):
    """Float seconds over an integer-ns clock: remainders below 1 ns must not spin forever."""
    import dbc
    from controllers.champion import bundled_champion_path, load_controller
    from hil.brain.runtime import PostureBrain
    from hil.robot import build_robot
    from hil.world import get_world
    world = get_world("odd", 1_000_000, 0)
    build_robot(world, "posture_leg", seed=0)
    bus = can.Bus(interface="hilsim", channel="odd")
    controller, _ = load_controller(bundled_champion_path())
    brain = PostureBrain(bus, controller, dbc.load(), clock=lambda: bus.sim_time_s)
    brain.start()
    for _ in range(7):
        brain.run(0.1)
        brain.run(1e-3 / 3)
    assert abs(bus.sim_time_s - 0.7 - 7e-3 / 3) < 1e-6
    bus.shutdown()


@pytest.mark.realtime
def test_a_terminated_run_keeps_every_frame_it_logged(tmp_path):
    import signal
    import subprocess
    import sys
    import time
    log = tmp_path / "run.asc"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "run", "--duration", "60", "--log", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while (not log.exists() or log.stat().st_size < 200_000) and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    text = log.read_text()
    assert text.rstrip().endswith("End TriggerBlock")       # closed, not cut off
    frames = list(can.ASCReader(str(log)))
    assert len(frames) > 1000
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)


def test_hil_run_keeps_eeproms_in_eeprom_dir_and_reports_a_bad_one(tmp_path, capsys):
    from mcu_emulator import eeprom
    from mcu_emulator.config import CHANNEL_FIELDS, ChannelTunables
    values = [{f: getattr(ChannelTunables(), f) for f in CHANNEL_FIELDS} for _ in range(2)]
    good = eeprom.encode_image(values, 50.0)
    (tmp_path / "MCU_LEFT_LEG.eeprom").write_bytes(good)
    code, out, _ = _run(capsys, "--duration", "0.05", "--json", "--eeprom-dir", str(tmp_path))
    assert code == 0 and json.loads(out)["mcus"]["MCU_LEFT_LEG"]["eeprom_error"] is False
    (tmp_path / "MCU_LEFT_LEG.eeprom").write_bytes(good[:-1])
    code, out, _ = _run(capsys, "--duration", "0.05", "--eeprom-dir", str(tmp_path))
    assert code == 0 and "warning: MCU_LEFT_LEG: EEPROM unreadable or corrupt" in out
    code, out, err = _run(capsys, "--duration", "0.05", "--eeprom-dir", str(tmp_path / "MCU_LEFT_LEG.eeprom"))
    assert code == 2 and err.startswith("hil run: error: --eeprom-dir")
