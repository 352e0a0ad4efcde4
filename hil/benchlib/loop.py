"""The bench's periodic loop on any python-can bus: "send the frames due, then recv until the next
send time", on an injectable clock.

On the in-process ``hilsim`` bus the clock is the simulation (``bus.sim_time_s``): ``recv(timeout)``
advances simulated time to exactly the next send instant, so a run is lockstep, deterministic and
never touches the wall clock. On any other bus the same loop paces by ``time.monotonic_ns``.

Message timestamps are in the bus's own time base (simulated seconds for hilsim and for a
socketcand server of the simulation, the adapter's clock otherwise). ``BenchLoop`` keeps the
offset ``timestamp - clock`` (its largest value over the last second, i.e. the one with the least
receive latency) so the instants the bench sends something can be put on the timestamps' axis
(convert at send time); on hilsim it is exactly 0.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Iterable, Protocol

import can

NS_PER_S = 1_000_000_000
OFFSET_BUCKET_NS = 250_000_000   # clock-offset estimate: best latency per 0.25 s ...
OFFSET_BUCKETS = 4               # ... over the last second


class Clock(Protocol):
    def now_ns(self) -> int: ...


class SimClock:
    """Simulated time of a hilsim bus (integer ns)."""

    def __init__(self, bus):
        self._bus = bus

    def now_ns(self) -> int:
        return round(self._bus.sim_time_s * NS_PER_S)


class MonotonicClock:
    """Wall-clock pacing for real buses (``time.monotonic_ns``)."""

    def now_ns(self) -> int:
        return time.monotonic_ns()


def clock_for(bus) -> Clock:
    """SimClock for a bus that runs on simulated time (``sim_time_s``), else MonotonicClock."""
    return SimClock(bus) if hasattr(bus, "sim_time_s") else MonotonicClock()


Frame = tuple[int, bytes]


class BenchLoop:
    """Periodic transmission and reception on ``bus`` at ``period_ns`` on ``clock``.

    ``run(duration_s, tick, on_message, until)``: at each send instant k*period from the start,
    ``tick(t_ns)`` returns the frames to send (sent in order); between send instants every
    received message goes to ``on_message(msg)``. ``until()`` (checked after each message and
    each tick) ends the run early. Returns the clock time at the end.
    """

    def __init__(self, bus: can.BusABC, clock: Clock, period_ns: int, fd_frames: dict[int, bool] | None = None):
        """``fd_frames``: frame id -> BRS of the frames to send as CAN FD (``protocol.fd_frames``)."""
        if period_ns <= 0:
            raise ValueError(f"period must be positive, got {period_ns} ns")
        self.bus = bus
        self.fd_frames = dict(fd_frames or {})
        self.clock = clock
        self.period_ns = int(period_ns)
        self.timestamp_offset_s: float | None = None   # message timestamp - clock, at best latency
        self.sent = 0
        self.received = 0
        self.late_ticks = 0         # send instants missed by more than a period (real buses)
        self.send_errors = 0
        self.arrivals = None        # a hil.realtime.ArrivalWatch on real buses: frames late/bunched
        self._next_ns: int | None = None
        self._offset_maxima: list[list] = []        # [bucket, largest offset in it]

    def send(self, frames: Iterable[Frame]) -> None:
        fd = self.fd_frames
        for frame_id, data in frames:
            if fd and frame_id in fd:
                msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, is_fd=True,
                                  bitrate_switch=fd[frame_id])
            else:
                msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)
            try:
                self.bus.send(msg)
                self.sent += 1
            except can.CanOperationError:
                self.send_errors += 1   # a full transmit queue: counted; the next period retries

    def clock_to_timestamp_s(self, t_ns: int) -> float:
        """A clock instant (now or lately) on the message timestamps' axis."""
        return t_ns / NS_PER_S + (self.timestamp_offset_s or 0.0)

    def _received(self, msg: can.Message, on_message) -> None:
        self.received += 1
        if self.arrivals is not None:
            self.arrivals.saw(msg.arbitration_id)
        now = self.clock.now_ns()
        offset = msg.timestamp - now / NS_PER_S
        # Largest offset (least latency) per OFFSET_BUCKET_NS, over the last OFFSET_BUCKETS
        # buckets: follows a slow drift between the two clocks (a simulation paced a little
        # behind the wall clock, an adapter's oscillator) instead of keeping a stale maximum.
        bucket = now // OFFSET_BUCKET_NS
        maxima = self._offset_maxima
        if not maxima or maxima[-1][0] != bucket:
            maxima.append([bucket, offset])
            while maxima and maxima[0][0] <= bucket - OFFSET_BUCKETS:
                maxima.pop(0)
        elif offset > maxima[-1][1]:
            maxima[-1][1] = offset
        self.timestamp_offset_s = max(m[1] for m in maxima)
        if on_message is not None:
            on_message(msg)

    def run(self, duration_s: float, tick: Callable[[int], list[Frame]] | None = None,
            on_message: Callable[[can.Message], None] | None = None,
            until: Callable[[], bool] | None = None) -> int:
        clock, period = self.clock, self.period_ns
        start = clock.now_ns()
        end = start + max(0, round(duration_s * NS_PER_S))
        # One send grid across runs, so phase changes do not shorten a period (the MCU sees an
        # even Sync); restarted when the previous run sent nothing for more than a period.
        next_ns = self._next_ns if self._next_ns is not None and self._next_ns >= start - period else start
        return self._run(end, next_ns, tick, on_message, until)

    def _run(self, end, next_ns, tick, on_message, until) -> int:
        clock, period = self.clock, self.period_ns
        while True:
            now = clock.now_ns()
            if tick is not None and now >= next_ns and next_ns < end:
                self.send(tick(next_ns))
                next_ns += period
                self._next_ns = next_ns
                if now >= next_ns:                # fell behind (wall clock): skip to the grid, count
                    missed = (now - next_ns) // period + 1
                    self.late_ticks += int(missed)
                    next_ns += missed * period
                    self._next_ns = next_ns
                if until is not None and until():
                    return clock.now_ns()
                continue
            if now >= end:
                return now
            deadline = end if tick is None else min(next_ns, end)
            msg = self.bus.recv(max(0.0, (deadline - now) / NS_PER_S))
            if msg is not None:
                self._received(msg, on_message)
                if until is not None and until():
                    return clock.now_ns()


def ms_to_ns(ms: float) -> int:
    if not (math.isfinite(ms) and ms > 0):
        raise ValueError(f"--period-ms: must be positive, got {ms:g}")
    return round(ms * 1_000_000)
