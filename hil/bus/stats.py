"""Bus statistics: load (sliding window and total), frames per ID, error frames."""
from __future__ import annotations

import heapq
from collections import deque
from operator import itemgetter

DEFAULT_MAX_IDS = 256


class BoundedIdCounter:
    """Frames per CAN ID in bounded memory: the busiest ``max_ids`` IDs plus an "other" bucket.

    It counts exactly while it holds at most ``2 * max_ids`` IDs (every robot bus: a DBC lists
    tens of IDs). When a new ID would exceed that, it keeps the ``max_ids`` largest counts (ties:
    the IDs seen first) and moves the frames of the rest into ``other_frames``, so memory stays
    flat under any traffic (a flood of distinct IDs included) and ``sum(counts) + other_frames``
    is always the exact number of frames. An ID that was never pruned has its exact count; one
    pruned and seen again counts from its return (its earlier frames are in ``other_frames``).
    """

    def __init__(self, max_ids: int = DEFAULT_MAX_IDS):
        if max_ids <= 0:
            raise ValueError(f"max_ids must be positive, got {max_ids}")
        self.max_ids = max_ids
        self.counts: dict[int, int] = {}
        self.other_frames = 0
        self.pruned_ids = 0       # IDs moved into other_frames, over all prunings

    def add(self, can_id: int) -> None:
        counts = self.counts
        n = counts.get(can_id)
        if n is not None:
            counts[can_id] = n + 1
            return
        if len(counts) >= 2 * self.max_ids:
            self._prune()
        self.counts[can_id] = 1

    def _prune(self) -> None:
        kept = heapq.nlargest(self.max_ids, self.counts.items(), key=itemgetter(1))  # stable on ties
        kept_frames = sum(n for _, n in kept)
        self.other_frames += sum(self.counts.values()) - kept_frames
        self.pruned_ids += len(self.counts) - len(kept)
        self.counts = dict(kept)

    def top(self) -> dict[int, int]:
        """The ``max_ids`` largest counts (by ID); the rest is in ``total()`` minus these."""
        return dict(heapq.nlargest(self.max_ids, self.counts.items(), key=itemgetter(1)))

    def total(self) -> int:
        return sum(self.counts.values()) + self.other_frames

    def __getitem__(self, can_id: int) -> int:
        return self.counts.get(can_id, 0)

    def __contains__(self, can_id: int) -> bool:
        return can_id in self.counts

    def __len__(self) -> int:
        return len(self.counts)

    def items(self):
        return self.counts.items()


class BusStatistics:
    def __init__(self, window_ns: int = 100_000_000, max_ids: int = DEFAULT_MAX_IDS):
        if window_ns <= 0:
            raise ValueError(f"window_ns must be positive, got {window_ns}")
        self.window_ns = window_ns
        self.frames = 0
        self.error_frames = 0
        self.dropped_frames = 0
        self.bits = 0
        self.busy_ns = 0
        self.frames_per_id = BoundedIdCounter(max_ids)
        self._intervals: deque[tuple[int, int]] = deque()  # busy (start, end) within the window

    def busy(self, start_ns: int, end_ns: int) -> None:
        self.busy_ns += end_ns - start_ns
        intervals = self._intervals
        intervals.append((start_ns, end_ns))
        while intervals[0][1] <= start_ns - self.window_ns:
            intervals.popleft()

    def frame(self, can_id: int, bits: int) -> None:
        self.frames += 1
        self.bits += bits
        self.frames_per_id.add(can_id)

    def load(self, now_ns: int) -> float:
        """Busy fraction of the wire since t = 0 (0..1)."""
        return min(self.busy_ns, now_ns) / now_ns if now_ns > 0 else 0.0

    def window_load(self, now_ns: int) -> float:
        """Busy fraction over the last ``window_ns`` (shorter at the start of a run)."""
        start = now_ns - self.window_ns
        intervals = self._intervals
        while intervals and intervals[0][1] <= start:
            intervals.popleft()
        span = min(self.window_ns, now_ns)
        if span <= 0:
            return 0.0
        busy = sum(min(e, now_ns) - max(s, start) for s, e in intervals if s < now_ns)
        return busy / span

    def as_dict(self, now_ns: int) -> dict:
        top = self.frames_per_id.top()
        return {
            "frames": self.frames,
            "error_frames": self.error_frames,
            "dropped_frames": self.dropped_frames,
            "bits": self.bits,
            "load_percent": 100.0 * self.load(now_ns),
            "window_load_percent": 100.0 * self.window_load(now_ns),
            "window_s": self.window_ns / 1e9,
            # the busiest IDs; frames_per_id_other: the frames of every other ID (the two add up)
            "frames_per_id": {f"0x{k:X}": v for k, v in sorted(top.items())},
            "frames_per_id_other": self.frames - sum(top.values()),
        }
