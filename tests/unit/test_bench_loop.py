"""``BenchLoop`` on a scripted clock and bus (what a wall-clock bus looks like, without the wall)."""
import can
import pytest

from hil.benchlib.loop import BenchLoop, MonotonicClock, SimClock, clock_for

MS = 1_000_000


class ScriptedClock:
    def __init__(self):
        self.t = 0

    def now_ns(self):
        return self.t


class ScriptedBus:
    """recv(timeout) advances the clock to the next scripted arrival or by the timeout (plus
    ``overrun_ns``: a slow host); messages carry the timestamps given in the script."""

    def __init__(self, clock, arrivals=(), overrun_ns=0):
        self.clock = clock
        self.arrivals = sorted(arrivals)           # (arrival_ns, timestamp_s)
        self.overrun_ns = overrun_ns
        self.sent = []

    def send(self, msg, timeout=None):
        self.sent.append((self.clock.t, msg.arbitration_id))

    def recv(self, timeout):
        deadline = self.clock.t + round(timeout * 1e9)
        if self.arrivals and self.arrivals[0][0] <= deadline:
            t, ts = self.arrivals.pop(0)
            self.clock.t = max(self.clock.t, t)
            return can.Message(timestamp=ts, arbitration_id=0x110, data=b"", is_extended_id=False)
        self.clock.t = deadline + self.overrun_ns
        return None


def test_ticks_on_one_grid_across_runs():
    clock = ScriptedClock()
    bus = ScriptedBus(clock, arrivals=[(int(0.4 * MS), 0.0), (int(3.7 * MS), 0.0)])
    loop = BenchLoop(bus, clock, MS)
    tick = lambda t: [(0x010, b"\x00")]  # noqa: E731
    loop.run(0.0025, tick)
    loop.run(0.003, tick)
    assert [t for t, _ in bus.sent] == [0, MS, 2 * MS, 3 * MS, 4 * MS, 5 * MS]
    assert loop.received == 2 and loop.late_ticks == 0


def test_until_ends_a_run_early_and_a_run_without_tick_only_listens():
    clock = ScriptedClock()
    bus = ScriptedBus(clock, arrivals=[(5 * MS, 0.0), (9 * MS, 0.0)])
    loop = BenchLoop(bus, clock, MS)
    end = loop.run(1.0, None, None, until=lambda: loop.received >= 2)
    assert end == 9 * MS and bus.sent == []


def test_timestamp_offset_is_the_best_latency_and_follows_drift():
    clock = ScriptedClock()
    latencies_ms = [0.9, 0.3, 1.7, 0.25, 0.6]
    arrivals = [((k + 1) * 10 * MS, 100.0 + (k + 1) * 0.010 - lat * 1e-3) for k, lat in enumerate(latencies_ms)]
    # Two seconds later the other clock runs 5 ms further behind (a simulation lagging the wall).
    arrivals += [((2000 + k) * MS, 100.0 + (2000 + k) * 1e-3 - 0.005 - 0.0002) for k in range(3)]
    bus = ScriptedBus(clock, arrivals)
    loop = BenchLoop(bus, clock, MS)
    loop.run(0.06)
    assert loop.timestamp_offset_s == pytest.approx(100.0 - 0.25e-3, abs=1e-9)
    assert loop.clock_to_timestamp_s(50 * MS) == pytest.approx(100.05 - 0.25e-3, abs=1e-9)
    loop.run(2.0)
    assert loop.timestamp_offset_s == pytest.approx(100.0 - 0.0052, abs=1e-9)


def test_a_slow_host_skips_missed_ticks_and_counts_them():
    clock = ScriptedClock()
    bus = ScriptedBus(clock, overrun_ns=int(3.5 * MS))
    loop = BenchLoop(bus, clock, MS)
    loop.run(0.02, lambda t: [(0x010, b"\x00")])
    times = [t for t, _ in bus.sent]
    assert loop.late_ticks > 0 and len(times) + loop.late_ticks <= 21
    assert all(b > a for a, b in zip(times, times[1:]))


def test_clock_for_picks_the_simulated_clock_for_hilsim():
    bus = can.Bus(interface="hilsim", channel="loop_unit")
    try:
        clock = clock_for(bus)
        assert isinstance(clock, SimClock) and clock.now_ns() == 0
        bus.recv(0.0123)
        assert clock.now_ns() == 12_300_000
    finally:
        bus.shutdown()
    virtual = can.Bus(interface="virtual", channel="loop_unit")
    try:
        assert isinstance(clock_for(virtual), MonotonicClock)
    finally:
        virtual.shutdown()


def test_period_must_be_positive():
    with pytest.raises(ValueError):
        BenchLoop(None, ScriptedClock(), 0)
