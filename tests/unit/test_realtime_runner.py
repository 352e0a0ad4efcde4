"""RealtimeRunner: the wall ↔ sim map, running what is due, lateness accounting.

All but the last test drive the runner with a fake wall clock (no sleeping, exact times); the last
one is a short, marked realtime test of the asyncio loop itself.
"""
import asyncio

import pytest

from hil.clock import NS_PER_MS, NS_PER_S, Scheduler
from hil.realtime import ArrivalWatch, BehindNotice, LatenessHistogram, RealtimeRunner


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
    runner = RealtimeRunner(sched, tolerance_ns=2 * NS_PER_MS, clock_ns=clock, slice_ns=NS_PER_S)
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
                                          ({"tolerance_ns": -1}, "tolerance_ns"),
                                          ({"slice_ns": 0}, "slice_ns"), ({"max_behind_ns": 0}, "max_behind_ns")])
def test_bad_arguments_name_themselves(kwargs, word):
    with pytest.raises(ValueError, match=word):
        RealtimeRunner(Scheduler(), **kwargs)


def _slow_periodic(period_ns, cost_ns, clock, sched, seen):
    """A periodic task whose every run costs ``cost_ns`` of (fake) wall time."""
    def work(t_ns):
        seen.append(t_ns)
        clock.now += cost_ns
    return sched.every(period_ns, work)


def test_a_slice_ends_after_slice_ns_of_wall_time_and_input_lands_where_the_simulation_is():
    """Events costing 2 ms each, a 5 ms slice: three run (the third starts at 4 ms < 5 ms), the
    clock stays at the third's time, and that is where input lands — not at wall-now."""
    sched, clock, seen = Scheduler(), FakeClock(), []
    _slow_periodic(NS_PER_MS, 2 * NS_PER_MS, clock, sched, seen)
    runner = RealtimeRunner(sched, clock_ns=clock, slice_ns=5 * NS_PER_MS)
    runner.start()
    clock.now += 9 * NS_PER_MS            # events 0..9 are due
    assert runner.sync() == 2 * NS_PER_MS
    assert seen == [0, NS_PER_MS, 2 * NS_PER_MS]
    assert runner.sync() == 5 * NS_PER_MS   # wall 15 ms now: events 3, 4, 5
    assert len(seen) == 6 and runner.re_anchors == 0     # 15 ms behind < the default 100 ms bound


def _drive(runner, clock, sched, end_ns):
    """What ``run`` does, on the fake clock: sync, and sleep (jump the clock) to the next due time."""
    landed = []
    while sched.now_ns < end_ns:
        landed.append(runner.sync())
        t = sched.peek_ns()
        due = runner.wall_ns_at_sim(t)
        if due > clock.now:
            clock.now = due
    return landed


def test_a_runner_that_cannot_keep_up_re_anchors_and_runs_every_event_once_in_order():
    """A 1 ms task costing 2 ms of wall time (the simulation can do 0.5x real time), 5 ms slices,
    re-anchoring beyond 10 ms behind. Traced by hand: slices run events 0 | 1-2 | 3-5 | 6-8 |
    9-11, after which event 12 is due at wall 12 ms but it is 24 ms: 12 ms behind -> event 12
    (simulated 12 ms) is anchored to wall 24 ms."""
    sched, clock, seen = Scheduler(), FakeClock(), []
    wall0 = clock.now
    _slow_periodic(NS_PER_MS, 2 * NS_PER_MS, clock, sched, seen)
    notices = []
    runner = RealtimeRunner(sched, clock_ns=clock, slice_ns=5 * NS_PER_MS, max_behind_ns=10 * NS_PER_MS,
                            warn=notices.append, warn_interval_ns=NS_PER_S)
    runner.start()
    for expected_now_ms in (0, 2, 5, 8):
        assert runner.sync() == expected_now_ms * NS_PER_MS
        assert runner.re_anchors == 0
    assert runner.sync() == 11 * NS_PER_MS
    assert runner.re_anchors == 1 and runner.behind_max_ns == 12 * NS_PER_MS
    assert clock.now - wall0 == 24 * NS_PER_MS
    assert runner.wall_ns_at_sim(12 * NS_PER_MS) == clock.now     # re-anchored: sim 12 ms = wall now
    assert len(notices) == 1 and "fell 12 ms behind" in notices[0]
    # Event 12 is due at once; input lands after it, at the anchored time.
    assert runner.sync() == 12 * NS_PER_MS and seen[-1] == 12 * NS_PER_MS
    # On for a simulated second: every event exactly once, in order, on the grid.
    _drive(runner, clock, sched, NS_PER_S)
    assert seen == [k * NS_PER_MS for k in range(len(seen))] and len(seen) >= 1000
    report = runner.report()
    assert report.re_anchors == runner.re_anchors > 1
    # each re-anchoring gave up more than the bound and less than one slice more than it
    assert 10 * NS_PER_MS < report.behind_total_ns / report.re_anchors < 16 * NS_PER_MS
    assert report.effective_rate == pytest.approx(0.5, rel=0.01)   # what the task's cost allows
    # 2 s of wall for the simulated second, one line per warn_interval_ns (1 s): the first at 24 ms,
    # the next at the first re-anchoring after 1.024 s, none after (the next would be >= 2.024 s)
    assert len(notices) == 2 and "times since the last notice" in notices[1]


def test_a_runner_that_keeps_up_never_re_anchors():
    sched, clock, seen = Scheduler(), FakeClock(), []
    _slow_periodic(NS_PER_MS, 300_000, clock, sched, seen)     # 0.3 ms of work per 1 ms
    runner = RealtimeRunner(sched, clock_ns=clock, max_behind_ns=10 * NS_PER_MS)
    runner.start()
    _drive(runner, clock, sched, 200 * NS_PER_MS)
    assert runner.re_anchors == 0 and seen == [k * NS_PER_MS for k in range(201)]
    assert runner.report().effective_rate == pytest.approx(1.0, rel=0.01)


def test_behind_notice_says_it_at_once_then_once_per_interval_with_what_happened_since():
    sched, clock = Scheduler(), FakeClock()
    runner = RealtimeRunner(sched, rate=20, clock_ns=clock)
    runner.start()
    lines = []
    notice = BehindNotice(lines.append, interval_ns=5 * NS_PER_S)
    start = clock.now
    for k, behind_ms in enumerate((150, 120, 400)):        # at wall 0, 1 s, 2 s: one line
        runner.re_anchors += 1
        notice.behind(start + k * NS_PER_S, behind_ms * NS_PER_MS, runner)
    assert len(lines) == 1 and "fell 150 ms behind" in lines[0] and "once since" in lines[0]
    runner.re_anchors += 1
    notice.behind(start + 5 * NS_PER_S, 110 * NS_PER_MS, runner)   # 5 s after the first: the next line
    assert len(lines) == 2
    assert "fell 400 ms behind" in lines[1] and "3 times since the last notice, 4 in all" in lines[1]
    assert "cannot keep rate 20" in lines[1]


def test_arrival_watch_counts_late_gaps_and_the_bunch_after_them_against_the_cycle():
    """A 5 ms cycle: a 16 ms gap is late (> 3 cycles), the 4 frames within 5 ms after it are
    bunched; 1 ms gaps from a faster sender are on time; other ids are not watched."""
    clock, lines = FakeClock(), []
    watch = ArrivalWatch({0x41: ("LeftFoot_Corners", 5 * NS_PER_MS)}, clock_ns=clock, warn=lines.append,
                         warn_interval_ns=NS_PER_S)
    def frames(*gaps_ms, fid=0x41):
        for gap in gaps_ms:
            clock.now += int(gap * NS_PER_MS)
            watch.saw(fid)
    frames(0, 1, 1, 1, 15)             # 15 ms = 3 cycles: not yet late
    assert watch.late == 0 and lines == []
    frames(16, 0.1, 0.1, 0.1, 0.1, 5)  # late, four bunched within 5 ms, then one 5 ms later
    st = watch.status()["LeftFoot_Corners"]
    assert st == {"cycle_ms": 5.0, "frames": 11, "late": 1, "bunched": 4, "max_gap_ms": 16.0}
    assert len(lines) == 1 and lines[0].startswith("LeftFoot_Corners arrived 16 ms after the previous one (cycle 5 ms)")
    frames(100, 1, 20, fid=0x41)       # two more late gaps (and one bunched) within the second: no new line
    frames(500, fid=0x999)             # not watched
    assert watch.late == 3 and len(lines) == 1
    clock.now += NS_PER_S
    frames(30)
    assert len(lines) == 2 and "3 late gaps since the last notice" in lines[1]
    assert watch.summary() == ("frames arrived late: LeftFoot_Corners 4 times (longest gap 1530 ms, cycle 5 ms, "
                               "5 bunched after)")


def test_arrival_watch_on_time_says_nothing():
    clock = FakeClock()
    watch = ArrivalWatch({1: ("A", NS_PER_MS)}, clock_ns=clock, warn=pytest.fail)
    for _ in range(100):
        clock.now += NS_PER_MS
        watch.saw(1)
    assert watch.late == 0 and watch.summary() is None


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


@pytest.mark.realtime
@pytest.mark.timeout(60)
def test_run_that_cannot_keep_up_still_serves_callbacks_and_stops_within_a_second():
    """A 1 ms task that busy-waits 5 ms of wall time per run can never keep rate 1: the loop still
    runs other callbacks (as it would read a socket) and returns within 1 s of ``stop()``. Before
    slicing, each catch-up batch was five times longer than the last (~0.16, 0.8, 3.9 s) and
    ``stop()`` at 1 s waited for the batch in progress."""
    import time
    sched = Scheduler()

    def busy(t_ns):
        end = time.monotonic_ns() + 5 * NS_PER_MS
        while time.monotonic_ns() < end:
            pass
    sched.every(NS_PER_MS, busy)
    runner = RealtimeRunner(sched)
    marks = {}

    async def main():
        import threading
        loop = asyncio.get_running_loop()
        marks["start"] = time.monotonic()
        loop.call_later(0.2, lambda: marks.setdefault("callback", time.monotonic()))

        def request_stop():             # from another thread, as a signal reaches the loop
            marks["stop"] = time.monotonic()
            loop.call_soon_threadsafe(runner.stop)
        timer = threading.Timer(1.0, request_stop)
        timer.start()
        try:
            report = await runner.run()
        finally:
            timer.cancel()
        marks["returned"] = time.monotonic()
        return report

    report = asyncio.run(main())
    assert marks["callback"] - marks["start"] < 0.2 + 1.0      # not held back by a catch-up batch
    assert marks["returned"] - marks["stop"] < 1.0
    assert report.re_anchors >= 1 and report.effective_rate < 1.0
