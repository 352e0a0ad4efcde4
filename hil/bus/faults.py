"""Fault injection rules for the timed bus.

Per-frame faults are rules matched at the moment a frame wins arbitration (or, for ``delay``,
when a node hands it to its controller):
- ``drop``: the frame is sent and ACKed but lost at every receiver (no error frame);
- ``corrupt``: a receiver sees a CRC error → error frame, error counters move, and the
  transmitter retransmits automatically;
- ``delay``: the frame reaches the node's transmit queue ``delay_ns`` late.

Node faults (disconnect, babbling) are actions on the bus itself: ``SimBus.disconnect`` and
``SimBus.start_babbling``. Randomness comes from the bus's seeded generator.
"""
from __future__ import annotations

from dataclasses import dataclass

KINDS = ("drop", "corrupt", "delay")


@dataclass
class FaultRule:
    kind: str
    can_id: int | None = None        # None: any ID
    node: str | None = None          # None: any sending node
    probability: float = 1.0
    count: int | None = None         # at most this many hits; None: unlimited
    start_ns: int = 0
    end_ns: int | None = None
    delay_ns: int = 0
    hits: int = 0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"fault kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"probability must be in [0, 1], got {self.probability}")
        if self.kind == "delay" and self.delay_ns <= 0:
            raise ValueError("a delay fault needs delay_ns > 0")
        if self.count is not None and self.count < 0:
            raise ValueError(f"count must be >= 0, got {self.count}")

    def matches(self, can_id: int, node: str, t_ns: int) -> bool:
        if self.count is not None and self.hits >= self.count:
            return False
        if t_ns < self.start_ns or (self.end_ns is not None and t_ns >= self.end_ns):
            return False
        return (self.can_id is None or self.can_id == can_id) and (self.node is None or self.node == node)


class FaultInjector:
    def __init__(self, rng):
        self.rules: list[FaultRule] = []
        self._rng = rng

    def add(self, rule: FaultRule) -> FaultRule:
        self.rules.append(rule)
        return rule

    def clear(self) -> None:
        self.rules.clear()

    def pick(self, kinds: tuple[str, ...], can_id: int, node: str, t_ns: int) -> FaultRule | None:
        """The first rule of one of ``kinds`` that matches and fires (draws only when it matches)."""
        for rule in self.rules:
            if rule.kind in kinds and rule.matches(can_id, node, t_ns):
                if rule.probability >= 1.0 or self._rng.random() < rule.probability:
                    rule.hits += 1
                    return rule
        return None
