"""``hil brain`` says why the MCU faulted: a FAULT that came during the run is reported as such
(not as a stale one to clear with --clear-fault), and in realtime the foot frames' arrival is timed
on the wall clock against their DBC cycle, so a Brain held up says so at once and at the end."""
import json
import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

import dbc
from hil.bus import Frame
from hil.cli import main
from hil.robot import build_robot
from hil.world import drop_world, get_world
from mcu_emulator import State

from _socketcand_helpers import require_realtime, served, wait_for

MS = 1_000_000


def test_a_fault_during_the_run_is_not_reported_as_one_to_clear(capsys):
    """Lockstep: an EStop 300 ms into the Brain's run faults the MCU it had started."""
    channel = f"brain-late-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, 0)
    try:
        build_robot(world, "posture_leg", seed=0)
        estop = dbc.load().get_message_by_name("EStop")
        node = world.bus.attach("estop-button")
        world.scheduler.call_at(300 * MS, lambda: node.send(Frame(estop.frame_id, estop.encode({"Engage": 1}))))
        assert main(["brain", "--duration", "0.5", "--json", "-i", "hilsim", "-c", channel]) == 1   # ended in FAULT
        r = json.loads(capsys.readouterr().out)
        assert r["mcu_state"] == State.FAULT and r["mcu_was_operational"]
        assert r["warning"] == "the MCU went to FAULT (Fault_EStop) during the run"
        assert "arrivals" not in r           # lockstep: no wall clock, nothing to time
    finally:
        drop_world(channel)


@pytest.mark.realtime
@pytest.mark.timeout(240)
def test_a_brain_held_up_says_its_frames_came_late_and_why_the_watchdog_tripped():
    """The Brain (its own process) is stopped for 0.5 s of wall time while it drives the served
    leg: the served MCU's 50 ms watchdog trips; the Brain says on stderr, as soon as it runs again,
    that the foot frames came late, and its final warning names them."""
    with served(robot="posture_leg") as ts:
        require_realtime(ts)
        firmware = ts.service.robot.mcus[0].firmware
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        brain = subprocess.Popen(
            [sys.executable, "-m", "hil", "brain", "--duration", "4", "--json", "-i", "socketcand", "-c", "hil0",
             "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            # imports and connecting take seconds under load; the leg leaves its stand at the START
            # (its watchdog may trip soon after on a loaded machine: the state alone may be missed)
            stand = ts.service.robot.stand
            assert wait_for(lambda: ts.call(lambda: stand.released_at_ns) is not None, timeout_s=120), \
                "the Brain never started the MCU"
            time.sleep(0.2)
            brain.send_signal(signal.SIGSTOP)
            time.sleep(0.5)
            brain.send_signal(signal.SIGCONT)
            out, err = brain.communicate(timeout=60)
        finally:
            if brain.poll() is None:
                brain.kill()
                brain.communicate()
        trips = ts.call(lambda: firmware.watchdog_trips)
        effective_rate = ts.call(lambda: ts.service.runner.report().effective_rate)
    if not trips and effective_rate < 0.2:
        pytest.skip(f"the served simulation ran at {effective_rate:.2f}x real time: too slow for the "
                    f"50 ms watchdog to see the Brain's 0.5 s stop")
    r = json.loads(out)
    late = [line for line in err.splitlines() if line.startswith("hil brain: LeftFoot_Corners arrived ")]
    assert late, err
    assert r["arrivals"]["LeftFoot_Corners"]["late"] >= 1
    assert r["arrivals"]["LeftFoot_Corners"]["max_gap_ms"] >= 400
    assert r["arrivals"]["LeftFoot_Corners"]["cycle_ms"] == 5.0
    assert trips >= 1 and r["mcu_state"] == State.FAULT
    assert r["warning"].startswith("the MCU went to FAULT (Fault_Watchdog) during the run; frames arrived late: "
                                   "LeftFoot_Corners ")
