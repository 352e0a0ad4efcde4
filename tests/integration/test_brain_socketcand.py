"""``hil brain`` in realtime over python-can's socketcand client against the served posture_leg."""
import json

import pytest

from hil.cli import main

from _socketcand_helpers import require_realtime, served

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(90)]


def test_brain_drives_the_served_leg_over_socketcand(capsys):
    with served(robot="posture_leg") as ts:
        require_realtime(ts)
        rc = main(["brain", "--duration", "2.0", "--json", "-i", "socketcand", "-c", "hil0",
                   "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}"])
        released = ts.call(lambda: ts.service.robot_status()["released_at_s"])
    out, err = capsys.readouterr()
    r = json.loads(out)
    assert rc == (0 if r["mcu_state"] == 2 else 1), err    # exit 1 when it ends in FAULT
    assert r["bus"] == "socketcand hil0"
    # the Brain's NMT START reached the served MCU: it left its stand (the server's own record)
    assert released is not None
    # corner frames flow: 1 kHz for 2 s of wall time, of which a Brain sharing this process (and
    # the GIL) with the server on a loaded machine reads from ~130 (measured at load average 12
    # on 2 cores) to ~2000 (how many is the benchmarks' business); one setpoint per Corners frame,
    # except those before the first JointState (the ankle-pot controller waits for it)
    assert r["corner_frames"] > 50
    assert r["setpoints_sent"] + r["waiting_for_pots"] >= r["corner_frames"]
    assert r["waiting_for_pots"] <= 2
    # its Status said so (sent at once on the change): started, and FAULT only if it fell behind
    assert r["mcu_was_operational"] and r["mcu_state"] in (2, 3)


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
        require_realtime(ts)
        threading.Thread(target=stop_once_the_brain_drives, args=(ts,), daemon=True).start()
        rc = main(["brain", "--duration", "10", "--json", "-i", "socketcand", "-c", "hil0",
                   "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}"])
    out, _ = capsys.readouterr()
    assert rc == 1
    r = json.loads(out)                               # the statistics, not a bare error line
    assert r["steps"] > 50 and r["corner_frames"] > 50
    assert r["warning"].startswith(f"the bus connection was lost after {r['steps']} controller steps")
    assert "\n" not in r["warning"]                  # one line (python-can's message carries a traceback)
