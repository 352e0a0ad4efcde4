"""Realtime pacing: the one module that reads the wall clock.

``RealtimeRunner`` paces the same ``hil.clock.Scheduler`` that lockstep runs use (SimPy ``rt``
style: only *how a step waits* changes; the events and their order do not). Simulated time maps to
the wall clock as ``sim = sim0 + rate * (wall - wall0)``. The runner repeatedly runs every event
that is due by "wall now", then awaits (asyncio) until the next event is due or until woken by new
input. Input from the network is injected at the current wall-derived simulated time: call
``sync()`` (which runs everything due and sets the clock to wall-now) and then hand the frame to a
node, then ``wake()``.

It never hides falling behind: every event is timed against its wall due time and the lateness is
kept in a histogram (``OverrunReport``: events run, how many were later than the tolerance, max,
p50, p99).

It degrades instead of spiralling. ``sync()`` runs due events in slices of at most ``slice_ns`` of
wall time and then returns (the loop yields to the sockets and to signal handlers before the next
slice); input that arrives while events are still overdue lands at the simulated time the
simulation has reached. When the next event is more than ``max_behind_ns`` of wall time overdue,
the map is re-anchored: that event's time is mapped to wall now, so simulated time runs slower than
``rate`` and no event is skipped or run twice. Each re-anchoring is counted with how far behind it
was, and ``warn`` (if given) hears of it at once, at most one line per ``warn_interval_ns``. asyncio's timers wake with ~1 ms granularity (epoll), so the runner sleeps only until
``SPIN_S`` before the next event and polls the rest of the way (a busy wait that still serves
the sockets): events then run within microseconds of their due time as long as the CPU keeps up.
The default tolerance is 2 ms.

Single-threaded: the scheduler, the bus and the sockets share the asyncio thread, no locks.
"""
from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass
from typing import Callable

from hil.clock import NS_PER_S, Scheduler

# Lateness histogram: 10 µs bins up to 100 ms, then one overflow bin (the exact max is kept apart).
LATENESS_BIN_NS = 10_000
LATENESS_BINS = 10_000
DEFAULT_TOLERANCE_NS = 2_000_000
# Longest single wait: keeps the loop responsive to a stop request even with an empty heap.
MAX_WAIT_S = 0.05
# The last stretch before an event is polled, not slept: asyncio's timers wake with ~1 ms
# granularity (epoll), which alone would make every 1 kHz tick ~1 ms late. Costs CPU while waiting.
SPIN_S = 0.0015
# Longest run of events between two looks at the sockets and signals (wall time).
DEFAULT_SLICE_NS = 5_000_000
# Wall time the next event may be overdue before simulated time is re-anchored to the wall.
DEFAULT_MAX_BEHIND_NS = 100_000_000
# At most one "behind" line per this much wall time (the first one at once).
DEFAULT_WARN_INTERVAL_NS = 5_000_000_000


@dataclass(frozen=True)
class OverrunReport:
    """How late events ran against the wall clock (all lateness in nanoseconds)."""

    events: int
    late_events: int
    tolerance_ns: int
    max_lateness_ns: int
    p50_lateness_ns: int
    p99_lateness_ns: int
    wall_s: float
    sim_s: float
    rate: float
    re_anchors: int = 0            # times simulated time was re-anchored to the wall
    behind_total_ns: int = 0       # wall time given up by those re-anchorings, summed
    behind_max_ns: int = 0         # the largest single one
    max_behind_ns: int = DEFAULT_MAX_BEHIND_NS

    @property
    def effective_rate(self) -> float:
        """Simulated seconds per wall second over the run (``rate`` when it kept up)."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else self.rate

    def as_dict(self) -> dict:
        return {
            "events": self.events,
            "late_events": self.late_events,
            "tolerance_ms": self.tolerance_ns / 1e6,
            "max_lateness_ms": self.max_lateness_ns / 1e6,
            "p50_lateness_ms": self.p50_lateness_ns / 1e6,
            "p99_lateness_ms": self.p99_lateness_ns / 1e6,
            "wall_s": self.wall_s,
            "sim_s": self.sim_s,
            "rate": self.rate,
            "effective_rate": self.effective_rate,
            "re_anchors": self.re_anchors,
            "behind_total_s": self.behind_total_ns / NS_PER_S,
            "behind_max_s": self.behind_max_ns / NS_PER_S,
            "max_behind_ms": self.max_behind_ns / 1e6,
        }


class LatenessHistogram:
    """Counts of event lateness; cheap to update per event, percentiles at the end."""

    def __init__(self, bin_ns: int = LATENESS_BIN_NS, bins: int = LATENESS_BINS):
        self.bin_ns = bin_ns
        self.counts = [0] * (bins + 1)
        self.total = 0
        self.max_ns = 0

    def add(self, lateness_ns: int) -> None:
        if lateness_ns < 0:
            lateness_ns = 0
        index = lateness_ns // self.bin_ns
        counts = self.counts
        counts[index if index < len(counts) - 1 else len(counts) - 1] += 1
        self.total += 1
        if lateness_ns > self.max_ns:
            self.max_ns = lateness_ns

    def count_above(self, threshold_ns: int) -> int:
        """Events strictly later than ``threshold_ns`` (to bin resolution: bins wholly above it)."""
        first = threshold_ns // self.bin_ns + 1
        return sum(self.counts[first:])

    def percentile_ns(self, q: float) -> int:
        """Upper edge of the bin holding the q-quantile (never below the truth); the max caps it."""
        if self.total == 0:
            return 0
        rank = q * self.total
        seen = 0
        last = len(self.counts) - 1
        for index, count in enumerate(self.counts):
            seen += count
            if seen >= rank and count:
                return self.max_ns if index == last else min((index + 1) * self.bin_ns, self.max_ns)
        return self.max_ns


class RealtimeRunner:
    """Pace ``scheduler`` to the wall clock at ``rate`` × real time (rate 2 = twice as fast)."""

    def __init__(self, scheduler: Scheduler, rate: float = 1.0,
                 tolerance_ns: int = DEFAULT_TOLERANCE_NS,
                 clock_ns: Callable[[], int] = time.monotonic_ns,
                 slice_ns: int = DEFAULT_SLICE_NS, max_behind_ns: int = DEFAULT_MAX_BEHIND_NS,
                 warn: Callable[[str], None] | None = None,
                 warn_interval_ns: int = DEFAULT_WARN_INTERVAL_NS):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        if tolerance_ns < 0:
            raise ValueError(f"tolerance_ns must be >= 0, got {tolerance_ns}")
        if slice_ns <= 0:
            raise ValueError(f"slice_ns must be positive, got {slice_ns}")
        if max_behind_ns <= 0:
            raise ValueError(f"max_behind_ns must be positive, got {max_behind_ns}")
        self.scheduler = scheduler
        self.rate = float(rate)
        self.tolerance_ns = int(tolerance_ns)
        self.slice_ns = int(slice_ns)
        self.max_behind_ns = int(max_behind_ns)
        self._clock_ns = clock_ns
        self.re_anchors = 0
        self.behind_total_ns = 0
        self.behind_max_ns = 0
        self._notice = BehindNotice(warn, warn_interval_ns) if warn is not None else None
        self.histogram = LatenessHistogram()
        self.after_advance: list[Callable[[], None]] = []  # called after each batch of events
        self._wall0_ns: int | None = None
        self._sim0_ns = scheduler.now_ns
        self._run_sim0_ns = scheduler.now_ns     # simulated time at start (re-anchoring moves _sim0_ns)
        self._waiter: asyncio.Future | None = None
        self._stopping = False
        self._started_wall_ns: int | None = None
        self._end_ns: int | None = None  # while ``run(duration_s)`` runs: the clock stops there

    # -- the wall ↔ sim map ----------------------------------------------------------------------
    def start(self) -> None:
        """Anchor simulated now to wall now (done by ``run`` if not called before)."""
        if self._wall0_ns is None:
            self._wall0_ns = self._clock_ns()
            self._sim0_ns = self.scheduler.now_ns
            self._started_wall_ns = self._wall0_ns
            self._run_sim0_ns = self._sim0_ns

    @property
    def started(self) -> bool:
        return self._wall0_ns is not None

    def sim_ns_at_wall(self, wall_ns: int) -> int:
        return self._sim0_ns + int((wall_ns - self._wall0_ns) * self.rate)

    def wall_ns_at_sim(self, sim_ns: int) -> int:
        return self._wall0_ns + int((sim_ns - self._sim0_ns) / self.rate)

    def wall_now_sim_ns(self) -> int:
        """Simulated time that corresponds to wall-now."""
        self.start()
        return self.sim_ns_at_wall(self._clock_ns())

    # -- running -------------------------------------------------------------------------------
    def sync(self) -> int:
        """Run a slice of the events due by wall-now and return the simulated time input lands at.

        Call this before injecting input from outside (a socket, an external bus). When the slice
        ran everything due, the clock moves to wall-now and that is where the input lands; when
        events are still overdue (the slice's ``slice_ns`` of wall time ran out), the clock stays
        where the simulation has got to, and the input lands there.
        """
        self.start()
        clock = self._clock_ns
        scheduler = self.scheduler
        wall_start = clock()
        target = self.sim_ns_at_wall(wall_start)
        if self._end_ns is not None and target > self._end_ns:
            target = self._end_ns
        add = self.histogram.add
        wall0, sim0, rate = self._wall0_ns, self._sim0_ns, self.rate
        slice_end = wall_start + self.slice_ns
        ran = False
        caught_up = True
        while True:
            t = scheduler.peek_ns()
            if t is None or t > target:
                break
            wall = clock()
            if ran and wall >= slice_end:
                caught_up = False
                break
            add(wall - (wall0 + int((t - sim0) / rate)))
            scheduler.step()
            ran = True
        if caught_up:
            if target > scheduler.now_ns:
                scheduler.run_until(target)  # no events left at or before target: only moves the clock
        else:
            self._check_behind(t, clock())
        if ran:
            for hook in self.after_advance:
                hook()
        return scheduler.now_ns

    def _check_behind(self, next_event_ns: int, wall_ns: int) -> None:
        """Re-anchor the map when ``next_event_ns`` is more than ``max_behind_ns`` overdue."""
        behind = wall_ns - self.wall_ns_at_sim(next_event_ns)
        if behind <= self.max_behind_ns:
            return
        # The overdue event <-> wall now: it and what follows run from now on, in order, on the
        # rate's pace (nothing skipped, nothing run twice); the simulation has lost ``behind``.
        self._wall0_ns = wall_ns
        self._sim0_ns = next_event_ns
        self.re_anchors += 1
        self.behind_total_ns += behind
        if behind > self.behind_max_ns:
            self.behind_max_ns = behind
        if self._notice is not None:
            self._notice.behind(wall_ns, behind, self)

    def wake(self) -> None:
        """New input: make ``run`` re-examine the heap now."""
        waiter = self._waiter
        if waiter is not None and not waiter.done():
            waiter.set_result(None)

    def stop(self) -> None:
        self._stopping = True
        self.wake()

    async def run(self, duration_s: float | None = None,
                  until: Callable[[], bool] | None = None) -> OverrunReport:
        """Run in realtime for ``duration_s`` of simulated time (None: until ``stop()``/``until``)."""
        self.start()
        loop = asyncio.get_running_loop()
        scheduler = self.scheduler
        end_ns = None if duration_s is None else scheduler.now_ns + round(duration_s * NS_PER_S)
        self._stopping = False
        self._end_ns = end_ns
        try:
            await self._loop(loop, end_ns, until)
        finally:
            self._end_ns = None
        return self.report()

    async def _loop(self, loop, end_ns: int | None, until) -> None:
        scheduler = self.scheduler
        while not self._stopping:
            now_sim = self.sync()
            if end_ns is not None and now_sim >= end_ns:
                break
            if until is not None and until():
                break
            next_ns = scheduler.peek_ns()
            if end_ns is not None and (next_ns is None or next_ns > end_ns):
                next_ns = end_ns
            if next_ns is None:
                delay_s = MAX_WAIT_S
            else:
                delay_s = (self.wall_ns_at_sim(next_ns) - self._clock_ns()) / NS_PER_S
                if delay_s > MAX_WAIT_S:
                    delay_s = MAX_WAIT_S
            if delay_s <= SPIN_S:
                # behind, or due within the timer's granularity: poll (let I/O callbacks run)
                # instead of sleeping, so events run within microseconds of their due time
                await asyncio.sleep(0)
                continue
            delay_s -= SPIN_S
            waiter = loop.create_future()
            self._waiter = waiter
            handle = loop.call_later(delay_s, _resolve, waiter)
            try:
                await waiter
            finally:
                handle.cancel()
                self._waiter = None

    def report(self) -> OverrunReport:
        h = self.histogram
        wall_s = 0.0
        if self._started_wall_ns is not None:
            wall_s = (self._clock_ns() - self._started_wall_ns) / NS_PER_S
        return OverrunReport(
            events=h.total,
            late_events=h.count_above(self.tolerance_ns),
            tolerance_ns=self.tolerance_ns,
            max_lateness_ns=h.max_ns,
            p50_lateness_ns=h.percentile_ns(0.50),
            p99_lateness_ns=h.percentile_ns(0.99),
            wall_s=wall_s,
            sim_s=(self.scheduler.now_ns - self._run_sim0_ns) / NS_PER_S,
            rate=self.rate,
            re_anchors=self.re_anchors,
            behind_total_ns=self.behind_total_ns,
            behind_max_ns=self.behind_max_ns,
            max_behind_ns=self.max_behind_ns,
        )


class BehindNotice:
    """One line to ``write`` when the runner falls behind: the first at once, then at most one per
    ``interval_ns`` of wall time, each with what happened since the last."""

    def __init__(self, write: Callable[[str], None], interval_ns: int = DEFAULT_WARN_INTERVAL_NS):
        self.write = write
        self.interval_ns = int(interval_ns)
        self.lines = 0
        self._last_wall_ns: int | None = None
        self._since = 0          # re-anchorings not yet reported
        self._since_max_ns = 0

    def behind(self, wall_ns: int, behind_ns: int, runner: "RealtimeRunner") -> None:
        self._since += 1
        self._since_max_ns = max(self._since_max_ns, behind_ns)
        if self._last_wall_ns is not None and wall_ns - self._last_wall_ns < self.interval_ns:
            return
        wall_s = (wall_ns - runner._started_wall_ns) / NS_PER_S
        sim_s = (runner.scheduler.now_ns - runner._run_sim0_ns) / NS_PER_S
        effective = f"{sim_s / wall_s:.3g}" if wall_s > 0 else "?"
        times = "once" if self._since == 1 else f"{self._since} times"
        self.write(f"cannot keep rate {runner.rate:g}: fell {self._since_max_ns / 1e6:.0f} ms behind the wall "
                   f"clock ({times} since the last notice, {runner.re_anchors} in all); simulated time "
                   f"re-anchored, running at {effective}x real time so far")
        self.lines += 1
        self._last_wall_ns = wall_ns
        self._since = 0
        self._since_max_ns = 0


def _resolve(waiter: asyncio.Future) -> None:
    if not waiter.done():
        waiter.set_result(None)


# A periodic frame is late when it comes more than this many of its cycle times after the last.
LATE_CYCLES = 3


class ArrivalWatch:
    """Inter-arrival gaps of periodic frames on the wall clock, against their (DBC) cycle times.

    For a client in realtime (``hil brain``/``hil bench`` on socketcand or a real adapter): a gap
    longer than ``LATE_CYCLES`` cycle times is *late* (the sender fell behind, or this process
    was not scheduled), and the frames that then arrive within one cycle time of it are *bunched*
    (what piled up meanwhile). ``warn`` hears of a late gap at once, at most one line per
    ``warn_interval_ns``. ``cycles`` maps frame id -> (name, cycle_ns); other ids are ignored.
    """

    def __init__(self, cycles: dict[int, tuple[str, int]], clock_ns: Callable[[], int] = time.monotonic_ns,
                 warn: Callable[[str], None] | None = None,
                 warn_interval_ns: int = DEFAULT_WARN_INTERVAL_NS, late_cycles: float = LATE_CYCLES):
        for name, cycle_ns in cycles.values():
            if cycle_ns <= 0:
                raise ValueError(f"{name}: cycle time must be positive, got {cycle_ns} ns")
        self._clock_ns = clock_ns
        self._warn = warn
        self.warn_interval_ns = int(warn_interval_ns)
        self._watched = {fid: _Arrivals(name, int(cycle_ns), int(late_cycles * cycle_ns))
                         for fid, (name, cycle_ns) in cycles.items()}
        self._last_warn_ns: int | None = None
        self._late_since_warn = 0

    def saw(self, frame_id: int) -> None:
        watched = self._watched.get(frame_id)
        if watched is None:
            return
        now = self._clock_ns()
        gap = watched.arrived(now)
        if gap is not None:
            self._late_since_warn += 1
            if self._warn is not None and (self._last_warn_ns is None
                                           or now - self._last_warn_ns >= self.warn_interval_ns):
                more = "" if self._late_since_warn == 1 else f"; {self._late_since_warn} late gaps since the last notice"
                self._warn(f"{watched.name} arrived {gap / 1e6:.0f} ms after the previous one (cycle "
                           f"{watched.cycle_ns / 1e6:g} ms){more}: the sender is behind realtime or this "
                           f"process was held up")
                self._last_warn_ns = now
                self._late_since_warn = 0

    @property
    def late(self) -> int:
        return sum(w.late for w in self._watched.values())

    def status(self) -> dict:
        return {w.name: w.status() for w in self._watched.values()}

    def summary(self) -> str | None:
        """One line about the late ones, or None when every frame came on time."""
        parts = [f"{w.name} {w.late} times (longest gap {w.max_gap_ns / 1e6:.0f} ms, cycle {w.cycle_ns / 1e6:g} ms, "
                 f"{w.bunched} bunched after)" for w in self._watched.values() if w.late]
        return ("frames arrived late: " + "; ".join(parts)) if parts else None


class _Arrivals:
    __slots__ = ("name", "cycle_ns", "late_ns", "frames", "late", "bunched", "max_gap_ns", "_last_ns",
                 "_bunch_until_ns")

    def __init__(self, name: str, cycle_ns: int, late_ns: int):
        self.name, self.cycle_ns, self.late_ns = name, cycle_ns, late_ns
        self.frames = self.late = self.bunched = self.max_gap_ns = 0
        self._last_ns: int | None = None
        self._bunch_until_ns = -1

    def arrived(self, now_ns: int) -> int | None:
        """Count a frame arriving at ``now_ns``; the gap if it was late, else None."""
        last, self._last_ns = self._last_ns, now_ns
        self.frames += 1
        if last is None:
            return None
        gap = now_ns - last
        if gap > self.max_gap_ns:
            self.max_gap_ns = gap
        if gap > self.late_ns:
            self.late += 1
            self._bunch_until_ns = now_ns + self.cycle_ns
            return gap
        if now_ns <= self._bunch_until_ns:
            self.bunched += 1
        return None

    def status(self) -> dict:
        return {"cycle_ms": self.cycle_ns / 1e6, "frames": self.frames, "late": self.late,
                "bunched": self.bunched, "max_gap_ms": self.max_gap_ns / 1e6}
