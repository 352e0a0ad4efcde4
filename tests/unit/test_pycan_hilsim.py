"""The hilsim python-can interface: simulated time, exact frame spacing, filters, periodic send."""
import can
import pytest

from hil.bus import Frame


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
