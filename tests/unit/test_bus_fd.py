"""CAN FD on the timed bus: exact end-of-frame times at two bit rates, arbitration, ESI, errors."""
import pytest

from hil.bus import FaultRule, FdFrame, Frame, NodeState, SimBus
from hil.clock import Scheduler

NOMINAL_NS, DATA_NS = 1000, 200  # 1 Mbit/s arbitration, 5 Mbit/s data phase


def make_bus(*names, data_bitrate_bps=5_000_000):
    scheduler = Scheduler()
    bus = SimBus(scheduler, 1_000_000, data_bitrate_bps=data_bitrate_bps)
    return scheduler, bus, [bus.attach(n) for n in names]


def record(node):
    got = []
    node.listeners.append(lambda frame, t: got.append((frame, t)))
    return got


def duration_ns(frame):
    nominal, data = frame.phase_bits()
    return nominal * NOMINAL_NS + data * DATA_NS


def test_brs_frames_back_to_back_end_at_exact_times():
    scheduler, bus, (a, b, rx) = make_bus("a", "b", "rx")
    got = record(rx)
    first = FdFrame(0x100, bytes(range(64)), bitrate_switch=True)
    second = FdFrame(0x200, b"\xFF" * 12)            # FD without BRS: all nominal
    b.send(second), a.send(first)
    scheduler.run_until(10_000_000)
    nominal, data = first.phase_bits()
    assert data > 500 and second.phase_bits()[1] == 0
    assert [t for _, t in got] == [duration_ns(first) - 3 * NOMINAL_NS,
                                   duration_ns(first) + duration_ns(second) - 3 * NOMINAL_NS]
    assert [f.can_id for f, _ in got] == [0x100, 0x200]
    assert got[0][0].is_fd and got[0][0].bitrate_switch and got[0][0].data == bytes(range(64))
    assert bus.stats.bits == first.bit_length() + second.bit_length()


def test_fd_and_classic_frames_arbitrate_by_id():
    scheduler, bus, (a, b, rx) = make_bus("a", "b", "rx")
    got = record(rx)
    a.send(FdFrame(0x300, bytes(64), bitrate_switch=True))
    b.send(Frame(0x010, bytes(8)))
    scheduler.run_until(1_000_000)
    assert [(f.can_id, f.is_fd) for f, _ in got] == [(0x010, False), (0x300, True)]


def test_classic_only_bus_refuses_fd_frames():
    scheduler = Scheduler()
    node = SimBus(scheduler, 1_000_000).attach("a")
    with pytest.raises(ValueError, match="classic CAN only"):
        node.send(FdFrame(0x1, bytes(12)))
    assert not node.tx_queue


@pytest.mark.parametrize("kwargs, match", [
    ({"data_bitrate_bps": 500_000}, "below the nominal"),
    ({"data_bitrate_bps": 3_000_000}, "divide 1e9"),
])
def test_bad_data_bitrate_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimBus(Scheduler(), 1_000_000, **kwargs)


@pytest.mark.parametrize("kind, kwargs, match", [
    (FdFrame, {"data": bytes(10)}, "no CAN FD length"),
    (FdFrame, {"data": bytes(65)}, "no CAN FD length"),
    (FdFrame, {"data": b"", "is_remote": True}, "no remote frames"),
    (FdFrame, {"data": bytes(12), "dlc": 9}, "not dlc 9"),
    (FdFrame, {"data": b"", "is_extended": False, "can_id": 0x800}, "out of range"),
    (Frame, {"data": bytes(12)}, "at most 8"),
])
def test_bad_frames_are_refused(kind, kwargs, match):
    with pytest.raises(ValueError, match=match):
        kind(**{"can_id": 0x123, **kwargs})


def test_classic_frames_have_no_fd_flags():
    assert (Frame(1).is_fd, Frame(1).bitrate_switch, Frame(1).error_state_indicator) == (False, False, False)
    with pytest.raises(TypeError):
        Frame(1, b"", bitrate_switch=True)


def test_error_passive_transmitter_sends_esi_recessive():
    scheduler, bus, (tx,) = make_bus("tx")
    frame = FdFrame(0x55, b"\x01" * 16, bitrate_switch=True)
    tx.send(frame)
    scheduler.run_until(2_000_000)           # alone: ACK errors until error-passive
    assert tx.state is NodeState.ERROR_PASSIVE and tx.counters.tec == 128
    rx = bus.attach("rx")
    got = record(rx)
    t0 = scheduler.now_ns
    scheduler.run_until(t0 + 1_000_000)
    assert len(got) == 1 and got[0][0].error_state_indicator
    on_wire = FdFrame(0x55, b"\x01" * 16, bitrate_switch=True, error_state_indicator=True)
    sof = got[0][1] + 3 * NOMINAL_NS - duration_ns(on_wire)
    assert t0 <= sof < t0 + 100 * NOMINAL_NS and tx.tx_frames == 1 and not tx.tx_queue


def test_corrupted_fd_frame_flags_error_after_ack_delimiter_and_is_retransmitted():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    got = record(rx)
    events = []
    bus.taps.append(lambda kind, f, t, s: events.append((kind, t)))
    frame = FdFrame(0x7F, bytes(range(48)), is_extended=False, bitrate_switch=True)
    bus.add_fault(FaultRule("corrupt", can_id=0x7F, count=1))
    tx.send(frame)
    scheduler.run_until(1_000_000)
    flag_ns = duration_ns(frame) - 10 * NOMINAL_NS          # EOF (7) and intermission (3) not sent
    retry_sof = flag_ns + (14 + 3) * NOMINAL_NS             # error frame, intermission
    assert events == [("error", flag_ns), ("frame", retry_sof + duration_ns(frame) - 3 * NOMINAL_NS)]
    assert len(got) == 1 and (tx.counters.tec, rx.counters.rec) == (7, 0)


def test_drop_and_delay_faults_act_on_fd_frames_as_on_classic_ones():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    got = record(rx)
    bus.add_fault(FaultRule("drop", can_id=0x10, count=1))
    bus.add_fault(FaultRule("delay", can_id=0x20, delay_ns=200_000))
    dropped = FdFrame(0x10, bytes(32), bitrate_switch=True)
    delayed = FdFrame(0x20, bytes(32), bitrate_switch=True)
    tx.send(dropped)
    tx.send(delayed)
    scheduler.run_until(1_000_000)
    assert duration_ns(dropped) < 200_000       # the wire is idle again when the delayed one is queued
    assert got == [(delayed, 200_000 + duration_ns(delayed) - 3 * NOMINAL_NS)]
    assert (tx.tx_frames, bus.stats.dropped_frames, rx.rx_frames) == (2, 1, 1)
