"""biped15 on the simulated bus: three MCUs hold the standing pose through 15 lead-screw drives."""
import numpy as np

import dbc
from hil.bus import Frame
from hil.robot import build_robot, position_setpoint_frames
from hil.world import get_world
from mcu_emulator.state_machine import State
from sim.biped import JOINT_NAMES, standing_pose_rad


def test_biped15_stands_on_its_position_loops_over_can():
    world = get_world("biped", 1_000_000, 0)
    robot = build_robot(world, "biped15", seed=0)
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    nmt, sync = db.get_message_by_name("Nmt"), db.get_message_by_name("Sync")
    brain.send(Frame(nmt.frame_id, nmt.encode({"Command": 1, "NodeId": 0})))
    pose = dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3))))
    setpoints = position_setpoint_frames(db, robot.spec, pose)
    assert len(setpoints) == 8                          # 3 + 3 leg pairs, 2 spine frames
    for k in range(1000):                               # the Brain at 200 Hz (the DBC's cycle times)
        if k % 5 == 0:
            brain.send(Frame(sync.frame_id, bytes([k // 5 % 256])))
            for frame in setpoints:
                brain.send(frame)
        world.scheduler.run_for(1_000_000)
    plant = robot.plant.plant
    assert not plant.fallen and abs(np.degrees(plant.trunk_tilt_rad)) < 2.0
    error_deg = np.degrees(plant.joint_angles_rad - standing_pose_rad(0.3))
    assert np.all(np.abs(error_deg) < 2.0), error_deg
    assert [u.firmware.state for u in robot.mcus] == [State.OPERATIONAL] * 3
    assert world.bus.status()["error_frames"] == 0 and 20 < world.bus.status()["load_percent"] < 50
