"""``hil brain`` in realtime over python-can's socketcand client against the served posture_leg."""
import json

import pytest

from hil.cli import main

from _socketcand_helpers import served

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


def test_brain_drives_the_served_leg_over_socketcand(capsys):
    with served(robot="posture_leg") as ts:
        rc = main(["brain", "--duration", "1.0", "--json", "-i", "socketcand", "-c", "hil0",
                   "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}"])
    out, err = capsys.readouterr()
    r = json.loads(out)
    assert rc == (0 if r["mcu_state"] == 2 else 1), err    # exit 1 when it ends in FAULT
    assert r["bus"] == "socketcand hil0"
    # 1 kHz corner frames for ~1 s of wall time; the server shares this process (and the GIL)
    # one setpoint per Corners frame, except those that came before the first JointState (the
    # ankle-pot controller waits for it; where the client joins the stream decides how many)
    assert r["corner_frames"] > 300
    assert r["setpoints_sent"] + r["waiting_for_pots"] >= r["corner_frames"]
    assert r["waiting_for_pots"] <= 2
    assert r["mcu_state"] in (2, 3)      # started (OPERATIONAL), or FAULT if realtime fell behind


def test_brain_reports_what_it_did_when_the_server_goes_away(capsys):
    import threading
    import time
    from mcu_emulator import State

    def stop_once_the_brain_drives(ts):
        deadline = time.monotonic() + 30.0
        firmware = ts.service.robot.mcus[0].firmware
        # the Brain's NMT START has arrived (FAULT too, should its watchdog have tripped already)
        while (ts.call(lambda: firmware.state) in (State.BOOT, State.PRE_OPERATIONAL)
               and time.monotonic() < deadline):
            time.sleep(0.02)
        time.sleep(0.3)
        ts.stop()                                    # the server stops under the running Brain

    with served(robot="posture_leg") as ts:
        threading.Thread(target=stop_once_the_brain_drives, args=(ts,), daemon=True).start()
        rc = main(["brain", "--duration", "10", "--json", "-i", "socketcand", "-c", "hil0",
                   "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}"])
    out, _ = capsys.readouterr()
    assert rc == 1
    r = json.loads(out)                               # the statistics, not a bare error line
    assert r["steps"] > 50 and r["corner_frames"] > 50
    assert r["warning"].startswith(f"the bus connection was lost after {r['steps']} controller steps")
    assert "\n" not in r["warning"]                  # one line (python-can's message carries a traceback)
