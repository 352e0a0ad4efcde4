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
p50, p99). asyncio's timers wake with ~1 ms granularity (epoll), so the runner sleeps only until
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
                 clock_ns: Callable[[], int] = time.monotonic_ns):
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        if tolerance_ns < 0:
            raise ValueError(f"tolerance_ns must be >= 0, got {tolerance_ns}")
        self.scheduler = scheduler
        self.rate = float(rate)
        self.tolerance_ns = int(tolerance_ns)
        self._clock_ns = clock_ns
        self.histogram = LatenessHistogram()
        self.after_advance: list[Callable[[], None]] = []  # called after each batch of events
        self._wall0_ns: int | None = None
        self._sim0_ns = scheduler.now_ns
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
        """Run every event due by wall-now, set the clock to wall-now, return the new sim time.

        Call this before injecting input from outside (a socket, an external bus) so the input
        lands at the wall-derived simulated time.
        """
        self.start()
        clock = self._clock_ns
        scheduler = self.scheduler
        target = self.sim_ns_at_wall(clock())
        if self._end_ns is not None and target > self._end_ns:
            target = self._end_ns
        add = self.histogram.add
        wall0, sim0, rate = self._wall0_ns, self._sim0_ns, self.rate
        ran = False
        while True:
            t = scheduler.peek_ns()
            if t is None or t > target:
                break
            add(clock() - (wall0 + int((t - sim0) / rate)))
            scheduler.step()
            ran = True
        if target > scheduler.now_ns:
            scheduler.run_until(target)  # no events left at or before target: only moves the clock
        if ran:
            for hook in self.after_advance:
                hook()
        return scheduler.now_ns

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
            sim_s=(self.scheduler.now_ns - self._sim0_ns) / NS_PER_S,
            rate=self.rate,
        )


def _resolve(waiter: asyncio.Future) -> None:
    if not waiter.done():
        waiter.set_result(None)
