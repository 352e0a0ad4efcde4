"""While the firmware's current ISR is passive (``Firmware.passive_current_limits_a``: no torque
loop runs) the wiring runs the electrical sub-steps in one compiled call, up to a reading over a
current limit or a sub-step that needs the bank's scalar path. The robot must end exactly where
the ISR after every sub-step takes it: same frames on the wire (time, ID, bytes), same plant,
drive and firmware state — standing in POSITION mode, and stalled in DUTY mode (readings over the
limit, derating, fault; and with the bridge's own overcurrent cycling, the hand-over mid-period)."""
import tomllib

import numpy as np
import pytest

import dbc
from hil.bus import Frame
from hil.robot import build_robot, parse_robot, position_setpoint_frames, robot_path
from hil.world import drop_world, get_world
from mcu_emulator.firmware import FAULT_OVERCURRENT, Firmware
from sim.biped import JOINT_NAMES, standing_pose_rad

MS = 1_000_000


def _run(monkeypatch, batched: bool, scenario: str, channel: str):
    if not batched:    # the ISR after every sub-step: the path taken while a torque loop runs
        monkeypatch.setattr(Firmware, "passive_current_limits_a", lambda self: None)
    world = get_world(channel, 1_000_000, 0)
    wire = []
    world.bus.taps.append(lambda kind, frame, t_ns, sender: wire.append((kind, t_ns, frame.can_id, frame.data)))
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    nmt = db.get_message_by_name("Nmt")
    try:
        if scenario == "biped15 standing":
            robot = build_robot(world, "biped15", seed=3)
            brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
            frames = position_setpoint_frames(db, robot.spec, dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3)))))
            for k in range(300):
                if k % 5 == 0:
                    for f in frames:
                        brain.send(f)
                world.scheduler.run_for(MS)
        else:   # posture_leg ankle blocked at 95 % duty: readings over the limit, derating, fault
            spec = "posture_leg"
            if scenario == "posture_leg stalled, bridge trips":
                # the LMD18200 trips at 7 A: the kernel hands sub-steps to the Python path mid-period
                doc = tomllib.loads(robot_path("posture_leg").read_text())
                doc["actuator"]["ankle"]["bridge"] = {"overcurrent_threshold_a": 7.0}
                spec = parse_robot(doc, "bridge_trips.toml")
            robot = build_robot(world, spec, seed=3)
            robot.plant.step = lambda: None
            robot.plant.joint_velocities_rad_s[:] = 0.0
            brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
            sp = db.get_message_by_name("LeftLeg_Setpoint0")
            frame = Frame(sp.frame_id, sp.encode({"Mode": 1, "AnklePitch_Duty": 95.0, "AnkleRoll_Duty": 0.0}))
            for _ in range(200):
                brain.send(frame)
                world.scheduler.run_for(MS)
            assert robot.mcus[0].firmware.faults & FAULT_OVERCURRENT or scenario.endswith("trips")
        state = robot.bank_state
        return (wire, robot.plant.joint_angles_rad.copy(), state.motor_current_a.copy(),
                state.junction_temperature_c.copy(), [u.firmware.motor_currents_a() for u in robot.mcus],
                [u.firmware.duty_pct() for u in robot.mcus])
    finally:
        drop_world(channel)
        monkeypatch.undo()


@pytest.mark.parametrize("scenario", ["biped15 standing", "posture_leg stalled", "posture_leg stalled, bridge trips"])
def test_batched_sub_steps_match_the_isr_after_every_sub_step(monkeypatch, scenario):
    batched = _run(monkeypatch, True, scenario, f"batched-{scenario}")
    each = _run(monkeypatch, False, scenario, f"each-{scenario}")
    wire_b, wire_e = batched[0], each[0]
    assert len(wire_b) > 100
    assert wire_b == wire_e
    for b, e in zip(batched[1:4], each[1:4]):
        np.testing.assert_array_equal(b, e)
    assert batched[4:] == each[4:]      # the firmware's last current readings and duties, per MCU
