"""The timed bus: exact simulated times for arbitration, errors, faults (1 bit = 1000 ns)."""
import pytest

from hil.bus import FaultRule, Frame, NodeState, SimBus
from hil.clock import Scheduler

BIT = 1000  # ns at 1 Mbit/s


def make_bus(*names):
    scheduler = Scheduler()
    bus = SimBus(scheduler, 1_000_000)
    nodes = [bus.attach(n) for n in names]
    return scheduler, bus, nodes


def record(node):
    got = []
    node.listeners.append(lambda frame, t: got.append((frame.can_id, t)))
    return got


def test_arbitration_lowest_id_first_back_to_back():
    scheduler, bus, (a, b, c, rx) = make_bus("a", "b", "c", "rx")
    got = record(rx)
    frames = {0x300: Frame(0x300, b"\x11" * 8), 0x100: Frame(0x100, b"\x22" * 8), 0x200: Frame(0x200, b"\x33" * 8)}
    a.send(frames[0x300]), b.send(frames[0x100]), c.send(frames[0x200])
    scheduler.run_until(10_000_000)
    t, expected = 0, []
    for can_id in (0x100, 0x200, 0x300):
        bits = frames[can_id].bit_length()
        expected.append((can_id, t + (bits - 3) * BIT))  # delivered at the end of EOF
        t += bits * BIT                                   # next SOF after the intermission
    assert got == expected


def test_standard_beats_extended_with_same_base_and_data_beats_remote():
    scheduler, bus, (a, b, c, rx) = make_bus("a", "b", "c", "rx")
    got = record(rx)
    a.send(Frame(0x123 << 18, b"\x00", is_extended=True))
    b.send(Frame(0x123, b"", is_remote=True, dlc=1))
    c.send(Frame(0x123, b"\x00"))
    scheduler.run_until(1_000_000)
    assert [cid for cid, _ in got] == [0x123, 0x123, 0x123 << 18]
    assert [n.tx_frames for n in (c, b, a)] == [1, 1, 1]


def test_frame_queued_during_transmission_waits_for_intermission():
    scheduler, bus, (a, b, rx) = make_bus("a", "b", "rx")
    got = record(rx)
    first = Frame(0x400, bytes(8))
    a.send(first)
    scheduler.call_at(5 * BIT, lambda: b.send(Frame(0x001, bytes(1))))  # a lower ID, but too late
    scheduler.run_until(1_000_000)
    second_bits = Frame(0x001, bytes(1)).bit_length()
    assert got == [(0x400, (first.bit_length() - 3) * BIT),
                   (0x001, (first.bit_length() + second_bits - 3) * BIT)]


def test_error_confinement_passive_bus_off_and_recovery_exact_times():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    got = record(rx)
    frame = Frame(0x0AA, bytes(8))
    bits = frame.bit_length()
    error_occupancy = (bits - 10) + 14 + 3  # CRC error flag after ACK delimiter, error frame, IFS
    bus.add_fault(FaultRule("corrupt", can_id=0x0AA, count=32))
    states = []
    tx.send(frame)
    # watch the counters after every error frame
    bus.taps.append(lambda kind, f, t, s: states.append((kind, t)))
    scheduler.run_until(200_000_000)

    # errors 1..16 while error-active, back to back; then error-passive adds 8 suspend bits each
    t, flag_times = 0, []
    for k in range(32):
        flag_times.append(t + (bits - 10) * BIT)
        t += error_occupancy * BIT
        tec_after = 8 * (k + 1)
        if 128 <= tec_after <= 255:
            t += 8 * BIT  # suspend transmission of an error-passive transmitter
    assert [tt for kind, tt in states if kind == "error"] == flag_times
    bus_off_frame_end = flag_times[-1] + (14 + 3) * BIT
    # bus-off after the 32nd error (TEC 256 > 255); recovery after 128 x 11 recessive bits,
    # counted from the error delimiter (the wire is idle afterwards)
    recovery = bus_off_frame_end - 11 * BIT + 128 * 11 * BIT
    assert got == [(0x0AA, recovery + (bits - 3) * BIT)]
    assert tx.bus_off_count == 1
    assert tx.counters.tec == 0 and tx.state is NodeState.ERROR_ACTIVE
    assert rx.counters.rec == 31  # +1 per error frame, -1 for the good one
    assert bus.stats.error_frames == 32


def test_states_on_the_way_to_bus_off():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    bus.add_fault(FaultRule("corrupt", count=32))
    seen = []
    bus.taps.append(lambda kind, f, t, s: seen.append((tx.counters.tec, tx.state)))
    tx.send(Frame(0x10, b"\x01"))
    scheduler.run_until(50_000_000)
    # taps fire at the error flag, after the counters moved
    assert seen[14] == (120, NodeState.ERROR_ACTIVE)
    assert seen[15] == (128, NodeState.ERROR_PASSIVE)
    assert seen[30] == (248, NodeState.ERROR_PASSIVE)
    assert seen[31][1] is NodeState.BUS_OFF


def test_lone_node_ack_errors_stop_at_error_passive():
    scheduler, bus, (lone,) = make_bus("lone")
    lone.send(Frame(0x55, bytes(2)))
    scheduler.run_until(20_000_000)
    assert lone.counters.tec == 128
    assert lone.state is NodeState.ERROR_PASSIVE
    assert lone.bus_off_count == 0 and lone.tx_frames == 0 and len(lone.tx_queue) == 1


def test_bus_off_recovery_counts_traffic_of_others():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    other = bus.attach("other", queue_size=256)
    bus.add_fault(FaultRule("corrupt", node="tx", count=32))
    tx.send(Frame(0x20, bytes(8)))
    assert scheduler.run_until_true(lambda: tx.state is NodeState.BUS_OFF, None)
    # busy traffic from the moment it goes bus-off: the error frame ends in one 11-bit recessive
    # sequence and so does every frame after it, so the 127th frame completes the 128
    got = record(rx)
    for _ in range(200):
        other.send(Frame(0x7F0, bytes(8)))
    scheduler.run_until_true(lambda: tx.state is not NodeState.BUS_OFF, None)
    assert len(got) == 127 and tx.counters.tec == 0
    scheduler.run_until_true(lambda: len(got) == 128, None)
    assert got[-1][0] == 0x20  # its retransmission wins the next arbitration


def test_drop_delay_disconnect_and_babble():
    scheduler, bus, (a, b, rx) = make_bus("a", "b", "rx")
    got = record(rx)
    frame = Frame(0x100, b"\x01\x02")
    bits = frame.bit_length()

    bus.add_fault(FaultRule("drop", can_id=0x100, count=1))
    a.send(frame)
    scheduler.run_until(1_000_000)
    assert got == [] and bus.stats.dropped_frames == 1 and a.tx_frames == 1

    bus.add_fault(FaultRule("delay", can_id=0x100, delay_ns=250_000, count=1))
    t0 = scheduler.now_ns
    a.send(frame)
    scheduler.run_until(t0 + 1_000_000)
    assert got == [(0x100, t0 + 250_000 + (bits - 3) * BIT)]

    got.clear()
    t0 = scheduler.now_ns
    bus.disconnect(rx, until_ns=t0 + 500_000)
    a.send(frame)
    scheduler.run_until(t0 + 1_000_000)
    assert got == []  # rx was off the wire while b ACKed the frame

    got.clear()
    t0 = scheduler.now_ns
    bus.start_babbling(b, Frame(0x000, bytes(8)), until_ns=t0 + 2_000_000)
    a.send(frame)
    scheduler.run_until(t0 + 4_000_000)
    babble_bits = Frame(0x000, bytes(8)).bit_length()
    first_a = next(t for cid, t in got if cid == 0x100)
    assert first_a > t0 + 2_000_000  # starved while the babbler held the wire
    n_babble = sum(1 for cid, _ in got if cid == 0x000)
    assert n_babble == -(-2_000_000 // (babble_bits * BIT))


def test_load_statistics():
    scheduler, bus, (a, rx) = make_bus("a", "rx")
    frame = Frame(0x10, bytes(8))
    for _ in range(50):
        a.send(frame)
    busy = 50 * frame.bit_length() * BIT
    scheduler.run_until(2 * busy)
    assert bus.stats.load(scheduler.now_ns) == pytest.approx(0.5)
    assert bus.stats.frames_per_id[0x10] == 50
    assert bus.status()["nodes"][0]["tx_frames"] == 50


def test_bad_arguments():
    scheduler = Scheduler()
    with pytest.raises(ValueError, match="bitrate"):
        SimBus(scheduler, 333_333)
    bus = SimBus(scheduler)
    bus.attach("x")
    with pytest.raises(ValueError, match="already"):
        bus.attach("x")
    with pytest.raises(ValueError, match="out of range"):
        Frame(0x800)
    with pytest.raises(ValueError, match="at most 8"):
        Frame(1, bytes(9))
    with pytest.raises(ValueError, match="fault kind"):
        FaultRule("explode")


def test_error_counters_change_at_the_error_flag_not_at_the_start_of_frame():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    frame = Frame(0x0AA, bytes(8))
    flag_ns = (frame.bit_length() - 10) * BIT    # CRC error: flag after the ACK delimiter
    bus.add_fault(FaultRule("corrupt", can_id=0x0AA, count=1))
    tx.send(frame)
    scheduler.run_until(flag_ns - 1)
    assert (tx.counters.tec, rx.counters.rec, tx.tx_errors) == (0, 0, 0)
    scheduler.run_until(flag_ns)
    assert (tx.counters.tec, rx.counters.rec, tx.tx_errors) == (8, 1, 1)


def test_bus_off_starts_at_the_flag_of_the_32nd_error():
    scheduler, bus, (tx, rx) = make_bus("tx", "rx")
    frame = Frame(0x0AA, bytes(8))
    bus.add_fault(FaultRule("corrupt", can_id=0x0AA, count=32))
    flags = []
    bus.taps.append(lambda kind, f, t, s: flags.append(t))
    tx.send(frame)
    scheduler.run_until_true(lambda: len(flags) == 31, None)
    scheduler.run_until_true(lambda: tx.bus_off_count == 1, None)
    assert scheduler.now_ns == flags[-1] and len(flags) == 32 and tx.state is NodeState.BUS_OFF
