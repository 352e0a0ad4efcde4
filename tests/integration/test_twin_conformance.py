"""Conformance of the batched twin (hil.robot.twin) with the timed-bus robot (hil.robot.wiring
over the simulated CAN bus), posture_leg and biped15, through every protection path.

Both are built from the same robot file and seed and step the same kernels. posture_leg: a
scripted python-can Brain sends, on each Corners frame, a Sync and a TORQUE Setpoint0 (or
nothing). biped15: a Brain node sends every 5 ms the POSITION Setpoints of all three MCUs. The
same fault is injected into both drive chains before the same tick (a bridge heated past its
thermal flag, a pot whose wiper reads mid-travel whatever the angle, a pot turned to its rail). Compared after
every tick, exactly: the firmware's state, faults, live warnings, theta, duties, derate, setpoints,
PWM/DIR/BRAKE registers, and the plant's state. They agree bit for bit: the one-row twin draws
the same noise as the timed-bus robot, and the bus's timing never moves an effect to another
tick: posture_leg's Setpoint reaches the MCU 264-462 us into the period after the Corners frame
it answers, the NMT START 65 us into tick 0; biped15's eight Setpoints 159-859 us after they are
sent (measured on these scenarios, 2026-12-16), all before the next tick; and the watchdog counts
whole periods (a feed anywhere in (k - 1, k] periods trips at the same tick as one at k).
"""
import dataclasses
import uuid

import numpy as np
import pytest

import dbc
from dbc.codec import Codec
from hil.robot import kernels
from hil.robot import load_robot_spec
from hil.robot.twin import Twin
from mcu_emulator import firmware as fwm
from mcu_emulator.core import (BRAKE, DIR, DUTY, FAULTS, LIVE, OC_COUNT, OC_SCALE, PWM, SETPOINT, STATE,
                               THETA)

TICKS = 700          # the thermal fault takes 500 ms of the flag (FirmwareConfig.thermal_fault_ms)


def snapshot(arrays, row, plant_state):
    F, I, RI = arrays.F, arrays.I, arrays.RI
    return (int(RI[STATE, row]), int(RI[FAULTS, row]), int(RI[LIVE, row]), F[THETA, row, :2].tolist(),
            F[DUTY, row, :2].tolist(), F[OC_SCALE, row, :2].tolist(), I[OC_COUNT, row, :2].tolist(),
            F[SETPOINT, row, :2].tolist(), I[PWM, row, :2].tolist(), I[DIR, row, :2].tolist(),
            I[BRAKE, row, :2].tolist(), plant_state.tolist())


def scenario(kind):
    """(robot spec, script(k, forces) -> (tau_x, tau_y) or None, inject(k, drive))."""
    spec = load_robot_spec("posture_leg")
    PERT = [0.8, 1.3, 0.5, 0.9, 0.7, 1.1, 0.4, 0.6]
    spec = dataclasses.replace(spec, plant=dataclasses.replace(
        spec.plant, options={**spec.plant.options, "perturbation": PERT}))

    def nothing(k, drive):
        pass

    def hold(k, forces):
        return (0.5 * np.sin(k / 40.0), 7.0 + 0.05 * (forces[0] + forces[3] - forces[1] - forces[2]))
    def tuned(spec, **tunables):
        channels = [dataclasses.replace(c, tunables={**c.tunables, **tunables}) for c in spec.mcus[0].channels]
        return dataclasses.replace(spec, mcus=[dataclasses.replace(spec.mcus[0], channels=channels)])
    if kind == "limits and clamping":
        # beyond the 20 Nm torque limit and the DBC's 60 Nm span; the ankle driven past soft limits
        # of +-8 deg (the leg falls beyond the default +-30)
        return (tuned(spec, position_min_deg=-8.0, position_max_deg=8.0),
                lambda k, f: (70.0 * np.sin(k / 50.0), 25.0 if k < 350 else -65.0), nothing)
    if kind == "overcurrent":
        return (tuned(spec, current_limit_a=1.0),
                lambda k, f: (0.0, 12.0 if k < 40 or k >= 120 else 1.0), nothing)
    if kind == "thermal":
        def heat(k, drive):
            if k == 20 or k >= 150:    # the pitch actuator's bridge past its 145 degC flag: once, then held
                drive.BF[kernels.BF_JUNCTION, 0] = 152.0 if k == 20 else 170.0
        return spec, hold, heat
    if kind == "stuck pot":
        def freeze(k, drive):
            if k == 100:          # the wiper reads mid-travel whatever the angle, without noise
                drive.K[kernels.K_POT_TRAVEL_RAD] = 1e9
                drive.K[kernels.K_POT_NOISE_LSB] = 0.0
        return spec, lambda k, f: (0.0, 15.0), freeze
    if kind == "rail pot":
        def rail(k, drive):
            if k == 100:          # the pot turned to its low rail
                drive.K[kernels.K_POT_MID_RAD] = 4.0
        return spec, hold, rail
    if kind == "watchdog":
        return spec, lambda k, f: hold(k, f) if k < 200 else None, nothing
    raise KeyError(kind)


def run_bus(spec, script, inject, seed=0):
    import can
    from hil.robot import build_robot
    from hil.world import drop_world, get_world
    channel = f"twin-cmp-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, seed)
    codec = Codec.of(dbc.load())
    try:
        robot = build_robot(world, spec, seed=seed)
        arrays, drive = robot.stepper.arrays, robot.stepper.drive
        record = []
        robot.on_step.append(lambda t_ns: (record.append(snapshot(arrays, 0, robot.plant.plant.state[0])),
                                           inject(len(record), drive)))
        bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
        nmt, sync, setpoint = codec["Nmt"], codec["Sync"], codec["LeftLeg_Setpoint0"]
        corners = codec["LeftFoot_Corners"]
        unpack = corners.unpacker()
        pack = setpoint.packer(("AnklePitch_Torque", "AnkleRoll_Torque"),
                               mux=setpoint.choices(setpoint.multiplexer)["TORQUE"], limit=True)
        send = lambda i, d: bus.send(can.Message(arbitration_id=i, data=d, is_extended_id=False))  # noqa: E731
        send(nmt.frame_id, nmt.packer(("Command", "NodeId"), raw=("Command", "NodeId"))(
            nmt.choices("Command")["START"], 1))
        k = 0
        while len(record) < TICKS:
            msg = bus.recv(0.01)
            if msg is None or msg.arbitration_id != corners.frame_id:
                continue
            cmd = script(k, np.array(unpack(bytes(msg.data))))
            k += 1
            if cmd is not None:
                send(sync.frame_id, sync.packer(("Counter",), raw=("Counter",))(k & 0xFF))
                send(setpoint.frame_id, pack(cmd[1], cmd[0]))
        bus.shutdown()
        return record[:TICKS]
    finally:
        drop_world(channel)


def run_twin(spec, script, inject, seed=0, n=1, sensor_noise=True):
    twin = Twin(spec, n, seed, sensor_noise=sensor_noise)
    twin.start()
    record = []
    for k in range(TICKS):
        if k > 0:
            inject(k, twin.drive)
            cmd = script(k - 1, twin.corners_n(0)[0])
            if cmd is not None:
                twin.setpoints(0, 0, "TORQUE", [[cmd[1], cmd[0]]] * n,
                               fields=("AnklePitch_Torque", "AnkleRoll_Torque"))
        twin.step()
        record.append(tuple(snapshot(twin.arrays, r, twin.plant.state[r]) for r in range(n)))
    return record, twin


PATHS = {
    "limits and clamping": ("WARN_SOFT_LIMIT", "EVENT_CLAMPED"),
    "overcurrent": ("WARN_DERATING", "FAULT_OVERCURRENT"),
    "thermal": ("WARN_THERMAL_FLAG", "FAULT_THERMAL"),
    "stuck pot": ("FAULT_POT_STUCK",),
    "rail pot": ("FAULT_POT_RAIL",),
    "watchdog": ("FAULT_WATCHDOG",),
}


@pytest.mark.parametrize("kind", list(PATHS))
def test_twin_matches_the_timed_bus_robot_bit_for_bit(kind):
    spec, script, inject = scenario(kind)
    bus = run_bus(spec, script, inject)
    twin, model = run_twin(spec, script, inject)
    twin = [rows[0] for rows in twin]
    first = next((k for k, (a, b) in enumerate(zip(bus, twin)) if a != b), None)
    assert first is None, f"tick {first}: bus {bus[first]} twin {twin[first]}"
    seen = 0
    for state, faults, live, *_ in twin:
        seen |= faults | live
    for name in PATHS[kind]:      # the script really took the firmware through that path
        if name == "EVENT_CLAMPED":
            assert model.clamped_setpoints[0] > 100
        else:
            assert seen & getattr(fwm, name), name


def test_twin_rows_do_not_interact():
    """Without sensor noise a robot's row is the same alone or among others."""
    spec, script, inject = scenario("overcurrent")
    one, _ = run_twin(spec, script, inject, sensor_noise=False)
    three, _ = run_twin(spec, script, inject, n=3, sensor_noise=False)
    assert [rows[0] for rows in one] == [rows[2] for rows in three]


# ------------------------------------------------------------------------------------- biped15
BIPED_TICKS = 700


def biped_frames(kind):
    """POSITION Setpoint frames for the three MCUs holding the standing pose (``kind`` "clamped":
    every joint asked 100 deg beyond it, so each target is clamped to its soft limit and the
    drives push into the limit until the overcurrent protection faults them), sent at 200 Hz as
    the biped's Brain sends them; for "watchdog" not after 200 ms."""
    from hil.robot import position_setpoint_frames
    from sim.biped import JOINT_NAMES, standing_pose_rad
    pose = np.degrees(standing_pose_rad(0.3)) + (100.0 if kind == "clamped" else 0.0)
    frames = position_setpoint_frames(dbc.load(), load_robot_spec("biped15"), dict(zip(JOINT_NAMES, pose)))
    return lambda k: frames if k % 5 == 0 and not (kind == "watchdog" and k >= 200) else []


def biped_inject(kind):
    def heat(k, drive):
        if kind == "thermal" and k >= 100:      # the left ankle pitch bridge past its thermal flag
            drive.BF[kernels.BF_JUNCTION, 0] = 170.0
    return heat


def biped_snapshot(arrays, rows, angles):
    F, I, RI = arrays.F, arrays.I, arrays.RI
    return (RI[STATE, rows].tolist(), RI[FAULTS, rows].tolist(), RI[LIVE, rows].tolist(),
            F[THETA, rows].tolist(), F[DUTY, rows].tolist(), F[SETPOINT, rows].tolist(),
            I[PWM, rows].tolist(), I[BRAKE, rows].tolist(), np.asarray(angles).tolist())


def run_bus_biped(kind):
    from hil.benchlib.protocol import NMT_START, nmt_frame
    from hil.bus import Frame
    from hil.robot import build_robot
    from hil.world import drop_world, get_world
    frames, inject = biped_frames(kind), biped_inject(kind)
    channel = f"twin-biped-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, 0)
    try:
        robot = build_robot(world, "biped15", seed=0)
        arrays, drive = robot.stepper.arrays, robot.stepper.drive
        record = []
        robot.on_step.append(lambda t_ns: (record.append(biped_snapshot(arrays, slice(0, 3), robot.plant.joint_angles_rad)),
                                           inject(len(record), drive)))
        brain = world.bus.attach("brain", queue_size=256)
        brain.send(Frame(*nmt_frame(dbc.load(), NMT_START)))
        for k in range(BIPED_TICKS):
            for f in frames(k):       # sent at k ms: on the bus while tick k's frames go out
                brain.send(f)
            world.scheduler.run_for(1_000_000)
        return record, robot
    finally:
        drop_world(channel)


def run_twin_biped(kind):
    db = dbc.load()
    codec = Codec.of(db)
    frames, inject = biped_frames(kind), biped_inject(kind)
    twin = Twin("biped15", 1, 0)
    twin.start()
    prefixes = [m.spec.channels[0].joint.partition("_")[0] for m in twin.layout.mcus]
    record = []
    for k in range(BIPED_TICKS):
        if k > 0:
            inject(k, twin.drive)
        twin.step()
        record.append(biped_snapshot(twin.arrays, slice(0, 3), twin.plant.joint_angles_rad[0]))
        for f in frames(k):           # as the Brain packs them, acting at tick k + 1
            name = db.get_message_by_frame_id(f.can_id).name
            prefix, _, kind_ = name.partition("_")
            msg = codec[name]
            fields = [s for s in msg.signal_names(msg.choices(msg.multiplexer)["POSITION"]) if s != msg.multiplexer]
            twin.setpoints(prefixes.index(prefix), int(kind_[len("Setpoint"):]), "POSITION",
                           [msg.unpacker(fields)(bytes(f.data))], fields=fields)
    return record, twin


BIPED_PATHS = {"hold": (), "clamped": ("EVENT_CLAMPED", "WARN_DERATING", "FAULT_OVERCURRENT"), "watchdog": ("FAULT_WATCHDOG",),
               "thermal": ("WARN_THERMAL_FLAG", "FAULT_THERMAL")}


@pytest.mark.parametrize("kind", list(BIPED_PATHS))
def test_biped15_twin_matches_the_timed_bus_robot_bit_for_bit(kind):
    """Three MCUs in POSITION mode on the MuJoCo biped; the Brain's eight Setpoints every 5 ms all
    arrive within the period they were sent in, so every one acts at the next tick, as in the twin."""
    bus, robot = run_bus_biped(kind)
    twin, model = run_twin_biped(kind)
    first = next((k for k, (a, b) in enumerate(zip(bus, twin)) if a != b), None)
    assert first is None, f"tick {first}: bus {bus[first]} twin {twin[first]}"
    assert all(s == 2 for s in twin[20][0])        # all three OPERATIONAL and driving
    seen = 0
    for _state, faults, live, *_ in twin:
        for f, w in zip(faults, live):
            seen |= f | w
    for name in BIPED_PATHS[kind]:
        if name == "EVENT_CLAMPED":
            assert model.clamped_setpoints.sum() > 100
        else:
            assert seen & getattr(fwm, name), name
