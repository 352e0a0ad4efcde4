"""posture_leg on the simulated bus: firmware, PDUs, differential ankle and the posture plant."""
import can
import numpy as np
import pytest

import dbc
from hil.bus import Frame
from hil.robot import build_robot
from hil.world import get_world
from mcu_emulator.state_machine import State

MS = 1_000_000


@pytest.fixture
def rig():
    world = get_world("leg", 1_000_000, 0)
    robot = build_robot(world, "posture_leg", seed=0)
    brain = world.bus.attach("brain")
    return world, robot, brain, dbc.load()


def _start(world, brain, db):
    nmt = db.get_message_by_name("Nmt")
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))


def _setpoint(db, mode, pitch, roll):
    sp = db.get_message_by_name("LeftLeg_Setpoint0")
    signal = {2: "Position", 3: "Torque"}[mode]
    return Frame(sp.frame_id, sp.encode({"Mode": mode, f"AnklePitch_{signal}": pitch, f"AnkleRoll_{signal}": roll}))


def test_boot_start_and_the_1khz_traffic(rig):
    world, robot, brain, db = rig
    seen = []
    brain.listeners.append(lambda frame, t: seen.append((t, frame.can_id)))
    _start(world, brain, db)
    sync = db.get_message_by_name("Sync")
    for k in range(100):                       # SYNC feeds the watchdog
        brain.send(Frame(sync.frame_id, bytes([k])))
        world.scheduler.run_for(MS)
    fw = robot.mcus[0].firmware
    assert fw.state == State.OPERATIONAL
    ids = {name: db.get_message_by_name(name).frame_id for name in
           ("LeftLeg_JointState0", "LeftFoot_Corners", "LeftFoot_Wrench", "LeftLeg_Status")}
    counts = {name: sum(1 for _, i in seen if i == fid) for name, fid in ids.items()}
    assert counts["LeftLeg_JointState0"] == 100 and counts["LeftFoot_Corners"] == 100
    assert counts["LeftFoot_Wrench"] == 10
    # the corner forces on the bus are the plant's, through load cells, ADC and calibration
    corners = db.get_message_by_name("LeftFoot_Corners")
    frames = []
    brain.listeners.append(lambda frame, t: frames.append(frame) if frame.can_id == corners.frame_id else None)
    world.scheduler.run_for(2 * MS)
    values = corners.decode(frames[-1].data)
    sent = np.array([values[s.name] for s in corners.signals])
    np.testing.assert_allclose(sent, robot.plant.plant.corner_forces_n[0], atol=0.3)


def test_pots_read_the_ankle_angles_through_the_adc(rig):
    world, robot, brain, db = rig
    world.scheduler.run_for(5 * MS)
    fw = robot.mcus[0].firmware
    pitch_deg, roll_deg = fw.joint_angles_deg()[:2]
    ankle = np.degrees(robot.plant.joint_angles_rad)     # (roll, pitch), one step later
    # 12-bit pot over 340 deg (0.083 deg/count) with the +-1 % S-shaped linearity error
    assert pitch_deg == pytest.approx(ankle[1], abs=0.6)
    assert roll_deg == pytest.approx(ankle[0], abs=0.3)


def test_watchdog_trips_at_its_deadline_when_the_brain_goes_silent(rig):
    world, robot, brain, db = rig
    states = []
    robot.on_step.append(lambda t: states.append((t, robot.mcus[0].firmware.state)))
    last_rx = []
    robot.mcus[0].node.listeners.append(lambda frame, t: last_rx.append(t))
    _start(world, brain, db)
    for _ in range(20):
        brain.send(_setpoint(db, 2, 12.0, 0.0))
        world.scheduler.run_for(MS)
    world.scheduler.run_for(80 * MS)
    fault_at = next(t for t, s in states if s == State.FAULT)
    deadline = last_rx[-1] + 50 * MS            # posture_leg.toml: watchdog_ms = 50
    assert fault_at == -(-deadline // MS) * MS  # the first control tick at or after the deadline
    fw = robot.mcus[0].firmware
    assert fw.outputs.brake == [True, True]     # safe state: bridge braked


def test_torque_mode_current_loop_follows_its_target(rig):
    world, robot, brain, db = rig
    _start(world, brain, db)
    for _ in range(60):
        brain.send(_setpoint(db, 3, -6.8, 0.0))
        world.scheduler.run_for(MS)
    fw = robot.mcus[0].firmware
    target = np.array(fw._current_target[:2])
    measured = np.array(fw.motor_currents_a()[:2])
    assert np.all(np.abs(target) > 0.5)
    np.testing.assert_allclose(measured, target, atol=0.05)


def test_same_seed_same_frames_byte_for_byte():
    def run(seed):
        world = get_world(f"det{seed}-{np.random.default_rng().integers(1e9)}", 1_000_000, seed)
        build_robot(world, "posture_leg", seed=seed)
        brain = world.bus.attach("brain")
        frames = []
        brain.listeners.append(lambda frame, t: frames.append((t, frame.can_id, frame.data)))
        db = dbc.load()
        _start(world, brain, db)
        for _ in range(30):
            brain.send(_setpoint(db, 3, -6.8, 0.3))
            world.scheduler.run_for(MS)
        return frames
    a, b, c = run(4), run(4), run(5)
    assert a == b and a != c


def test_configuration_survives_a_restart(tmp_path):
    from dbc import objects
    from hil.benchlib.protocol import parameter_write_frame, sdo_download_frame
    db = dbc.load()
    world = get_world("cfg", 1_000_000, 0)
    robot = build_robot(world, "posture_leg", seed=0, eeprom_dir=tmp_path)
    brain = world.bus.attach("brain")
    world.scheduler.run_for(2 * MS)
    # SDO: write POSITION_KP of channel 0, then store (1010h:01 = "save", pre-operational)
    for frame in (parameter_write_frame(db, "LeftLeg", "POSITION_KP", 0, 55.0),
                  sdo_download_frame(db, "LeftLeg", objects.STORE_PARAMETERS, 1, objects.SIGNATURE_SAVE, 4)):
        brain.send(Frame(*frame))
        world.scheduler.run_for(2 * MS)
    assert robot.mcus[0].firmware.tunables(0)["position_kp"] == pytest.approx(55.0)
    again = build_robot(get_world("cfg2", 1_000_000, 0), "posture_leg", seed=0, eeprom_dir=tmp_path)
    assert again.mcus[0].firmware.tunables(0)["position_kp"] == pytest.approx(55.0)
    fresh = build_robot(get_world("cfg3", 1_000_000, 0), "posture_leg", seed=0)
    assert fresh.mcus[0].firmware.tunables(0)["position_kp"] == pytest.approx(200.0)  # the robot file's


def test_pycan_brain_sees_timestamps_of_the_simulated_clock(rig):
    world, robot, brain, db = rig
    bus = can.Bus(interface="hilsim", channel="leg")
    try:
        corners_id = db.get_message_by_name("LeftFoot_Corners").frame_id
        stamps = []
        while len(stamps) < 5:
            msg = bus.recv(0.01)
            assert msg is not None
            if msg.arbitration_id == corners_id:
                stamps.append(msg.timestamp)
        # one frame per 1 ms control tick; arbitration against the tick's other frames moves it
        # by at most a few frame times (~0.1 ms each at 1 Mbit/s)
        assert np.all(np.abs(np.diff(stamps) - 0.001) < 3e-4)
        assert all(abs(t - round(t * 1000) / 1000) < 5e-4 for t in stamps)
    finally:
        bus.shutdown()


def test_an_mcu_that_went_bus_off_and_recovered_says_so(rig):
    from hil.bus import FaultRule
    world, robot, brain, db = rig
    status, counters = (db.get_message_by_name(n) for n in ("LeftLeg_Status", "LeftLeg_Counters"))
    seen = {status.frame_id: [], counters.frame_id: []}
    brain.listeners.append(lambda frame, t: seen[frame.can_id].append(frame.data) if frame.can_id in seen else None)
    node = robot.mcus[0].node
    world.scheduler.run_for(50 * MS)
    world.bus.add_fault(FaultRule("corrupt", node=node.name, count=32))   # 32 errors: TEC 256, bus-off
    world.scheduler.run_for(560 * MS)
    assert node.bus_off_count == 1 and node.counters.tec < 128
    flags = [status.decode(d)["Event_BusOff"] for d in seen[status.frame_id]]
    assert flags.count("ACTIVE") == 1
    assert [counters.decode(d, decode_choices=False)["BusOffEvents"] for d in seen[counters.frame_id]] == [0, 1]
