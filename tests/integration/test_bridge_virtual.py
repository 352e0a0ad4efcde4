"""The bridge between a simulated bus and a python-can bus: python-can ``virtual`` (always), and
vcan0 where the kernel has AF_CAN and the interface exists (skipped otherwise)."""
import socket
import uuid

import can
import pytest

from hil.bridge import Bridge
from hil.bus import FdFrame, Frame, SimBus
from hil.clock import NS_PER_MS, Scheduler

from _socketcand_helpers import HEARTBEAT_ID, RawClient, served


def _virtual_pair():
    channel = f"bridge-{uuid.uuid4().hex[:8]}"
    return (can.Bus(interface="virtual", channel=channel),
            can.Bus(interface="virtual", channel=channel))


def _sim_with_mcu(**bus_options):
    """A lockstep bus with one node, "mcu", whose received frames land in ``heard``."""
    sched = Scheduler()
    bus = SimBus(sched, **bus_options)
    mcu = bus.attach("mcu")
    heard = []
    mcu.listeners.append(lambda f, t: heard.append((f, t)))
    return sched, bus, mcu, heard


def test_lockstep_bridge_both_ways_without_echo():
    sched, bus, mcu, heard = _sim_with_mcu()
    external, outside = _virtual_pair()
    try:
        bridge = Bridge(bus, external)
        # sim → external: the frame leaves when it ends on the simulated wire
        mcu.send(Frame(0x100, b"\x01\x02"))
        sched.run_until(NS_PER_MS)
        msg = outside.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x100 and bytes(msg.data) == b"\x01\x02"
        # external → sim: injected through the bridge node, takes real bus time
        outside.send(can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\xaa"))
        assert bridge.pump() == 1
        start = sched.now_ns
        sched.run_until(start + NS_PER_MS)
        frame, t = heard[-1]
        assert frame == Frame(0x1234567, b"\xaa", True)
        assert t == start + (frame.bit_length() - 3) * 1000
        # no echo: the injected frame did not go back out, the outgoing one did not come back in
        assert outside.recv(0) is None
        assert bridge.pump() == 0
        assert bridge.status()["to_external"] == 1 and bridge.status()["from_external"] == 1
        # FD and error frames from outside are refused, counted, never raised
        outside.send(can.Message(arbitration_id=0x1, is_fd=True, data=bytes(12), is_extended_id=False))
        assert bridge.pump() == 0 and bridge.from_external_rejected == 1
        bridge.close()
        assert bridge.node not in bus.nodes
    finally:
        external.shutdown()
        outside.shutdown()


@pytest.mark.realtime
@pytest.mark.timeout(60)
def test_realtime_bridge_to_virtual_reaches_socketcand_clients():
    channel = f"bridge-{uuid.uuid4().hex[:8]}"
    outside = can.Bus(interface="virtual", channel=channel)
    try:
        with served(bridge_interface="virtual", bridge_channel=channel) as ts:
            raw = RawClient(ts.port)
            raw.handshake()
            # the emulated heartbeat reaches the external bus
            for _ in range(100):
                msg = outside.recv(3.0)
                assert msg is not None
                if msg.arbitration_id == HEARTBEAT_ID:
                    break
            else:
                raise AssertionError("no heartbeat on the external bus")
            # a frame from the external bus reaches a socketcand client
            outside.send(can.Message(arbitration_id=0x0CD, is_extended_id=False, data=b"\x42"))
            element = raw.until(lambda e: e.startswith("< frame 0CD "), timeout_s=3)
            assert element.endswith(" 42 >")
            # a socketcand client's frame reaches the external bus
            raw.send(b"< send 0EF 1 07 >")
            for _ in range(100):
                msg = outside.recv(3.0)
                assert msg is not None
                if msg.arbitration_id == 0x0EF:
                    break
            assert bytes(msg.data) == b"\x07"
            raw.close()
            bridge = ts.call(ts.service.bridge.status)
    finally:
        outside.shutdown()
    assert bridge["from_external"] == 1 and bridge["to_external_errors"] == 0


def _vcan0_or_skip():
    if not hasattr(socket, "AF_CAN"):
        pytest.skip("this Python/kernel has no AF_CAN (socket.AF_CAN missing)")
    try:
        return can.Bus(interface="socketcan", channel="vcan0")
    except (OSError, can.CanError) as exc:
        pytest.skip(f"vcan0 is not available: {exc}")


@pytest.mark.realtime
@pytest.mark.timeout(60)
def test_realtime_bridge_to_vcan0():
    outside = _vcan0_or_skip()
    try:
        with served(bridge_interface="socketcan", bridge_channel="vcan0") as ts:
            for _ in range(100):
                msg = outside.recv(3.0)
                assert msg is not None
                if msg.arbitration_id == HEARTBEAT_ID:
                    break
            raw = RawClient(ts.port)
            raw.handshake()
            outside.send(can.Message(arbitration_id=0x0CD, is_extended_id=False, data=b"\x42"))
            assert raw.until(lambda e: e.startswith("< frame 0CD "), timeout_s=3).endswith(" 42 >")
            raw.close()
    finally:
        outside.shutdown()


def _virtual_fd_pair():
    channel = f"bridge-fd-{uuid.uuid4().hex[:8]}"
    return tuple(can.Bus(interface="virtual", channel=channel, protocol=can.CanProtocol.CAN_FD) for _ in range(2))


def test_lockstep_bridge_carries_fd_frames_both_ways():
    sched, bus, mcu, heard = _sim_with_mcu(bitrate_bps=1_000_000, data_bitrate_bps=5_000_000)
    external, outside = _virtual_fd_pair()
    try:
        bridge = Bridge(bus, external)
        mcu.send(FdFrame(0x100, bytes(range(20)), bitrate_switch=True))
        sched.run_until(NS_PER_MS)
        msg = outside.recv(1.0)
        assert (msg.is_fd, msg.bitrate_switch, msg.dlc, bytes(msg.data)) == (True, True, 20, bytes(range(20)))
        outside.send(can.Message(arbitration_id=0x18DA00F1, is_fd=True, bitrate_switch=True, data=b"\x5a" * 64))
        assert bridge.pump() == 1
        start = sched.now_ns
        sched.run_until(start + NS_PER_MS)
        frame, t = heard[-1]
        assert frame == FdFrame(0x18DA00F1, b"\x5a" * 64, True, bitrate_switch=True)
        nominal, data = frame.phase_bits()
        assert t == start + (nominal - 3) * 1000 + data * 200
        # what no CAN bus carries is counted with its reason, never raised
        for bad in (can.Message(arbitration_id=0x2, is_fd=True, data=bytes(10)),
                    can.Message(arbitration_id=0x3, bitrate_switch=True, data=bytes(8))):
            outside.send(bad)
        assert bridge.pump() == 0 and bridge.from_external_rejected == 2
        assert "bitrate_switch" in bridge.last_error
        bridge.close()
    finally:
        external.shutdown()
        outside.shutdown()


def test_bridge_refuses_fd_frames_on_a_classic_bus_with_a_reason():
    sched = Scheduler()
    bus = SimBus(sched)
    external, outside = _virtual_fd_pair()
    try:
        bridge = Bridge(bus, external)
        outside.send(can.Message(arbitration_id=0x1, is_fd=True, data=bytes(12)))
        assert bridge.pump() == 0 and bridge.from_external_rejected == 1
        assert "classic CAN only" in bridge.last_error and not bridge.node.tx_queue
        bridge.close()
    finally:
        external.shutdown()
        outside.shutdown()
