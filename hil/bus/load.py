"""Worst-case CAN frame length, bus load and latency of a database's periodic traffic.

Classic frames count with Davis et al.'s worst-case length; CAN FD frames (cantools' ``is_fd``,
BRS from ``CANFD_BRS``) with the timed bus's own bound (``hil.bus.frame.fd_worst_case_phase_bits``:
the bits at the nominal rate and those at the data rate). Latency is each message's worst-case
response time from its queuing to the end of its frame, by the response-time analysis of Davis,
Burns, Bril, Lukkien (2007) in its sufficient form (no queuing jitter; blocking by the longest
lower-priority frame or the message's own, whichever is longer):

    w = max(B_m, C_m) + sum over higher-priority k of ceil((w + tau_bit) / T_k) * C_k,  R_m = w + C_m

iterated from w = max(B_m, C_m) to its fixed point; ``None`` when ``R_m`` exceeds the period.
"""
from __future__ import annotations

import math

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from dbc.codec import MessageCodec
from hil.bus.frame import fd_worst_case_phase_bits, worst_case_bit_length


def unstuffed_frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Bits of a data frame without stuff bits, including the 3-bit intermission:
    47 + 8n (standard), 67 + 8n (extended)."""
    _check_bytes(n_bytes)
    return (67 if extended else 47) + 8 * n_bytes


def worst_case_frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a CAN 2.0 data frame with ``n_bytes`` data bytes (checked):
    the timed bus's own bound (``hil.bus.frame.worst_case_bit_length``, Davis et al. 2007 eq. 1)."""
    _check_bytes(n_bytes)
    return worst_case_bit_length(n_bytes, extended)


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
    is_fd: bool = False
    data_phase_bits: int = 0           # of worst_case_bits, those sent at data_bitrate (FD with BRS)
    data_bitrate: int | None = None
    worst_case_latency_ns: float | None = None   # response time (BusLoad fills it in)

    @property
    def frames_per_s(self) -> float:
        return 1000.0 / self.cycle_time_ms

    @property
    def bits_per_s(self) -> float:
        return self.worst_case_bits * self.frames_per_s

    @property
    def worst_case_ns(self) -> float:
        """The frame's worst-case duration on the wire."""
        nominal = (self.worst_case_bits - self.data_phase_bits) * 1e9 / self.bitrate
        return nominal + (self.data_phase_bits * 1e9 / self.data_bitrate if self.data_phase_bits else 0.0)

    @property
    def percent(self) -> float:
        nominal_bits = self.worst_case_bits - self.data_phase_bits
        out = 100.0 * (nominal_bits * self.frames_per_s) / self.bitrate
        if self.data_phase_bits:
            out += 100.0 * (self.data_phase_bits * self.frames_per_s) / self.data_bitrate
        return out

    def as_dict(self) -> dict:
        out = {"name": self.name, "frame_id": self.frame_id, "is_extended": self.is_extended,
               "length_bytes": self.length_bytes, "worst_case_bits": self.worst_case_bits,
               "cycle_time_ms": self.cycle_time_ms, "percent": self.percent,
               "worst_case_us": self.worst_case_ns / 1000.0,
               "worst_case_latency_us": (None if self.worst_case_latency_ns is None
                                         else self.worst_case_latency_ns / 1000.0)}
        if self.is_fd:
            out.update(is_fd=True, data_phase_bits=self.data_phase_bits)
        return out


@dataclass(frozen=True)
class BusLoad:
    bitrate: int
    messages: tuple[MessageLoad, ...]
    data_bitrate: int | None = None

    @property
    def total_percent(self) -> float:
        return sum(m.percent for m in self.messages)

    @property
    def total_bits_per_s(self) -> float:
        return sum(m.bits_per_s for m in self.messages)

    @property
    def max_latency_ns(self) -> float | None:
        """The largest worst-case response time (None if a message can miss its period)."""
        latencies = [m.worst_case_latency_ns for m in self.messages]
        return None if any(x is None for x in latencies) else max(latencies, default=0.0)

    def as_dict(self) -> dict:
        out = {"bitrate": self.bitrate, "total_percent": self.total_percent,
               "messages": [m.as_dict() for m in self.messages]}
        if self.data_bitrate is not None:
            out["data_bitrate"] = self.data_bitrate
        max_latency = self.max_latency_ns
        out["max_latency_us"] = None if max_latency is None else max_latency / 1000.0
        return out


def response_times_ns(messages: list[MessageLoad]) -> list[float | None]:
    """Worst-case response time of each message (in priority order, highest first), see the module
    docstring; None where it exceeds the message's period."""
    tau_bit = 1e9 / messages[0].bitrate if messages else 0.0
    costs = [m.worst_case_ns for m in messages]
    periods = [m.cycle_time_ms * 1e6 for m in messages]
    out = []
    for i, c in enumerate(costs):
        start = max(max(costs[i + 1:], default=0.0), c)
        w = start
        while True:
            nxt = start + sum(math.ceil((w + tau_bit) / periods[k]) * costs[k] for k in range(i))
            if nxt + c > periods[i]:
                out.append(None)
                break
            if nxt == w:
                out.append(w + c)
                break
            w = nxt
    return out


def _arbitration_order(msg) -> tuple:
    """Lower first: the bits sent in arbitration (the base ID, a standard frame before an extended)."""
    if msg.is_extended_frame:
        return msg.frame_id >> 18, 1, msg.frame_id
    return msg.frame_id, 0, 0


def _fd_phase_bits(msg) -> tuple[int, int]:
    return fd_worst_case_phase_bits(msg.length, msg.is_extended_frame, MessageCodec(msg).bitrate_switch)


def bus_load(db, bitrate: int = 1_000_000,
             cycle_times_ms: Mapping[str, float] | None = None,
             only: Iterable[str] | None = None, data_bitrate: int | None = None) -> BusLoad:
    """Worst-case load and latency of the periodic messages of ``db`` (a cantools database).

    ``cycle_times_ms`` overrides (or, for an event message, sets) a message's cycle time by name;
    ``only`` restricts the result to the named messages. A message counts when it has a cycle
    time > 0 after the overrides. CAN FD messages need ``data_bitrate`` (the data phase's rate
    with BRS). Unknown names raise ``ValueError``.
    """
    if isinstance(bitrate, bool) or not isinstance(bitrate, int) or bitrate <= 0:
        raise ValueError(f"bitrate must be a positive integer, got {bitrate!r}")
    if data_bitrate is not None and (isinstance(data_bitrate, bool) or not isinstance(data_bitrate, int)
                                     or data_bitrate < bitrate):
        raise ValueError(f"data_bitrate must be an integer at least the bit rate {bitrate}, got {data_bitrate!r}")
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
        if msg.is_fd:
            if data_bitrate is None:
                raise ValueError(f"{msg.name} is a CAN FD frame: give the bus's data_bitrate")
            nominal, data = _fd_phase_bits(msg)
            rows.append(MessageLoad(msg.name, msg.frame_id, msg.is_extended_frame, msg.length,
                                    nominal + data, float(cycle), bitrate, True, data, data_bitrate))
            continue
        rows.append(MessageLoad(msg.name, msg.frame_id, msg.is_extended_frame, msg.length,
                                worst_case_frame_bits(msg.length, msg.is_extended_frame),
                                float(cycle), bitrate))
    by_priority = sorted(range(len(rows)), key=lambda i: _arbitration_order(db.get_message_by_name(rows[i].name)))
    latencies = response_times_ns([rows[i] for i in by_priority])
    for i, latency in zip(by_priority, latencies):
        rows[i] = dataclasses.replace(rows[i], worst_case_latency_ns=latency)
    return BusLoad(bitrate, tuple(rows), data_bitrate)
