"""A stalled ankle motor at 95 % duty: the firmware's overcurrent fault, or with the current limit
raised, the LMD18200's thermal flag, derating and a thermal fault; never more current than the
bridge carries."""
import tomllib

import numpy as np
import pytest

import dbc
from hil.bus import Frame
from hil.robot import build_robot, parse_robot, robot_path
from hil.world import get_world
from mcu_emulator.firmware import FAULT_OVERCURRENT, FAULT_THERMAL
from mcu_emulator.state_machine import State

MS = 1_000_000


def _stalled_rig(channel, spec="posture_leg", current_limit_a=None):
    world = get_world(channel, 1_000_000, 0)
    robot = build_robot(world, spec, seed=0)
    robot.plant.step = lambda: None                  # the joint is blocked: the plant never moves
    robot.plant.joint_velocities_rad_s[:] = 0.0
    db = dbc.load()
    brain = world.bus.attach("brain")
    if current_limit_a is not None:
        from hil.benchlib.protocol import parameter_write_frame
        for ch in (0, 1):                            # SDO writes of CURRENT_LIMIT_A (pre-operational)
            brain.send(Frame(*parameter_write_frame(db, "LeftLeg", "CURRENT_LIMIT_A", ch, current_limit_a)))
            world.scheduler.run_for(MS)
    nmt = db.get_message_by_name("Nmt")
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
    sp = db.get_message_by_name("LeftLeg_Setpoint0")
    frame = Frame(sp.frame_id, sp.encode({"Mode": 1, "AnklePitch_Duty": 95.0, "AnkleRoll_Duty": 0.0}))
    peak = {"a": 0.0, "tj": 0.0}

    def watch(t_ns):
        peak["a"] = max(peak["a"], float(np.abs(robot.bank_state.motor_current_a).max()))
        peak["tj"] = max(peak["tj"], float(robot.bank_state.junction_temperature_c.max()))
    robot.on_step.append(watch)
    return world, robot, brain, frame, peak


def _drive_until_fault(world, robot, brain, frame, max_ms):
    fw = robot.mcus[0].firmware
    for k in range(max_ms):
        brain.send(frame)
        world.scheduler.run_for(MS)
        if fw.state == State.FAULT:
            return k
    raise AssertionError("no fault")


def test_default_current_limit_faults_on_overcurrent():
    world, robot, brain, frame, peak = _stalled_rig("stall-oc")
    _drive_until_fault(world, robot, brain, frame, 200)
    fw = robot.mcus[0].firmware
    assert fw.faults & FAULT_OVERCURRENT and not fw.faults & FAULT_THERMAL
    assert peak["a"] < 10.0                            # below the LMD18200's overcurrent shutdown
    assert fw.outputs.brake == [True, True]


@pytest.mark.slow
def test_without_heatsink_the_bridge_heats_to_its_flag_and_the_firmware_faults_thermal():
    doc = tomllib.loads(robot_path("posture_leg").read_text())
    # a PDU mounted without its heatsink: bare TO-220 tab (~2 J/degC) and ~30 degC/W to the air
    doc["actuator"]["ankle"]["bridge"] = {"case_heat_capacity_j_per_c": 2.0,
                                          "thermal_resistance_case_ambient_c_per_w": 30.0}
    spec = parse_robot(doc, "no_heatsink.toml")
    world, robot, brain, frame, peak = _stalled_rig("stall-th", spec, current_limit_a=10.0)
    k = _drive_until_fault(world, robot, brain, frame, 30_000)
    fw = robot.mcus[0].firmware
    assert fw.faults & FAULT_THERMAL and not fw.faults & FAULT_OVERCURRENT
    assert 145.0 <= peak["tj"] < 170.0                 # the flag (145 degC) came, shutdown (170) did not
    assert peak["a"] < 10.0
    assert 1_000 < k < 30_000
