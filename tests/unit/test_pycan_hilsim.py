"""The hilsim python-can interface: simulated time, exact frame spacing, filters, periodic send,
CAN FD, and recv from threads."""
import threading

import can
import pytest

from hil.bus import FdFrame, Frame
from hil.world import drop_world


def msg(can_id, data=bytes(8), extended=False):
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=extended)


@pytest.fixture
def buses():
    opened = [can.Bus(interface="hilsim", channel="t", bitrate=1_000_000) for _ in range(3)]
    yield opened
    for b in opened:
        b.shutdown()


def test_back_to_back_senders_are_one_frame_time_apart(buses):
    a, b, rx = buses
    a.send(msg(0x200, b"\xAA" * 8))
    b.send(msg(0x100, b"\x55" * 8))
    first, second = rx.recv(1.0), rx.recv(1.0)
    assert (first.arbitration_id, second.arbitration_id) == (0x100, 0x200)
    bits_200 = Frame(0x200, b"\xAA" * 8).bit_length()
    bits_100 = Frame(0x100, b"\x55" * 8).bit_length()
    assert round(first.timestamp * 1e9) == (bits_100 - 3) * 1000
    assert round((second.timestamp - first.timestamp) * 1e9) == bits_200 * 1000


def test_recv_timeout_waits_in_simulated_time(buses):
    a, _, _ = buses
    assert a.recv(0.25) is None
    assert a.sim_time_s == pytest.approx(0.25)


def test_filters_and_extended_ids(buses):
    a, b, rx = buses
    rx.set_filters([{"can_id": 0x18FF0001, "can_mask": 0x1FFFFFFF, "extended": True}])
    a.send(msg(0x100))
    b.send(msg(0x18FF0001, b"\x01", extended=True))
    got = rx.recv(0.01)
    assert got.arbitration_id == 0x18FF0001 and got.is_extended_id and got.data == b"\x01"
    assert rx.recv(0.01) is None


def test_send_periodic_runs_on_the_simulated_clock(buses):
    a, _, rx = buses
    task = a.send_periodic(msg(0x321, b"\x01"), period=0.010)
    stamps = [rx.recv(1.0).timestamp for _ in range(5)]
    task.stop()
    assert [round((t2 - t1) * 1e6) for t1, t2 in zip(stamps, stamps[1:])] == [10_000] * 4
    assert rx.recv(0.1) is None


def test_bitrate_mismatch_and_fd_are_refused(buses):
    with pytest.raises(can.CanInitializationError, match="bit/s"):
        can.Bus(interface="hilsim", channel="t", bitrate=500_000)
    with pytest.raises(can.CanOperationError, match="FD"):
        buses[0].send(can.Message(arbitration_id=1, is_fd=True, data=bytes(12)))


def test_state_follows_error_confinement():
    lone = can.Bus(interface="hilsim", channel="alone")
    lone.send(msg(0x10))
    lone.recv(0.05)  # ACK errors until error-passive
    assert lone.state is can.BusState.PASSIVE
    lone.shutdown()


@pytest.fixture
def fd_buses():
    opened = [can.Bus(interface="hilsim", channel="t-fd", fd=True, data_bitrate=5_000_000) for _ in range(2)]
    yield opened
    for b in opened:
        b.shutdown()
    drop_world("t-fd")


def test_fd_frame_with_brs_arrives_at_its_exact_time_with_its_flags(fd_buses):
    a, rx = fd_buses
    assert a.protocol is can.CanProtocol.CAN_FD and "data 5000000 bit/s" in a.channel_info
    a.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(range(64)), is_fd=True,
                       bitrate_switch=True))
    got = rx.recv(1.0)
    nominal, data = FdFrame(0x123, bytes(range(64)), bitrate_switch=True).phase_bits()
    assert round(got.timestamp * 1e9) == (nominal - 3) * 1000 + data * 200
    assert (got.is_fd, got.bitrate_switch, got.error_state_indicator, got.dlc) == (True, True, False, 64)
    assert bytes(got.data) == bytes(range(64))


@pytest.mark.parametrize("message, match", [
    (can.Message(arbitration_id=1, is_fd=True, data=bytes(10)), "no CAN FD length"),
    (can.Message(arbitration_id=1, bitrate_switch=True, data=bytes(8)), "only in CAN FD"),
    (can.Message(arbitration_id=1, is_fd=True, is_remote_frame=True), "no remote frames"),
])
def test_bad_fd_messages_are_refused_at_send(fd_buses, message, match):
    with pytest.raises(can.CanOperationError, match=match):
        fd_buses[0].send(message)


def test_fd_configuration_errors_are_refused_at_open(fd_buses):
    can.Bus(interface="hilsim", channel="t-classic").shutdown()
    with pytest.raises(can.CanInitializationError, match="classic CAN only"):
        can.Bus(interface="hilsim", channel="t-classic", fd=True)
    with pytest.raises(can.CanInitializationError, match="below the nominal"):
        can.Bus(interface="hilsim", channel="t-slow-data", fd=True, data_bitrate=500_000)
    with pytest.raises(can.CanInitializationError, match="data phase at 5000000"):
        can.Bus(interface="hilsim", channel="t-fd", fd=True, data_bitrate=2_000_000)
    with pytest.raises(can.CanInitializationError, match="fd=True"):
        can.Bus(interface="hilsim", channel="t-x", data_bitrate=2_000_000)
    classic_on_fd = can.Bus(interface="hilsim", channel="t-fd")    # joins; receives FD, sends classic
    with pytest.raises(can.CanOperationError, match="fd=True"):
        classic_on_fd.send(can.Message(arbitration_id=1, is_fd=True, data=bytes(12)))
    fd_buses[0].send(can.Message(arbitration_id=2, is_fd=True, data=bytes(12)))
    assert classic_on_fd.recv(0.01).is_fd
    classic_on_fd.shutdown()
    for channel in ("t-classic", "t-slow-data", "t-x"):
        drop_world(channel)


def test_recv_none_blocks_until_another_thread_sends():
    a = can.Bus(interface="hilsim", channel="t-block")
    b = can.Bus(interface="hilsim", channel="t-block")
    got = []
    reader = threading.Thread(target=lambda: got.append(a.recv(None)))
    reader.start()
    reader.join(0.2)
    assert reader.is_alive() and got == []          # idle simulation: recv(None) waits
    b.send(msg(0x42, b"\x01"))
    reader.join(30)
    assert not reader.is_alive()
    assert got[0].arbitration_id == 0x42
    assert round(got[0].timestamp * 1e9) == (Frame(0x42, b"\x01").bit_length() - 3) * 1000
    reader = threading.Thread(target=lambda: got.append(a.recv(None)))
    reader.start()
    a.shutdown()                                    # a shut-down bus ends a waiting recv with None
    reader.join(30)
    assert not reader.is_alive() and got[1] is None
    b.shutdown()
    drop_world("t-block")


def test_a_periodic_task_whose_queue_fills_stops_without_ending_the_simulation():
    """A babbling node holds the wire: the periodic sender's transmit queue fills; as python-can's
    thread-based task, it logs and stops (its ``error`` says why), and the simulation runs on."""
    from hil.world import get_world
    world = get_world("periodic-full", 1_000_000)
    tx = can.Bus(interface="hilsim", channel="periodic-full", queue_size=2)
    rx = can.Bus(interface="hilsim", channel="periodic-full")
    try:
        babbler = world.bus.attach("babbler")
        world.bus.start_babbling(babbler, Frame(0x001, bytes(8)), until_ns=20_000_000)
        task = tx.send_periodic(msg(0x321, b"\x01"), period=0.001)
        frames = [m for m in iter(lambda: rx.recv(0.05), None) if m.arbitration_id == 0x321]
        assert isinstance(task.error, can.CanOperationError) and "full" in str(task.error)
        assert len(frames) == 2                        # the two frames that waited in its queue
        assert rx.sim_time_s > 0.05                    # the simulation went on after the task stopped
    finally:
        tx.shutdown()
        rx.shutdown()
        drop_world("periodic-full")
