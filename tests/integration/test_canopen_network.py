"""A CANopen master (the ``canopen`` package) manages the emulated robot as it would real CiA 301
nodes: NMT, heartbeats, SDO configuration with abort codes, EMCY, and the EDS files of dbc/eds/.

``canopen.Network`` joins the in-process ``hilsim`` bus. Its ``Notifier`` thread calls
``recv``, which advances the simulation (the three MCUs of biped15, the plant, the wire) as fast
as the CPU allows; ``network.sync`` uses ``send_periodic``, which hilsim runs on the simulated
clock, so the MCUs' watchdogs are fed in simulated time. canopen's own waits (an SDO answer, a
heartbeat, an EMCY) are wall-clock timeouts on a condition that the Notifier thread fulfils;
they need only that thread to get the CPU now and then, not an idle machine: an SDO answer takes
about one simulated millisecond, a heartbeat 100, and the timeouts below are seconds. Why not the
robot served over socketcand (``hil serve``): its simulation is paced to the wall clock, so a
loaded machine would make it fall behind and the test would measure the host, not the protocol.
"""
import time

import pytest

canopen = pytest.importorskip("canopen")

import dbc  # noqa: E402
from dbc import build_robot_dbc  # noqa: E402
from hil import canopen_eds  # noqa: E402
from hil.robot import build_robot  # noqa: E402
from hil.world import drop_world, get_world  # noqa: E402

CHANNEL = "canopen-network"
NODES = {n.node_id: n for n in build_robot_dbc.NODES}       # 1 left leg, 2 right leg, 3 spine
SDO_TIMEOUT_S = 10.0        # wall clock; an answer comes about 1 ms of simulated time later
HEARTBEAT_TIMEOUT_S = 60.0


@pytest.fixture
def network():
    world = get_world(CHANNEL, 1_000_000)
    robot = build_robot(world, "biped15", seed=0)
    net = canopen.Network()
    nodes = {}
    for node_id, spec in NODES.items():
        node = net.add_node(node_id, str(canopen_eds.EDS_DIR / f"{spec.dbc_name}.eds"))
        node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT_S
        nodes[node_id] = node
    net.connect(interface="hilsim", channel=CHANNEL)
    try:
        yield net, nodes, robot
    finally:
        net.sync.stop()
        net.disconnect()
        drop_world(CHANNEL)


def emcy_seen(node, code: int, timeout_s: float):
    """The first EMCY with ``code`` from ``node`` (waiting up to ``timeout_s`` of wall time for
    the Notifier thread to deliver it), or None."""
    end = time.monotonic() + timeout_s
    received = node.emcy.emcy_received
    with received:
        while not any(e.code == code for e in node.emcy.log):
            remaining = end - time.monotonic()
            if remaining <= 0:
                return None
            received.wait(remaining)
        return next(e for e in node.emcy.log if e.code == code)


@pytest.mark.realtime
def test_a_canopen_master_starts_configures_and_watches_the_mcus(network):
    net, nodes, robot = network
    firmware = {u.firmware.protocol.node_id: u.firmware for u in robot.mcus}
    # the boot-up (state 0) is followed by PRE-OPERATIONAL heartbeats every 1017h ms
    for node in nodes.values():
        assert node.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S) == "PRE-OPERATIONAL"
        assert node.sdo[0x1017].raw == 100 and node.sdo[0x1014].raw == 0x80 + node.id
        assert node.sdo["POSITION_KP"][0].raw == sum(len(p) for p in NODES[node.id].pairs)
    left = nodes[1]

    # configuration by SDO: a write reads back (REAL32), the firmware has it
    kp = left.sdo["POSITION_KP"][2]
    kp.raw = 150.0
    assert kp.raw == 150.0 and firmware[1].tunables(1)["position_kp"] == 150.0
    # a refused write: value out of range, abort code 06090030h, nothing changed
    duty = left.sdo["DUTY_LIMIT_PCT"][1]
    before = duty.raw
    with pytest.raises(canopen.SdoAbortedError) as refused:
        duty.raw = 150.0
    assert refused.value.code == 0x06090030
    assert duty.raw == before
    # the heartbeat time is the master's to set: 1017h = 50 ms
    left.sdo[0x1017].raw = 50
    assert firmware[1].heartbeat_ms == 50

    # NMT START to every node (node id 0), SYNC from the master feeds the watchdogs
    net.sync.start(0.005)
    net.nmt.state = "OPERATIONAL"
    for node in nodes.values():
        state = node.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S)
        if state != "OPERATIONAL":          # one sent before the START's frame reached the node
            state = node.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S)
        assert state == "OPERATIONAL"
    # a safety parameter is written only in PRE-OPERATIONAL: 08000022h while OPERATIONAL
    with pytest.raises(canopen.SdoAbortedError) as wrong_state:
        left.sdo["WATCHDOG_MS"].raw = 500.0
    assert wrong_state.value.code == 0x08000022
    assert all(fw.state.name == "OPERATIONAL" for fw in firmware.values())   # the SYNC kept them

    # E-stop (the robot's frame): an EMCY 9000h (external error) from each node, FAULT = NMT
    # PRE-OPERATIONAL; CLEAR_FAULT by SDO (2100h = 1) sends the error reset EMCY 0000h
    estop = dbc.load().get_message_by_name("EStop")
    net.send_message(estop.frame_id, estop.encode({"Engage": "STOP"}))
    for node in nodes.values():
        emcy = emcy_seen(node, 0x9000, HEARTBEAT_TIMEOUT_S)
        assert emcy is not None and emcy.register & 0x01            # generic error bit
        assert node.sdo[0x1001].raw & 0x01
    assert left.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S) == "PRE-OPERATIONAL"
    left.sdo["CLEAR_FAULT"].raw = 1
    assert emcy_seen(left, 0x0000, HEARTBEAT_TIMEOUT_S) is not None
    assert firmware[1].state.name == "PRE_OPERATIONAL" and firmware[2].state.name == "FAULT"

    # NMT STOP: heartbeat 04h; then RESET_NODE: a boot-up, the write of 2002h:02 gone
    left.nmt.state = "STOPPED"
    state = left.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S)
    if state != "STOPPED":
        state = left.nmt.wait_for_heartbeat(HEARTBEAT_TIMEOUT_S)
    assert state == "STOPPED"
    left.nmt.state = "RESET"
    left.nmt.wait_for_bootup(HEARTBEAT_TIMEOUT_S)
    assert left.sdo["POSITION_KP"][2].raw == firmware[1].config.defaults_for(1).position_kp
    assert left.sdo[0x1017].raw == 100
