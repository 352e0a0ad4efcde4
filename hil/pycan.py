"""The in-process python-can interface ``hilsim``: join a simulated, timed bus by name.

    bus = can.Bus(interface="hilsim", channel="hil0", bitrate=1_000_000)

Timestamps come from the simulated clock. ``recv(timeout)`` waits in simulated time: the
simulation advances (every emulated node, plant and frame on the wire) until a frame for this
bus arrives or the timeout passes, so a program written for a real bus runs unchanged,
deterministically and faster than real time. ``send_periodic`` runs on the simulated clock too.
"""
from __future__ import annotations

from collections import deque

import can
from can.broadcastmanager import CyclicSendTaskABC, ModifiableCyclicTaskABC

from hil.bus import Frame, NodeState
from hil.clock import NS_PER_S, PRIORITY_DEFAULT
from hil.world import get_world

RX_QUEUE_SIZE = 65536


def frame_from_message(msg: can.Message) -> Frame:
    if msg.is_fd:
        raise can.CanOperationError("hilsim models classic CAN 2.0 only, not CAN FD")
    if msg.is_error_frame:
        raise can.CanOperationError("an error frame cannot be sent; inject a 'corrupt' fault instead")
    try:
        if msg.is_remote_frame:
            return Frame(msg.arbitration_id, b"", msg.is_extended_id, True, msg.dlc)
        return Frame(msg.arbitration_id, bytes(msg.data[:msg.dlc]), msg.is_extended_id)
    except ValueError as exc:
        raise can.CanOperationError(str(exc)) from None


def message_from_frame(frame: Frame, t_ns: int, channel: str, is_rx: bool = True) -> can.Message:
    return can.Message(timestamp=t_ns / NS_PER_S, arbitration_id=frame.can_id,
                       is_extended_id=frame.is_extended, is_remote_frame=frame.is_remote,
                       dlc=frame.length, data=frame.data, channel=channel, is_rx=is_rx)


class _SimCyclicTask(ModifiableCyclicTaskABC):
    """``send_periodic`` on the simulated clock (python-can's own uses a wall-clock thread)."""

    def __init__(self, bus: "HilSimBus", messages, period: float, duration: float | None):
        super().__init__(messages, period)
        self._bus = bus
        self._index = 0
        scheduler = bus.world.scheduler
        self._until_ns = None if duration is None else scheduler.now_ns + round(duration * NS_PER_S)
        self._task = scheduler.every(round(period * NS_PER_S), self._fire, priority=PRIORITY_DEFAULT)

    def _fire(self, t_ns: int) -> None:
        if self._until_ns is not None and t_ns >= self._until_ns:
            self._task.cancel()
            return
        msg = self.messages[self._index % len(self.messages)]
        self._index += 1
        self._bus.send(msg)

    def stop(self) -> None:
        self._task.cancel()


class HilSimBus(can.BusABC):
    """A python-can bus on a ``hil`` simulated bus (one node on the wire per instance)."""

    def __init__(self, channel: str = "hil0", can_filters=None, bitrate: int | None = None,
                 receive_own_messages: bool = False, node_name: str | None = None,
                 queue_size: int = 64, **kwargs):
        channel = str(channel or "hil0")
        try:
            self.world = get_world(channel, bitrate)
            name = node_name or f"pycan{len(self.world.bus.nodes)}"
            self.node = self.world.bus.attach(name, queue_size=queue_size)
        except ValueError as exc:
            raise can.CanInitializationError(str(exc)) from None
        self.channel_info = f"hilsim {channel} ({self.world.bus.bitrate_bps} bit/s, node {name})"
        self._channel = channel
        self._rx: deque[can.Message] = deque()
        self.rx_overflows = 0
        self.node.listeners.append(self._on_frame)
        if receive_own_messages:
            self.node.on_transmitted.append(self._on_own_frame)
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def _on_frame(self, frame: Frame, t_ns: int) -> None:
        if len(self._rx) >= RX_QUEUE_SIZE:
            self.rx_overflows += 1
            return
        self._rx.append(message_from_frame(frame, t_ns, self._channel))

    def _on_own_frame(self, frame: Frame, t_ns: int) -> None:
        self._rx.append(message_from_frame(frame, t_ns, self._channel, is_rx=False))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self.node.send(frame_from_message(msg)):
            raise can.CanOperationError(f"transmit queue of {self.node.name} is full ({self.node.queue_size} frames)")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """Wait in simulated time; filters apply as in python-can's ``BusABC.recv``."""
        scheduler = self.world.scheduler
        deadline = None if timeout is None else scheduler.now_ns + max(0, round(timeout * NS_PER_S))
        rx = self._rx
        while True:
            if not scheduler.run_until_true(lambda: bool(rx), deadline):
                return None
            msg = rx.popleft()
            if self._matches_filters(msg):
                return msg

    def _recv_internal(self, timeout: float | None):
        msg = self.recv(timeout)
        return msg, True

    def _send_periodic_internal(self, msgs, period: float, duration: float | None = None,
                                autostart: bool = True, modifier_callback=None) -> CyclicSendTaskABC:
        if modifier_callback is not None:
            raise can.CanOperationError("hilsim send_periodic does not support modifier_callback")
        return _SimCyclicTask(self, msgs, period, duration)

    @property
    def state(self) -> can.BusState:
        state = self.node.state
        if state is NodeState.ERROR_ACTIVE:
            return can.BusState.ACTIVE
        if state is NodeState.ERROR_PASSIVE:
            return can.BusState.PASSIVE
        return can.BusState.ERROR

    @property
    def sim_time_s(self) -> float:
        return self.world.scheduler.now_s

    def shutdown(self) -> None:
        if not self._is_shutdown:
            self.world.bus.detach(self.node)
        super().shutdown()

    @staticmethod
    def _detect_available_configs():
        return [{"interface": "hilsim", "channel": "hil0"}]
