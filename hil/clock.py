"""Simulated time: one scheduler owns the clock, in integer nanoseconds (no float drift).

An event heap in the style of SimPy's ``Environment``: callbacks are scheduled at absolute times,
run in (time, priority, insertion) order, so the same inputs always give the same sequence.
Nothing here reads the wall clock; ``hil.realtime`` paces this same scheduler to it.
"""
from __future__ import annotations

import heapq
import itertools
from typing import Callable

NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000
NS_PER_US = 1_000

# Priorities for events at the same instant: lower runs first. Hardware (plant, ISRs) settles
# before the bus decides who transmits, so frames queued at time t all join the arbitration at t.
PRIORITY_HARDWARE = 0
PRIORITY_DEFAULT = 10
PRIORITY_BUS = 20


def seconds_to_ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


class Event:
    """A scheduled callback. ``cancel()`` removes it lazily (it is skipped when popped)."""

    __slots__ = ("time_ns", "callback", "args", "cancelled")

    def __init__(self, time_ns: int, callback: Callable, args: tuple):
        self.time_ns = time_ns
        self.callback = callback
        self.args = args
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True


class Periodic:
    """A task run every ``period_ns`` from ``start_ns``; times are start + k·period, exact."""

    __slots__ = ("scheduler", "period_ns", "callback", "priority", "next_ns", "_event")

    def __init__(self, scheduler: "Scheduler", period_ns: int, callback: Callable[[int], None],
                 start_ns: int, priority: int):
        if period_ns <= 0:
            raise ValueError(f"period_ns must be positive, got {period_ns}")
        self.scheduler = scheduler
        self.period_ns = period_ns
        self.callback = callback
        self.priority = priority
        self.next_ns = start_ns
        self._event = scheduler.call_at(start_ns, self._fire, priority=priority)

    def _fire(self) -> None:
        now = self.next_ns
        self.next_ns = now + self.period_ns
        self._event = self.scheduler.call_at(self.next_ns, self._fire, priority=self.priority)
        self.callback(now)

    def cancel(self) -> None:
        self._event.cancel()


class Scheduler:
    """The event heap. ``now_ns`` only moves forward, and only here."""

    def __init__(self, start_ns: int = 0):
        self.now_ns = int(start_ns)
        self._heap: list[tuple[int, int, int, Event]] = []
        self._counter = itertools.count()

    @property
    def now_s(self) -> float:
        return self.now_ns / NS_PER_S

    def call_at(self, time_ns: int, callback: Callable, *args, priority: int = PRIORITY_DEFAULT) -> Event:
        if time_ns < self.now_ns:
            raise ValueError(f"cannot schedule in the past: {time_ns} ns < now {self.now_ns} ns")
        event = Event(int(time_ns), callback, args)
        heapq.heappush(self._heap, (event.time_ns, priority, next(self._counter), event))
        return event

    def call_later(self, delay_ns: int, callback: Callable, *args, priority: int = PRIORITY_DEFAULT) -> Event:
        return self.call_at(self.now_ns + int(delay_ns), callback, *args, priority=priority)

    def every(self, period_ns: int, callback: Callable[[int], None], *, start_ns: int | None = None,
              priority: int = PRIORITY_DEFAULT) -> Periodic:
        """Run ``callback(t_ns)`` at start, start + period, ... (start defaults to now)."""
        return Periodic(self, int(period_ns), callback,
                        self.now_ns if start_ns is None else int(start_ns), priority)

    def peek_ns(self) -> int | None:
        """Time of the next live event, or None if there is none."""
        heap = self._heap
        while heap and heap[0][3].cancelled:
            heapq.heappop(heap)
        return heap[0][0] if heap else None

    def step(self) -> bool:
        """Run the next live event; False if there was none."""
        heap = self._heap
        while heap:
            time_ns, _, _, event = heapq.heappop(heap)
            if event.cancelled:
                continue
            self.now_ns = time_ns
            event.callback(*event.args)
            return True
        return False

    def run_until(self, time_ns: int) -> None:
        """Run every event at or before ``time_ns``, then set the clock to ``time_ns``."""
        heap = self._heap
        while heap and heap[0][0] <= time_ns:
            _, _, _, event = heapq.heappop(heap)
            if event.cancelled:
                continue
            self.now_ns = event.time_ns
            event.callback(*event.args)
        if time_ns > self.now_ns:
            self.now_ns = int(time_ns)

    def run_for(self, duration_ns: int) -> None:
        self.run_until(self.now_ns + int(duration_ns))

    def run_until_true(self, condition: Callable[[], bool], deadline_ns: int | None) -> bool:
        """Run events until ``condition()`` holds (checked after each event) or the deadline passes.

        Returns True if the condition held. On a deadline the clock stands at the deadline; with no
        deadline and no events left, returns False with the clock where the last event left it.
        """
        if condition():
            return True
        heap = self._heap
        while heap:
            if deadline_ns is not None and heap[0][0] > deadline_ns:
                break
            _, _, _, event = heapq.heappop(heap)
            if event.cancelled:
                continue
            self.now_ns = event.time_ns
            event.callback(*event.args)
            if condition():
                return True
        if deadline_ns is not None and deadline_ns > self.now_ns:
            self.now_ns = int(deadline_ns)
        return False
