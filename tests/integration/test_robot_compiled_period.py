"""The robot's compiled control period (every MCU's firmware kernels, mcu_emulator.core, with the
actuator bank in hil.robot.kernels.drive_period, handing sub-steps that need the bank's scalar path
back to Python) reproduces, bit for bit, what the firmware in plain Python did before it was
compiled (commit 049607c): the plant, the drive and the firmware's state, and the frames on the
wire (kind, time, ID, bytes; re-recorded with the CiA 301 protocol, see RECORDED), through the protection paths — biped15 standing and after its
setpoints stop (watchdog), posture_leg stalled at 95 % duty (overcurrent derate, leaky bucket,
fault), the same with the bridge's own 7 A trip (the scalar path mid-period), and TORQUE mode
free and stalled (the 10 kHz current loop). The digests were recorded with the Python firmware."""
import hashlib
import tomllib

import numpy as np
import pytest

import dbc
from hil.bus import Frame
from hil.robot import build_robot, parse_robot, position_setpoint_frames, robot_path
from hil.world import drop_world, get_world
from sim.biped import JOINT_NAMES, standing_pose_rad

MS = 1_000_000
# scenario -> (frames on the wire, digest of the wire, digest of the plant, drive and firmware
# state, MCU states, MCU faults). The state digests are the Python firmware's (commit 049607c);
# the wire digests were re-recorded when the protocol moved to CiA 301 IDs: the same frames with
# the same bytes under their new IDs, plus the CANopen heartbeats (a boot-up one, then every
# 100 ms) and EMCYs, which delay some frames by up to 0.36 ms; the state digests did not change.
RECORDED = {
    "biped15 standing": (1551, "f2ca0b8f27c1f3de", "bda3dc08669bcb33", [2, 2, 2], [0, 0, 0]),
    "biped15 watchdog": (1397, "4e6d6dbf8aedccdc", "fd3928ed216ad545", [3, 3, 3], [1, 1, 1]),
    "posture_leg stalled": (941, "a561351679af3501", "753e36ee310a889c", [3], [4]),
    "posture_leg stalled, bridge trips": (939, "c8ef496c8704cfaa", "a59606dd9e076708", [2], [0]),
    "posture_leg torque": (939, "54af100803d2525c", "a2ce1a17234bdf8a", [2], [0]),
    "posture_leg torque stalled": (939, "d2081ca271b556b3", "5ffcef7bcb274d90", [2], [0]),
}


def run(scenario: str, channel: str, keep_wire: list | None = None):
    world = get_world(channel, 1_000_000, 0)
    wire = []
    world.bus.taps.append(lambda kind, frame, t_ns, sender: wire.append((kind, t_ns, frame.can_id, bytes(frame.data))))
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    nmt = db.get_message_by_name("Nmt")
    try:
        if scenario.startswith("biped15"):
            robot = build_robot(world, "biped15", seed=3)
            brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
            frames = position_setpoint_frames(db, robot.spec, dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3)))))
            for k in range(400):
                if k % 5 == 0 and (k < 300 or scenario == "biped15 standing"):
                    for f in frames:
                        brain.send(f)
                world.scheduler.run_for(MS)     # "watchdog": the setpoints stop at 300 ms
        else:
            spec = "posture_leg"
            if scenario == "posture_leg stalled, bridge trips":
                doc = tomllib.loads(robot_path("posture_leg").read_text())
                doc["actuator"]["ankle"]["bridge"] = {"overcurrent_threshold_a": 7.0}
                spec = parse_robot(doc, "bridge_trips.toml")
            robot = build_robot(world, spec, seed=3)
            if "stalled" in scenario:
                robot.plant.step = lambda: None
                robot.plant.joint_velocities_rad_s[:] = 0.0
            brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
            sp = db.get_message_by_name("LeftLeg_Setpoint0")
            for k in range(300):
                if "torque" in scenario:
                    values = {"Mode": 3, "AnklePitch_Torque": 8.0 * np.sin(k / 30), "AnkleRoll_Torque": 3.0}
                else:
                    values = {"Mode": 1, "AnklePitch_Duty": 95.0, "AnkleRoll_Duty": 0.0}
                brain.send(Frame(sp.frame_id, sp.encode(values)))
                world.scheduler.run_for(MS)
        st = robot.bank_state
        wire_digest = hashlib.sha256(repr(wire).encode())
        digest = hashlib.sha256()
        for a in (robot.plant.joint_angles_rad, st.motor_current_a, st.junction_temperature_c):
            digest.update(np.ascontiguousarray(a).tobytes())
        digest.update(repr([(u.firmware.motor_currents_a(), u.firmware.duty_pct(), int(u.firmware.state),
                             u.firmware.faults) for u in robot.mcus]).encode())
        if keep_wire is not None:
            keep_wire.extend(wire)
        return (len(wire), wire_digest.hexdigest()[:16], digest.hexdigest()[:16],
                [int(u.firmware.state) for u in robot.mcus], [u.firmware.faults for u in robot.mcus])
    finally:
        drop_world(channel)


@pytest.mark.parametrize("scenario", sorted(RECORDED))
def test_compiled_period_reproduces_the_python_firmware(scenario):
    assert run(scenario, f"compiled-{scenario}") == RECORDED[scenario]
