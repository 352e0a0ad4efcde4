"""A second Brain on a robot the first one left: the MCU's watchdog faulted it, and only an NMT
CLEAR_FAULT (``hil brain --clear-fault``) brings it back (lockstep, in-process)."""
import uuid

import can

import dbc
from controllers.champion import BUNDLED_HIL, bundled_champion_path, load_controller
from hil.brain.runtime import PostureBrain
from hil.robot import build_robot, load_robot_spec
from hil.world import drop_world, get_world

FAULT, OPERATIONAL = 3, 2


def test_a_brain_after_a_watchdog_fault_needs_clear_fault():
    channel = f"brain-restart-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, 0)
    bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
    try:
        robot = build_robot(world, load_robot_spec("posture_leg"), seed=0)
        stats = []
        for clear_fault in (False, False, True):
            controller, _ = load_controller(bundled_champion_path(BUNDLED_HIL))
            brain = PostureBrain(bus, controller, dbc.load(), clock=lambda: bus.sim_time_s)
            brain.start(clear_fault=clear_fault)
            stats.append(brain.run(0.2))
            world.scheduler.run_for(100_000_000)      # no Brain for 100 ms: the 50 ms watchdog trips
        first, again, cleared = stats
        assert first.mcu_state == OPERATIONAL and first.setpoints_sent > 150
        # START does not leave FAULT: the second Brain's setpoints are ignored
        assert again.mcu_state == FAULT and again.mcu_faults.get("Fault_Watchdog") == 1
        assert cleared.mcu_state == OPERATIONAL and cleared.mcu_faults == {}
        # after the first Brain, and after the third (the second never got the MCU out of FAULT)
        assert robot.mcus[0].firmware.watchdog_trips == 2
    finally:
        bus.shutdown()
        drop_world(channel)


def test_hil_brain_warns_of_a_faulted_mcu_and_clears_it_on_request(capsys):
    import json
    from hil.cli import main
    channel = f"brain-restart-cli-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, 0)
    try:
        build_robot(world, load_robot_spec("posture_leg"), seed=0)
        results = []
        codes = []
        for extra in ([], [], ["--clear-fault"]):
            codes.append(main(["brain", "--duration", "0.2", "--json", "-i", "hilsim", "-c", channel, *extra]))
            results.append(json.loads(capsys.readouterr().out))
            world.scheduler.run_for(100_000_000)      # no Brain for 100 ms: the watchdog trips
        first, again, cleared = results
        assert first["mcu_state"] == OPERATIONAL and "warning" not in first
        assert again["mcu_state"] == FAULT
        assert again["warning"] == ("the MCU is in FAULT (Fault_Watchdog) and ignores setpoints; "
                                    "--clear-fault clears it at start")
        assert cleared["mcu_state"] == OPERATIONAL and "warning" not in cleared
        assert codes == [0, 1, 0]      # the run that ended with the MCU in FAULT fails
    finally:
        drop_world(channel)
