"""The in-process python-can interface ``hilsim``: join a simulated, timed bus by name.

    bus = can.Bus(interface="hilsim", channel="hil0", bitrate=1_000_000)
    fd_bus = can.Bus(interface="hilsim", channel="fd0", fd=True, data_bitrate=5_000_000)

Timestamps come from the simulated clock. ``recv(timeout)`` waits in simulated time: the
simulation advances (every emulated node, plant and frame on the wire) until a frame for this
bus arrives or the timeout passes, so a program written for a real bus runs unchanged,
deterministically and faster than real time. ``send_periodic`` runs on the simulated clock too.

``recv(None)`` blocks, as python-can promises: the simulation advances until a frame arrives. When
nothing is left to simulate (no event scheduled: no robot, no periodic task, nothing on the wire),
no frame can come from the simulation itself, and the call waits on the wall clock for another
thread to send or schedule something, as a program waits on an idle real bus; a single-threaded
program then waits for ever. Pass a timeout to bound the wait (in simulated time).

Threads: every bus of one channel shares one simulation, guarded by the world's lock, so buses
may be used from several threads (python-can's ``Notifier`` calls ``recv`` in its own). ``recv``
advances the simulation in slices of ``RECV_SLICE_NS`` of simulated time and lets go of the lock
(and of the interpreter, ``time.sleep(0)``) after a slice without a frame, so another thread's
``send`` gets in. The simulation itself stays deterministic; where in simulated time a frame sent
from another thread lands depends on how far the receiving threads have advanced by then.

CAN FD: ``fd=True`` opens (or joins) a CAN FD channel, ``data_bitrate`` its data-phase bit rate
(the nominal one unless given); a classic bus (``fd=False``) sends no FD frame but receives all.
"""
from __future__ import annotations

import logging
import time
from collections import deque

import can
from can.broadcastmanager import CyclicSendTaskABC, ModifiableCyclicTaskABC

from hil.bus import FdFrame, Frame, NodeState
from hil.bus.frame import NOT_FD_FLAGS_ERROR
from hil.clock import NS_PER_S, PRIORITY_DEFAULT
from hil.world import get_world

RX_QUEUE_SIZE = 65536
RECV_SLICE_NS = 1_000_000     # recv lets other threads in after each slice of simulated time
log = logging.getLogger(__name__)
IDLE_WAIT_S = 0.1             # recv(None) on an idle simulation re-checks this often (wall clock)


def frame_from_message(msg: can.Message) -> Frame:
    """The bus frame of a python-can message; CanOperationError for one no CAN bus carries
    (an error frame, an FD length no DLC has, BRS or ESI without FD, an FD remote frame, ...)."""
    if msg.is_error_frame:
        raise can.CanOperationError("an error frame cannot be sent; inject a 'corrupt' fault instead")
    try:
        if msg.is_fd:
            return FdFrame(msg.arbitration_id, bytes(msg.data[:msg.dlc]), msg.is_extended_id, msg.is_remote_frame,
                           None, msg.bitrate_switch, msg.error_state_indicator)
        if msg.bitrate_switch or msg.error_state_indicator:
            raise ValueError(NOT_FD_FLAGS_ERROR)
        if msg.is_remote_frame:
            return Frame(msg.arbitration_id, b"", msg.is_extended_id, True, msg.dlc)
        return Frame(msg.arbitration_id, bytes(msg.data[:msg.dlc]), msg.is_extended_id)
    except ValueError as exc:
        raise can.CanOperationError(str(exc)) from None


def message_from_frame(frame: Frame, t_ns: int, channel: str, is_rx: bool = True) -> can.Message:
    if frame.is_fd:
        return can.Message(timestamp=t_ns / NS_PER_S, arbitration_id=frame.can_id,
                           is_extended_id=frame.is_extended, dlc=len(frame.data), data=frame.data,
                           channel=channel, is_rx=is_rx, is_fd=True, bitrate_switch=frame.bitrate_switch,
                           error_state_indicator=frame.error_state_indicator)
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
        self.error: can.CanOperationError | None = None   # why the task stopped on its own
        with bus.world.lock:
            self._task = scheduler.every(round(period * NS_PER_S), self._fire, priority=PRIORITY_DEFAULT)
            bus.world.notify_activity()

    def _fire(self, t_ns: int) -> None:
        if self._until_ns is not None and t_ns >= self._until_ns:
            self._task.cancel()
            return
        msg = self.messages[self._index % len(self.messages)]
        self._index += 1
        try:
            self._bus.send(msg)
        except can.CanOperationError as exc:
            # As python-can's thread-based task: log, stop, and end only this task (its thread
            # there), never the simulation that ran it. ``error`` keeps why.
            log.warning("hilsim periodic task of 0x%X stopped: %s", msg.arbitration_id, exc)
            self.error = exc
            self._task.cancel()

    def stop(self) -> None:
        self._task.cancel()


class HilSimBus(can.BusABC):
    """A python-can bus on a ``hil`` simulated bus (one node on the wire per instance)."""

    def __init__(self, channel: str = "hil0", can_filters=None, bitrate: int | None = None,
                 receive_own_messages: bool = False, node_name: str | None = None,
                 queue_size: int = 64, fd: bool = False, data_bitrate: int | None = None, **kwargs):
        channel = str(channel or "hil0")
        try:
            self.world = get_world(channel, bitrate, fd=bool(fd), data_bitrate=data_bitrate)
            with self.world.lock:
                name = node_name or f"pycan{len(self.world.bus.nodes)}"
                self.node = self.world.bus.attach(name, queue_size=queue_size)
        except ValueError as exc:
            raise can.CanInitializationError(str(exc)) from None
        bus = self.world.bus
        rates = f"{bus.bitrate_bps} bit/s" + ("" if not fd else f", data {bus.data_bitrate_bps} bit/s")
        self.channel_info = f"hilsim {channel} ({rates}, node {name})"
        self._channel = channel
        self._fd = bool(fd)
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self._rx: deque[can.Message] = deque()
        self._has_rx = self._rx.__len__   # run_until_true's condition, without a Python frame per event
        self._closed = False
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
        frame = frame_from_message(msg)
        if frame.is_fd and not self._fd:
            raise can.CanOperationError("a CAN FD frame needs a bus opened with fd=True")
        world = self.world
        with world.lock:
            try:
                queued = self.node.send(frame)
            except ValueError as exc:
                raise can.CanOperationError(str(exc)) from None
            if world.idle_waiters:
                world.notify_activity()
        if not queued:
            raise can.CanOperationError(f"transmit queue of {self.node.name} is full ({self.node.queue_size} frames)")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """Wait in simulated time; filters apply as in python-can's ``BusABC.recv``.

        ``timeout=None`` blocks until a frame arrives (see the module's docstring for what that
        means on an idle simulation)."""
        world = self.world
        scheduler = world.scheduler
        rx = self._rx
        lock = world.lock
        with lock:
            deadline = None if timeout is None else scheduler.now_ns + max(0, round(timeout * NS_PER_S))
            start_ns = scheduler.now_ns if deadline is not None else scheduler.peek_ns()
            while True:
                while rx:
                    msg = rx.popleft()
                    if self._filters is None or self._matches_filters(msg):
                        return msg
                if self._closed:
                    return None
                if start_ns is None:                  # nothing left to simulate
                    if deadline is not None:
                        scheduler.run_until(max(deadline, scheduler.now_ns))
                        return None
                    world.idle_waiters += 1
                    try:
                        world.activity.wait(IDLE_WAIT_S)  # lets go of the lock while it waits
                    finally:
                        world.idle_waiters -= 1
                    start_ns = scheduler.peek_ns()
                    continue
                end = start_ns + RECV_SLICE_NS
                if deadline is not None and deadline <= end:
                    if scheduler.run_until_true(self._has_rx, deadline):
                        continue
                    return None
                if scheduler.run_until_true(self._has_rx, end):
                    continue
                lock.release()                        # a slice without a frame: let others in
                try:
                    time.sleep(0)
                finally:
                    lock.acquire()
                start_ns = scheduler.peek_ns()        # the next slice starts at the next event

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
            with self.world.lock:
                self.world.bus.detach(self.node)
                self._closed = True
                self.world.notify_activity()  # a recv(None) waiting in another thread returns None
        super().shutdown()

    @staticmethod
    def _detect_available_configs():
        return [{"interface": "hilsim", "channel": "hil0"}]
