"""``hil serve``'s summary after a Brain stops: the MCU's watchdog FAULT and the fall are said to
come after the Brain's last frame (it read 'FELL ... FAULT' as if the bench had failed)."""
import uuid

import can

import dbc
from controllers.champion import BUNDLED_HIL, bundled_champion_path, load_controller
from hil.brain.runtime import PostureBrain
from hil.cli.serve import format_robot_line
from hil.robot import build_robot
from hil.serving import robot_status
from hil.world import drop_world, get_world

MS = 1_000_000


def test_a_watchdog_fault_after_the_brain_left_says_so():
    channel = f"serve-left-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, 0)
    bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
    try:
        robot = build_robot(world, "posture_leg", seed=0)
        robot.plant.held = True                          # on its stand until START, as hil serve does
        controller, _ = load_controller(bundled_champion_path(BUNDLED_HIL))
        brain = PostureBrain(bus, controller, dbc.load(), clock=lambda: bus.sim_time_s)
        brain.start()
        brain.run(0.3)
        while_running = robot_status(robot, world.scheduler.now_ns)
        assert "the Brain left" not in format_robot_line(while_running)
        world.scheduler.run_for(3000 * MS)               # the Brain is gone for 3 s
        status = robot_status(robot, world.scheduler.now_ns)
    finally:
        bus.shutdown()
        drop_world(channel)
    mcu = status["mcus"]["MCU_LEFT_LEG"]
    assert mcu["state"] == "FAULT" and mcu["watchdog_fault"] and mcu["fault_names"] == ["Watchdog"]
    assert 0.29 <= mcu["last_feed_at_s"] <= 0.31 and mcu["silent_for_s"] > 2.9
    line = format_robot_line(status)
    assert (f"MCU_LEFT_LEG FAULT (watchdog) 50 ms after the last Sync/Setpoint at {mcu['last_feed_at_s']:.3f} s: "
            "the Brain left") in line
    assert status["released_at_s"] is not None and status["fell_at_s"] is not None
    fell_after_s = status["released_at_s"] + status["fell_at_s"] - mcu["last_feed_at_s"]
    assert fell_after_s > 0
    assert f"({fell_after_s:.3f} s after the Brain's last frame: it fell once the Brain left)" in line


def test_other_faults_are_named_not_only_a_bit_mask():
    status = {"name": "posture_leg", "released_at_s": 3.966, "fell_at_s": 1.206, "fallen": True, "stand": {},
              "mcus": {"MCU_LEFT_LEG": {"state": "FAULT", "faults": 4, "watchdog_trips": 0, "eeprom_error": False,
                                        "watchdog_fault": False, "fault_names": ["Overcurrent"], "watchdog_ms": 50.0,
                                        "last_feed_at_s": 5.3, "silent_for_s": 0.01}}}
    line = format_robot_line(status)
    assert "MCU_LEFT_LEG FAULT (Overcurrent) (faults 0x4" in line and "the Brain left" not in line
