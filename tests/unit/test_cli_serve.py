"""``hil serve``: one-line errors with exit 2 for bad arguments; a short realtime run with a log."""
import json
import socket

import can
import pytest

import dbc
from hil.cli import main
from hil.cli.serve import parse_host_port


@pytest.mark.parametrize("argv, text", [
    (["--socketcand", "nonsense"], "--socketcand: expected HOST:PORT"),
    (["--socketcand", "127.0.0.1:99999"], "--socketcand: expected HOST:PORT"),
    (["--socketcand", "0.0.0.0:0"], "add --allow-remote"),
    (["--duration", "0"], "--duration"),
    (["--rate", "-1"], "--rate"),
    (["--bridge-interface", "virtual"], "go together"),
    (["--bridge-bitrate", "500000"], "--bridge-bitrate needs"),
    (["--robot", "biped", "--socketcand", "127.0.0.1:0"], "--robot"),
    (["--log", "out.nope", "--socketcand", "127.0.0.1:0"], "out.nope"),
    (["--eeprom-dir", "eeprom"], "--eeprom-dir needs --robot"),
    (["--robot", "posture_leg", "--eeprom-dir", "a-file/eeprom"], "--eeprom-dir a-file/eeprom"),
])
def test_bad_arguments_are_one_line_errors(argv, text, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("not a directory")
    assert main(["serve", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hil serve: error:") and text in err[0], err


def test_port_in_use_is_a_one_line_error(capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["serve", "--socketcand", f"127.0.0.1:{port}", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("hil serve: error: --socketcand 127.0.0.1:") and "cannot listen" in err[-1]


def test_host_port_forms():
    assert parse_host_port("127.0.0.1:29536") == ("127.0.0.1", 29536)
    assert parse_host_port("[::1]:0") == ("::1", 0)
    assert parse_host_port("localhost:1") == ("localhost", 1)


@pytest.mark.realtime
@pytest.mark.timeout(30)
def test_short_serve_writes_a_summary_and_a_log(capsys, tmp_path):
    log = tmp_path / "serve.asc"
    assert main(["serve", "--socketcand", "127.0.0.1:0", "--duration", "0.35", "--rate", "2",
                 "--log", str(log), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["sim_s"] == pytest.approx(0.35)
    assert summary["realtime"]["rate"] == 2.0
    assert summary["log"]["frames"] == 4          # heartbeats at 0, 0.1, 0.2, 0.3 s
    frames = list(can.LogReader(str(log)))
    assert [m.arbitration_id for m in frames] == [dbc.load().get_message_by_name("LeftLeg_Status").frame_id] * 4


@pytest.mark.realtime
@pytest.mark.timeout(120)
def test_eeprom_dir_reaches_the_served_mcus(capsys, tmp_path):
    (tmp_path / "MCU_LEFT_LEG.eeprom").write_bytes(b"not an EEPROM image")
    assert main(["serve", "--socketcand", "127.0.0.1:0", "--duration", "0.05", "--robot", "posture_leg",
                 "--eeprom-dir", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["robot"]["mcus"]["MCU_LEFT_LEG"]["eeprom_error"] is True   # it read that file


@pytest.mark.realtime
def test_allow_remote_says_what_it_opens_at_start():
    """--allow-remote prints, at start, the bound address and that there is no authentication
    (bound here to loopback: the warning is the same whatever the address)."""
    import subprocess
    import sys
    done = subprocess.run([sys.executable, "-m", "hil", "serve", "--socketcand", "127.0.0.1:0", "--allow-remote",
                           "--duration", "0.2"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    line = next(x for x in done.stderr.splitlines() if "--allow-remote" in x)
    assert "no authentication" in line and "E-stop" in line and "127.0.0.1:" in line
    quiet = subprocess.run([sys.executable, "-m", "hil", "serve", "--socketcand", "127.0.0.1:0", "--duration", "0.2"],
                           capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and "no authentication" not in quiet.stderr
