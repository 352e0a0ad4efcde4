"""Robot wiring: robot files (TOML) -> MCU firmware, PDUs, actuators, sensors and plant on a bus.

    from hil.world import get_world
    from hil.robot import build_robot, load_robot_spec
    robot = build_robot(get_world("hil0"), "posture_leg", seed=0)

    from hil.robot import Twin                     # n robots of the same file, the bus's transport
    twin = Twin("posture_leg", 1000, seed=0)
"""
from hil.robot.spec import (BusSpec, ChannelSpec, McuSpec, PairSpec, PlantSpec, RobotSpec, bundled_robots,
                            load_robot_spec, parse_robot, robot_path)
from hil.robot.twin import Twin
from hil.robot.wiring import McuUnit, Robot, build_robot, position_setpoint_frames

__all__ = ["BusSpec", "ChannelSpec", "McuSpec", "PairSpec", "PlantSpec", "RobotSpec", "bundled_robots",
           "load_robot_spec", "parse_robot", "robot_path", "McuUnit", "Robot", "build_robot",
           "position_setpoint_frames", "Twin"]
