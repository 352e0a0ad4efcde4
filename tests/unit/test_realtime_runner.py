"""RealtimeRunner: the wall ↔ sim map, running what is due, lateness accounting.

All but the last test drive the runner with a fake wall clock (no sleeping, exact times); the last
one is a short, marked realtime test of the asyncio loop itself.
"""
import asyncio

import pytest

from hil.clock import NS_PER_MS, Scheduler
from hil.realtime import LatenessHistogram, RealtimeRunner


class FakeClock:
    def __init__(self, start_ns=5_000_000_000):
        self.now = start_ns

    def __call__(self):
        return self.now


def test_sync_runs_only_what_is_due_and_moves_the_clock_to_wall_now():
    sched, clock = Scheduler(), FakeClock()
    ran = []
    for t in (1, 2, 3):
        sched.call_at(t * NS_PER_MS, lambda t=t: ran.append((t, sched.now_ns)))
    runner = RealtimeRunner(sched, clock_ns=clock)
    runner.start()
    clock.now += 2 * NS_PER_MS + 500_000
    assert runner.sync() == 2_500_000
    assert ran == [(1, 1_000_000), (2, 2_000_000)]
    assert sched.now_ns == 2_500_000
    clock.now += 10 * NS_PER_MS
    runner.sync()
    assert ran[-1] == (3, 3_000_000)
    assert sched.now_ns == 12_500_000


def test_rate_factor_maps_wall_to_sim():
    sched, clock = Scheduler(start_ns=7_000), FakeClock()
    runner = RealtimeRunner(sched, rate=4.0, clock_ns=clock)
    runner.start()
    clock.now += 1_000_000
    assert runner.wall_now_sim_ns() == 7_000 + 4_000_000
    assert runner.wall_ns_at_sim(7_000 + 4_000_000) == clock.now


def test_lateness_is_measured_per_event_against_its_wall_due_time():
    sched, clock = Scheduler(), FakeClock()
    runner = RealtimeRunner(sched, tolerance_ns=2 * NS_PER_MS, clock_ns=clock)
    # Each event costs 3 ms of "wall" time: the second one runs late by 3 ms, the third by 6 ms.
    def slow():
        clock.now += 3 * NS_PER_MS
    for t in (0, 0, 0):
        sched.call_at(t, slow)
    runner.start()
    runner.sync()
    report = runner.report()
    assert report.events == 3
    assert report.max_lateness_ns == 6 * NS_PER_MS
    assert report.late_events == 2
    # percentiles are reported as the upper edge of their 10 µs bin: never below the truth
    assert report.p50_lateness_ns == 3 * NS_PER_MS + 10_000


def test_input_lands_at_the_wall_derived_time():
    sched, clock = Scheduler(), FakeClock()
    runner = RealtimeRunner(sched, clock_ns=clock)
    runner.start()
    clock.now += 1_234_567
    got = []
    t = runner.sync()
    sched.call_at(t, lambda: got.append(sched.now_ns))
    runner.sync()
    assert got == [1_234_567]


def test_histogram_percentiles_and_counts():
    h = LatenessHistogram(bin_ns=10, bins=100)
    for v in [0] * 98 + [500, 5_000]:
        h.add(v)
    assert h.total == 100
    assert h.max_ns == 5_000
    assert h.percentile_ns(0.5) == 10        # upper edge of the 0..10 ns bin
    assert h.percentile_ns(0.99) == 510
    assert h.percentile_ns(1.0) == 5_000     # the overflow bin reports the exact max
    assert h.count_above(100) == 2
    h.add(-5)                                # early counts as on time
    assert h.counts[0] == 99


@pytest.mark.parametrize("kwargs, word", [({"rate": 0}, "rate"), ({"rate": -1}, "rate"),
                                          ({"tolerance_ns": -1}, "tolerance_ns")])
def test_bad_arguments_name_themselves(kwargs, word):
    with pytest.raises(ValueError, match=word):
        RealtimeRunner(Scheduler(), **kwargs)


@pytest.mark.realtime
@pytest.mark.timeout(20)
def test_run_paces_events_to_the_wall_clock():
    """0.3 s of a 10 ms periodic task at rate 1, then 0.3 s at rate 3: events in order, on the
    simulated grid exactly, and the wall time taken follows the rate."""
    sched = Scheduler()
    seen = []
    sched.every(10 * NS_PER_MS, seen.append)
    runner = RealtimeRunner(sched)
    report = asyncio.run(runner.run(0.3))
    assert sched.now_ns == 300 * NS_PER_MS
    assert seen == [k * 10 * NS_PER_MS for k in range(31)]
    assert report.events == 31
    assert 0.29 < report.wall_s < 2.0
    fast = RealtimeRunner(sched, rate=3.0)
    report = asyncio.run(fast.run(0.3))
    assert seen[-1] == 600 * NS_PER_MS
    assert 0.09 < report.wall_s < 1.0
