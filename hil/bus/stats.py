"""Bus statistics: load (sliding window and total), frames per ID, error frames."""
from __future__ import annotations

from collections import Counter, deque


class BusStatistics:
    def __init__(self, window_ns: int = 100_000_000):
        if window_ns <= 0:
            raise ValueError(f"window_ns must be positive, got {window_ns}")
        self.window_ns = window_ns
        self.frames = 0
        self.error_frames = 0
        self.dropped_frames = 0
        self.bits = 0
        self.busy_ns = 0
        self.frames_per_id: Counter[int] = Counter()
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
        self.frames_per_id[can_id] += 1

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
        return {
            "frames": self.frames,
            "error_frames": self.error_frames,
            "dropped_frames": self.dropped_frames,
            "bits": self.bits,
            "load_percent": 100.0 * self.load(now_ns),
            "window_load_percent": 100.0 * self.window_load(now_ns),
            "window_s": self.window_ns / 1e9,
            "frames_per_id": {f"0x{k:X}": v for k, v in sorted(self.frames_per_id.items())},
        }
