"""Fault confinement of one CAN node (ISO 11898-1 §12, Bosch CAN 2.0 part B §8).

Transmit error counter (TEC) and receive error counter (REC):
- a transmitter that detects an error: TEC += 8 (an error-passive transmitter whose only error is a
  missing ACK keeps its TEC: the lone-node exception);
- a receiver that detects an error: REC += 1;
- a successful transmission: TEC -= 1; a successful reception: REC -= 1, or back to 127 from above;
- error-passive when either counter reaches 128; bus-off when TEC exceeds 255;
- bus-off ends after 128 occurrences of 11 consecutive recessive bits: counters reset to 0.

The state follows from the counters (a pure function), except bus-off, which only recovery leaves.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

PASSIVE_THRESHOLD = 128
BUS_OFF_THRESHOLD = 255
RECOVERY_SEQUENCES = 128
RECOVERY_SEQUENCE_BITS = 11
REC_AFTER_PASSIVE_SUCCESS = 127


class NodeState(enum.Enum):
    ERROR_ACTIVE = "error-active"
    ERROR_PASSIVE = "error-passive"
    BUS_OFF = "bus-off"


@dataclass
class ErrorCounters:
    tec: int = 0
    rec: int = 0
    bus_off: bool = False

    @property
    def state(self) -> NodeState:
        if self.bus_off:
            return NodeState.BUS_OFF
        if self.tec >= PASSIVE_THRESHOLD or self.rec >= PASSIVE_THRESHOLD:
            return NodeState.ERROR_PASSIVE
        return NodeState.ERROR_ACTIVE

    def transmit_error(self, ack_error: bool = False) -> None:
        if ack_error and self.state is NodeState.ERROR_PASSIVE:
            return  # ISO 11898-1 fault confinement rule 3, exception 1
        self.tec += 8
        if self.tec > BUS_OFF_THRESHOLD:
            self.bus_off = True

    def receive_error(self) -> None:
        if not self.bus_off:
            self.rec = min(self.rec + 1, 255)

    def transmit_success(self) -> None:
        if self.tec > 0:
            self.tec -= 1

    def receive_success(self) -> None:
        if self.rec > PASSIVE_THRESHOLD - 1:
            self.rec = REC_AFTER_PASSIVE_SUCCESS
        elif self.rec > 0:
            self.rec -= 1

    def recover(self) -> None:
        self.tec = self.rec = 0
        self.bus_off = False
