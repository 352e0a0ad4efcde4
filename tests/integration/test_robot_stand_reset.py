"""Standing a fallen robot up again over the bus (hil.robot.stand), in lockstep: NMT RESET_NODE
puts the plant back on its stand in its initial posture, and with node id 0 reboots the MCUs too
(BOOT at the frame's end, PRE_OPERATIONAL at the next control tick). Exact simulated times."""
import numpy as np
import pytest

import dbc
from hil.bus import Frame, SimBus
from hil.clock import Scheduler
from hil.robot import build_robot
from hil.robot.stand import STAND_NODE_ID
from hil.world import World
from mcu_emulator import State

MS = 1_000_000
S = 1_000_000_000
DB = dbc.load()
NMT = DB.get_message_by_name("Nmt")
STATUS = DB.get_message_by_name("LeftLeg_Status")


def _nmt(command, node_id):
    return Frame(NMT.frame_id, NMT.encode({"Command": command, "NodeId": node_id}))


@pytest.fixture
def fallen():
    """posture_leg started with no Brain: the watchdog trips at 50 ms, the braked leg falls."""
    scheduler = Scheduler()
    world = World(scheduler, SimBus(scheduler, 1_000_000, name="stand-test"))
    robot = build_robot(world, "posture_leg", seed=0)
    initial = (robot.plant.plant.state.copy(), robot.plant.joint_angles_rad.copy())
    brain = world.bus.attach("brain")
    sent, seen = [], []
    brain.on_transmitted.append(lambda frame, t: sent.append((t, frame.can_id, bytes(frame.data))))
    brain.listeners.append(lambda frame, t: seen.append((t, frame.can_id, bytes(frame.data))))
    brain.send(_nmt(1, 0))                     # START, every node
    scheduler.run_until(3 * S)
    fw = robot.mcus[0].firmware
    assert robot.plant.fallen and fw.state == State.FAULT and fw.watchdog_trips == 1
    return scheduler, robot, brain, initial, sent, seen


def test_reset_node_to_all_nodes_puts_the_leg_back_and_reboots_the_mcu(fallen):
    scheduler, robot, brain, (state0, angles0), sent, seen = fallen
    stand, plant, fw = robot.stand, robot.plant, robot.mcus[0].firmware
    brain.send(_nmt(129, 0))                   # RESET_NODE, every node: the stand and the MCU
    assert scheduler.run_until_true(lambda: stand.resets, 3 * S + MS)
    t_reset = stand.resets[0]
    assert (t_reset, NMT.frame_id, bytes([129, 0])) == sent[-1]      # at the frame's end of frame
    assert scheduler.now_ns == t_reset
    # back on the stand, in the initial posture, plant time 0; the MCU rebooted
    np.testing.assert_array_equal(plant.plant.state, state0)
    np.testing.assert_array_equal(plant.joint_angles_rad, angles0)
    assert plant.t_s == 0.0 and stand.held and not plant.fallen
    assert fw.state == State.BOOT and fw.watchdog_trips == 0 and fw.faults == 0
    next_tick = -(-t_reset // MS) * MS                                # 3.001 s
    scheduler.run_until(next_tick - 1)
    assert fw.state == State.BOOT
    scheduler.run_until(next_tick)
    assert fw.state == State.PRE_OPERATIONAL
    scheduler.run_until(next_tick + MS)
    # the first Status after the reset is its boot-up Status, in that tick (the FAULT Status queued
    # at 3.000 s, which the NMT frame beat in arbitration, went with the reboot)
    boot_status = [(t, str(STATUS.decode(d)["State"])) for t, i, d in seen if i == STATUS.frame_id and t > t_reset]
    assert boot_status[0][1] == "PRE_OPERATIONAL" and next_tick < boot_status[0][0] < next_tick + MS
    # held (the plant does not move) until a Brain starts the MCU again
    scheduler.run_until(4 * S)
    np.testing.assert_array_equal(plant.plant.state, state0)
    assert plant.t_s == 0.0 and stand.status()["released_at_s"] is None and stand.status()["resets"] == 1
    brain.send(_nmt(1, 0))
    scheduler.run_until(4 * S + 10 * MS)
    assert not stand.held and 4 * S < stand.released_at_ns <= 4 * S + MS
    # released after the plant step of that tick: it moves from the next one, from plant time 0
    assert plant.t_s == pytest.approx((4 * S + 10 * MS - stand.released_at_ns) / S, abs=1e-9)


def test_reset_node_to_the_stand_alone_leaves_the_mcu_as_it_is(fallen):
    scheduler, robot, brain, (state0, _), sent, _ = fallen
    fw = robot.mcus[0].firmware
    brain.send(_nmt(129, STAND_NODE_ID))
    scheduler.run_until(3 * S + 5 * MS)
    assert robot.stand.resets == [sent[-1][0]]
    np.testing.assert_array_equal(robot.plant.plant.state, state0)
    assert fw.state == State.FAULT and fw.watchdog_trips == 1    # its own RESET_NODE was not sent
    assert robot.stand.held                                      # an MCU not OPERATIONAL: held


def test_reset_node_of_an_mcu_leaves_the_fallen_plant_where_it_is(fallen):
    scheduler, robot, brain, _, _, _ = fallen
    brain.send(_nmt(129, 1))                   # MCU_LEFT_LEG's node id
    scheduler.run_until(3 * S + 5 * MS)
    assert robot.stand.resets == [] and robot.plant.fallen
    assert robot.mcus[0].firmware.state == State.PRE_OPERATIONAL
