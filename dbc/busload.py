"""Worst-case CAN frame length and bus load of a database's periodic traffic."""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass


def unstuffed_frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Bits of a data frame without stuff bits, including the 3-bit intermission:
    47 + 8n (standard), 67 + 8n (extended)."""
    _check_bytes(n_bytes)
    return (67 if extended else 47) + 8 * n_bytes


def worst_case_frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a CAN 2.0 data frame with ``n_bytes`` data bytes.

    Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis",
    Real-Time Systems 35(3), 2007, eq. (1): C = g + 8n + 13 + floor((g + 8n - 1) / 4), with
    g = 34 (standard) or 54 (extended) the stuffable header/CRC bits; 13 = the unstuffed tail
    (CRC delimiter, ACK, EOF, intermission).
    """
    _check_bytes(n_bytes)
    g = 54 if extended else 34
    return g + 8 * n_bytes + 13 + (g + 8 * n_bytes - 1) // 4


def _check_bytes(n_bytes: int) -> None:
    if isinstance(n_bytes, bool) or not isinstance(n_bytes, int) or not 0 <= n_bytes <= 8:
        raise ValueError(f"n_bytes must be an integer 0..8, got {n_bytes!r}")


@dataclass(frozen=True)
class MessageLoad:
    name: str
    frame_id: int
    is_extended: bool
    length_bytes: int
    worst_case_bits: int
    cycle_time_ms: float
    bitrate: int

    @property
    def frames_per_s(self) -> float:
        return 1000.0 / self.cycle_time_ms

    @property
    def bits_per_s(self) -> float:
        return self.worst_case_bits * self.frames_per_s

    @property
    def percent(self) -> float:
        return 100.0 * self.bits_per_s / self.bitrate

    def as_dict(self) -> dict:
        return {"name": self.name, "frame_id": self.frame_id, "is_extended": self.is_extended,
                "length_bytes": self.length_bytes, "worst_case_bits": self.worst_case_bits,
                "cycle_time_ms": self.cycle_time_ms, "percent": self.percent}


@dataclass(frozen=True)
class BusLoad:
    bitrate: int
    messages: tuple[MessageLoad, ...]

    @property
    def total_percent(self) -> float:
        return sum(m.percent for m in self.messages)

    @property
    def total_bits_per_s(self) -> float:
        return sum(m.bits_per_s for m in self.messages)

    def as_dict(self) -> dict:
        return {"bitrate": self.bitrate, "total_percent": self.total_percent,
                "messages": [m.as_dict() for m in self.messages]}


def bus_load(db, bitrate: int = 1_000_000,
             cycle_times_ms: Mapping[str, float] | None = None,
             only: Iterable[str] | None = None) -> BusLoad:
    """Worst-case load of the periodic messages of ``db`` (a cantools database).

    ``cycle_times_ms`` overrides (or, for an event message, sets) a message's cycle time by name;
    ``only`` restricts the result to the named messages. A message counts when it has a cycle
    time > 0 after the overrides. Unknown names raise ``ValueError``.
    """
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or bitrate <= 0:
        raise ValueError(f"bitrate must be a positive integer, got {bitrate!r}")
    overrides = dict(cycle_times_ms or {})
    names = {m.name for m in db.messages}
    for name, cycle in overrides.items():
        if name not in names:
            raise ValueError(f"cycle_times_ms: unknown message {name!r}")
        if not (isinstance(cycle, (int, float)) and cycle > 0):
            raise ValueError(f"cycle_times_ms: cycle time of {name!r} must be > 0 ms, got {cycle!r}")
    selected = None
    if only is not None:
        selected = set(only)
        unknown = selected - names
        if unknown:
            raise ValueError(f"only: unknown message {sorted(unknown)[0]!r}")
    rows = []
    for msg in sorted(db.messages, key=lambda m: (m.is_extended_frame, m.frame_id)):
        if selected is not None and msg.name not in selected:
            continue
        cycle = overrides.get(msg.name, msg.cycle_time)
        if not cycle:
            continue
        rows.append(MessageLoad(msg.name, msg.frame_id, msg.is_extended_frame, msg.length,
                                worst_case_frame_bits(msg.length, msg.is_extended_frame),
                                float(cycle), bitrate))
    return BusLoad(bitrate, tuple(rows))
