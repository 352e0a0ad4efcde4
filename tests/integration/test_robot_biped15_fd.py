"""biped15_fd in lockstep on a CAN FD bus (1 Mbit/s nominal, 5 Mbit/s data, BRS): the MCUs boot,
take every pair's setpoint in one FD Setpoints frame (which feeds their watchdogs), report every
joint in one FD JointStates frame, and the robot stands; the frames end at the simulated instants
the bus's own bit arithmetic gives. A classic-only bus is refused."""
import numpy as np
import pytest

import dbc
from hil.bus import FdFrame, Frame
from hil.robot import build_robot, position_setpoint_frames
from hil.world import drop_world, get_world
from mcu_emulator.state_machine import State
from sim.biped import JOINT_NAMES, standing_pose_rad

MS = 1_000_000
NOMINAL_NS, DATA_NS = 1000, 200          # 1 Mbit/s, 5 Mbit/s
INTERMISSION_NS = 3 * NOMINAL_NS         # a frame's tap time is its end of EOF, before intermission


def duration_ns(frame) -> int:
    nominal, data = frame.phase_bits()
    return nominal * NOMINAL_NS + data * DATA_NS


def test_an_fd_profile_on_a_classic_bus_is_refused_in_one_line():
    try:
        with pytest.raises(ValueError) as info:
            build_robot(get_world("fd-refused", 1_000_000, 0), "biped15_fd")
        text = str(info.value)
        assert "\n" not in text and text.startswith("robot biped15_fd: traffic profile biped15_fd sends CAN FD")
        assert "classic CAN only" in text and "5000000" in text
        with pytest.raises(ValueError, match="data phase at 5000000 bit/s, fd-slow runs it at 2000000"):
            build_robot(get_world("fd-slow", 1_000_000, 0, fd=True, data_bitrate=2_000_000), "biped15_fd")
    finally:
        drop_world("fd-refused")
        drop_world("fd-slow")


@pytest.fixture
def fd_robot():
    world = get_world("biped15-fd", 1_000_000, 0, fd=True, data_bitrate=5_000_000)
    try:
        yield world, build_robot(world, "biped15_fd", seed=0)
    finally:
        drop_world("biped15-fd")


def test_biped15_fd_stands_on_fd_setpoints_and_reports_fd_joint_states(fd_robot):
    world, robot = fd_robot
    db = dbc.load()
    wire = []
    world.bus.taps.append(lambda kind, frame, t_ns, sender: wire.append((kind, t_ns, frame, sender)))
    angles_at_eof = {}       # JointStates frame id -> its MCU's joint angles when the frame ends
    firmware_of = {0x118: robot.mcus[0].firmware, 0x128: robot.mcus[1].firmware, 0x138: robot.mcus[2].firmware}
    world.bus.taps.append(lambda kind, frame, t_ns, sender: angles_at_eof.__setitem__(
        frame.can_id, firmware_of[frame.can_id].joint_angles_deg()) if frame.can_id in firmware_of else None)
    brain = world.bus.attach("brain", queue_size=256)
    nmt, sync = db.get_message_by_name("Nmt"), db.get_message_by_name("Sync")
    pose = dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3))))
    setpoints = position_setpoint_frames(db, robot.spec, pose)
    assert [(f.can_id, len(f.data), f.is_fd, f.bitrate_switch) for f in setpoints] == [
        (0x039, 48, True, True), (0x03A, 48, True, True), (0x03B, 20, True, True)]
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))

    def brain_tick(k):
        # the Brain at 200 Hz, 2.5 ms after the MCUs' 5 ms grid (their frames are on the wire then)
        world.scheduler.run_until(k * 5 * MS + 5 * MS // 2)
        assert world.bus.idle
        frames = [Frame(sync.frame_id, bytes([k % 256])), *setpoints]
        for frame in frames:
            assert brain.send(frame)
        return world.scheduler.now_ns, frames

    for k in range(100):
        brain_tick(k)
    # exact instants: the Brain's burst at 502.5 ms goes back to back on an idle wire
    t0, frames = brain_tick(100)
    world.scheduler.run_until(505 * MS)
    sof, expected = t0, []
    for frame in frames:
        expected.append((frame.can_id, sof + duration_ns(frame) - INTERMISSION_NS))
        sof += duration_ns(frame)
    got = [(f.can_id, t) for kind, t, f, s in wire if s == "brain" and t >= t0]
    assert got == expected
    # each MCU's watchdog was fed by its FD Setpoints frame, at its end of frame (after the Sync's)
    eof = dict(expected)
    for unit, fid in zip(robot.mcus, (0x039, 0x03A, 0x03B)):
        assert unit.firmware.watchdog_deadline_ns == eof[fid] + 50 * MS
    # the MCUs' 5 ms frames at 505 ms: Corners (classic), then JointStates (FD, BRS) back to back
    world.scheduler.run_until(506 * MS)
    burst = [(f, t) for kind, t, f, s in wire if s != "brain" and 505 * MS <= t < 506 * MS]
    assert [f.can_id for f, _ in burst] == [0x041, 0x042, 0x118, 0x128, 0x138]
    sof = 505 * MS
    for frame, t in burst:
        assert t == sof + duration_ns(frame) - INTERMISSION_NS, frame
        sof += duration_ns(frame)
    for frame, _ in burst[2:]:
        assert isinstance(frame, FdFrame) and frame.bitrate_switch and len(frame.data) in (24, 12)
    # what JointStates carries is each MCU's joint angles of the 505 ms sample (0.05 deg resolution)
    for unit, (frame, _) in zip(robot.mcus, burst[2:]):
        msg = db.get_message_by_frame_id(frame.can_id)
        values = msg.decode(frame.data)
        prefix = msg.name.split("_")[0]
        sent = [values[f"{c.joint[len(prefix) + 1:]}_Position"] for c in unit.spec.channels]
        assert np.allclose(sent, angles_at_eof[frame.can_id], atol=0.025 + 1e-9)
    for k in range(101, 200):
        brain_tick(k)
    world.scheduler.run_until(1000 * MS)
    plant = robot.plant.plant
    assert not plant.fallen and abs(np.degrees(plant.trunk_tilt_rad)) < 2.0
    error_deg = np.degrees(plant.joint_angles_rad - standing_pose_rad(0.3))
    assert np.all(np.abs(error_deg) < 2.0), error_deg
    assert [u.firmware.state for u in robot.mcus] == [State.OPERATIONAL] * 3
    status = world.bus.status()
    assert status["error_frames"] == 0 and sum(u.tx_dropped for u in robot.mcus) == 0
    # no classic per-pair frame on this robot's wire: the FD profile replaces them
    ids = {f.can_id for kind, t, f, s in wire}
    assert not ids & {m.frame_id for m in db.messages if "JointState" in m.name and not m.is_fd}
    assert {0x118, 0x128, 0x138} <= ids


def test_the_watchdog_trips_when_fd_setpoints_stop(fd_robot):
    world, robot = fd_robot
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    nmt = db.get_message_by_name("Nmt")
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
    pose = dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3))))
    frames = position_setpoint_frames(db, robot.spec, pose)
    for k in range(20):                      # FD Setpoints only, no Sync: they alone feed it
        world.scheduler.run_until(k * 5 * MS + 5 * MS // 2)
        for frame in frames:
            brain.send(frame)
    world.scheduler.run_until(100 * MS)
    deadlines = [u.firmware.watchdog_deadline_ns for u in robot.mcus]
    assert [u.firmware.state for u in robot.mcus] == [State.OPERATIONAL] * 3
    world.scheduler.run_until(max(deadlines) + MS)
    for unit, deadline in zip(robot.mcus, deadlines):
        assert unit.firmware.state == State.FAULT and unit.firmware.watchdog_trips == 1
        assert deadline == unit.firmware.watchdog_deadline_ns       # not fed since


def test_the_fd_robot_also_takes_the_per_pair_setpoints_a_socketcand_client_can_send(fd_robot):
    from hil.robot import load_robot_spec
    world, robot = fd_robot
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    nmt, sync = db.get_message_by_name("Nmt"), db.get_message_by_name("Sync")
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
    pose = dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3))))
    classic = position_setpoint_frames(db, load_robot_spec("biped15"), pose)    # 8 classic frames
    assert len(classic) == 8 and not any(f.is_fd for f in classic)
    for k in range(100):
        world.scheduler.run_until(k * 5 * MS + 5 * MS // 2)
        for frame in (Frame(sync.frame_id, bytes([k])), *classic):
            brain.send(frame)
    world.scheduler.run_until(500 * MS)
    assert [u.firmware.state for u in robot.mcus] == [State.OPERATIONAL] * 3
    error_deg = np.degrees(robot.plant.plant.joint_angles_rad - standing_pose_rad(0.3))
    assert not robot.plant.plant.fallen and np.all(np.abs(error_deg) < 2.0), error_deg
