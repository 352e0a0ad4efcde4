"""A minimal emulated node that only sends a periodic heartbeat (what ``hil serve`` serves until
the MCU firmware is wired in with ``--robot``).

By default it impersonates an MCU's status frame from ``dbc/robot.dbc`` (``LeftLeg_Status``: ID,
length and ``GenMsgCycleTime`` from the DBC; ``State`` = PRE_OPERATIONAL, ``HeartbeatCounter``
counting mod 16, every other signal 0), so a Brain reading the DBC decodes it. If the DBC cannot be
loaded it falls back to a CANopen-style heartbeat: ID 0x700 + node id, 1 byte state, 100 ms.
"""
from __future__ import annotations

from hil.bus import Frame, SimBus
from hil.clock import NS_PER_MS, PRIORITY_DEFAULT

DEFAULT_STATUS_MESSAGE = "LeftLeg_Status"
PRE_OPERATIONAL = 1
FALLBACK_BASE_ID = 0x700
FALLBACK_PERIOD_MS = 100


class HeartbeatNode:
    """Send one heartbeat frame every ``period_ns`` from ``start_ns`` on ``bus``."""

    def __init__(self, bus: SimBus, name: str = "heartbeat", message_name: str | None = DEFAULT_STATUS_MESSAGE,
                 node_id: int = 1, state: int = PRE_OPERATIONAL, start_ns: int | None = None):
        self.bus = bus
        self.node = bus.attach(name, queue_size=8)
        self.state = state
        self.counter = 0
        self.sent = 0
        self.rejected = 0
        self._message = None
        self.can_id = FALLBACK_BASE_ID + node_id
        self.period_ns = FALLBACK_PERIOD_MS * NS_PER_MS
        if message_name is not None:
            try:
                import dbc
                message = dbc.load().get_message_by_name(message_name)
            except (ImportError, KeyError, ValueError, OSError):
                message = None
            if message is not None:
                self._message = message
                self.can_id = message.frame_id
                self.period_ns = (message.cycle_time or FALLBACK_PERIOD_MS) * NS_PER_MS
        scheduler = bus.scheduler
        self.task = scheduler.every(self.period_ns, self._beat,
                                    start_ns=scheduler.now_ns if start_ns is None else start_ns,
                                    priority=PRIORITY_DEFAULT)

    def payload(self) -> bytes:
        if self._message is None:
            return bytes([self.state & 0xFF])
        values = {signal.name: 0 for signal in self._message.signals}
        values["State"] = self.state
        values["HeartbeatCounter"] = self.counter
        return self._message.encode(values, strict=False)

    def _beat(self, t_ns: int) -> None:
        frame = Frame(self.can_id, self.payload())
        self.counter = (self.counter + 1) % 16
        if self.node.send(frame):
            self.sent += 1
        else:
            self.rejected += 1

    def stop(self) -> None:
        self.task.cancel()
