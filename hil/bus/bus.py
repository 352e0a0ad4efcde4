"""The timed CAN bus: frame time from the bitstream, arbitration, fault confinement, faults.

Each attached ``Node`` is one CAN controller with a bounded FIFO transmit queue (as a SocketCAN
qdisc). When the wire goes idle, the heads of all ready queues arbitrate: the lowest arbitration
key wins (``Frame.arbitration_key``), ties by attach order. The winner occupies the wire for its
real bit length at the bit rate; a CAN FD frame with BRS set sends its data phase at the data bit
rate (``Frame.phase_bits``). A bus built without ``data_bitrate_bps`` is classic CAN only and
refuses FD frames (``ValueError`` from ``Node.send``). A successful frame is delivered to every
other connected node at the end of its EOF (its timestamp); the wire is free again three
intermission bits later.

Errors: a corrupted frame ends in an error frame after the ACK delimiter (CRC error), a lone
transmitter gets an ACK error; both are retransmitted automatically. Counters follow
``confinement.ErrorCounters``; a bus-off node rejoins after 128 occurrences of 11 recessive bits,
counted on the wire (the 11 recessive bits that end each frame, and idle time).

All times are integer nanoseconds on the shared ``Scheduler``; nothing here reads a wall clock.
"""
from __future__ import annotations

import dataclasses
from collections import deque
from typing import Callable

import numpy as np

from hil.bus.confinement import RECOVERY_SEQUENCE_BITS, RECOVERY_SEQUENCES, ErrorCounters, NodeState
from hil.bus.faults import FaultInjector, FaultRule
from hil.bus.frame import (ERROR_FRAME_BITS, INTERMISSION_BITS, SUSPEND_TRANSMISSION_BITS, Frame)
from hil.bus.stats import BusStatistics
from hil.clock import PRIORITY_BUS, Event, Scheduler

FrameListener = Callable[[Frame, int], None]
# A tap sees every event on the wire: (kind, frame, t_ns, sender) with kind "frame" or "error".
Tap = Callable[[str, Frame, int, str], None]

# Bits from SOF until the error flag starts, counted back from the frame's full length:
# CRC error → flag after the ACK delimiter (EOF 7 + intermission 3 not sent);
# ACK error → flag at the ACK delimiter (one bit earlier).
CRC_ERROR_TAIL_BITS = 7 + INTERMISSION_BITS
ACK_ERROR_TAIL_BITS = 1 + 7 + INTERMISSION_BITS
# The recessive run that ends every frame: ACK delimiter, EOF, intermission.
RECESSIVE_TAIL_BITS = 1 + 7 + INTERMISSION_BITS


class Node:
    """One CAN controller on the bus."""

    def __init__(self, bus: "SimBus", name: str, index: int, queue_size: int):
        self.bus = bus
        self.name = name
        self.index = index
        self.queue_size = queue_size
        self.tx_queue: deque[Frame] = deque()
        self.counters = ErrorCounters()
        self.connected = True
        self.listeners: list[FrameListener] = []
        self.on_transmitted: list[FrameListener] = []
        self.earliest_tx_ns = 0
        self.tx_frames = 0
        self.rx_frames = 0
        self.tx_errors = 0
        self.queue_overflows = 0
        self.bus_off_count = 0
        self._recovery_sequences = 0
        self._recovery_event: Event | None = None
        self._babble: Frame | None = None

    @property
    def state(self) -> NodeState:
        return self.counters.state

    def send(self, frame: Frame) -> bool:
        """Queue a frame for transmission now; False (and counted) when the queue is full.

        ValueError for a CAN FD frame on a classic-only bus."""
        bus = self.bus
        if frame.is_fd:
            bus.check_frame(frame)
        rule = bus.faults.pick(("delay",), frame.can_id, self.name, bus.scheduler.now_ns) if bus.faults.rules else None
        if rule is not None:
            bus.scheduler.call_later(rule.delay_ns, self._enqueue, frame, priority=PRIORITY_BUS - 1)
            return True
        return self._enqueue(frame)

    def _enqueue(self, frame: Frame) -> bool:
        if len(self.tx_queue) >= self.queue_size:
            self.queue_overflows += 1
            return False
        self.tx_queue.append(frame)
        self.bus._wake()
        return True

    def status(self) -> dict:
        return {
            "node": self.name,
            "state": self.state.value,
            "tec": self.counters.tec,
            "rec": self.counters.rec,
            "connected": self.connected,
            "tx_frames": self.tx_frames,
            "rx_frames": self.rx_frames,
            "tx_errors": self.tx_errors,
            "queue_overflows": self.queue_overflows,
            "bus_off_count": self.bus_off_count,
            "tx_pending": len(self.tx_queue),
        }


class SimBus:
    """A simulated CAN bus at ``bitrate_bps`` on a shared scheduler."""

    def __init__(self, scheduler: Scheduler, bitrate_bps: int = 1_000_000, name: str = "hil0",
                 seed: int = 0, load_window_ns: int = 100_000_000, data_bitrate_bps: int | None = None):
        if bitrate_bps <= 0 or 1_000_000_000 % bitrate_bps:
            raise ValueError(f"bitrate_bps must divide 1e9 ns evenly (e.g. 125000, 500000, 1000000), got {bitrate_bps}")
        if data_bitrate_bps is not None:
            if data_bitrate_bps < bitrate_bps:
                raise ValueError(f"data_bitrate_bps {data_bitrate_bps} is below the nominal {bitrate_bps}")
            if 1_000_000_000 % data_bitrate_bps:
                raise ValueError(f"data_bitrate_bps must divide 1e9 ns evenly (e.g. 2000000, 5000000), got {data_bitrate_bps}")
        self.scheduler = scheduler
        self.bitrate_bps = bitrate_bps
        self.bit_ns = 1_000_000_000 // bitrate_bps
        # CAN FD: None = classic CAN only; otherwise the data phase's bit rate (BRS frames)
        self.data_bitrate_bps = data_bitrate_bps
        self.data_bit_ns = None if data_bitrate_bps is None else 1_000_000_000 // data_bitrate_bps
        self.name = name
        self.rng = np.random.default_rng(seed)
        self.faults = FaultInjector(self.rng)
        self.stats = BusStatistics(load_window_ns)
        self.nodes: list[Node] = []
        self.taps: list[Tap] = []
        self._idle_at_ns = 0          # the wire is free from this time on
        self._arbitration: Event | None = None
        self._recessive_since_ns = 0  # start of the present recessive stretch on the wire
        self._bus_off_count = 0

    # -- nodes ---------------------------------------------------------------------------------
    def attach(self, name: str, queue_size: int = 64) -> Node:
        if any(n.name == name for n in self.nodes):
            raise ValueError(f"a node named {name!r} is already on bus {self.name}")
        if queue_size <= 0:
            raise ValueError(f"queue_size must be positive, got {queue_size}")
        node = Node(self, name, len(self.nodes), queue_size)
        self.nodes.append(node)
        return node

    def detach(self, node: Node) -> None:
        """Remove a node for good (its pending frames are discarded)."""
        node.connected = False
        node.tx_queue.clear()
        if node.counters.bus_off and node._recovery_event is not None:
            node._recovery_event.cancel()
            self._bus_off_count -= 1
        if node in self.nodes:
            self.nodes.remove(node)

    def node(self, name: str) -> Node:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(f"no node named {name!r} on bus {self.name}")

    def disconnect(self, node: Node, until_ns: int | None = None) -> None:
        """Take a node off the wire now (no transmit, receive or ACK), optionally until a time."""
        node.connected = False
        if until_ns is not None:
            self.scheduler.call_at(until_ns, self.reconnect, node, priority=PRIORITY_BUS - 1)

    def reconnect(self, node: Node) -> None:
        node.connected = True
        self._wake()

    def start_babbling(self, node: Node, frame: Frame, until_ns: int | None = None) -> None:
        """Make ``node`` transmit ``frame`` back to back (a babbling idiot) until stopped."""
        node._babble = frame
        node.tx_queue.appendleft(frame)
        self._wake()
        if until_ns is not None:
            self.scheduler.call_at(until_ns, self.stop_babbling, node, priority=PRIORITY_BUS - 1)

    def stop_babbling(self, node: Node) -> None:
        if node._babble is not None and node.tx_queue and node.tx_queue[0] is node._babble:
            node.tx_queue.popleft()
        node._babble = None

    def check_frame(self, frame: Frame) -> None:
        """ValueError unless this bus can carry ``frame`` (a CAN FD frame needs a data bit rate)."""
        if frame.is_fd and self.data_bit_ns is None:
            raise ValueError(f"bus {self.name} is classic CAN only (no data bit rate): it cannot carry a CAN FD frame")

    def add_fault(self, rule: FaultRule) -> FaultRule:
        return self.faults.add(rule)

    # -- the wire ------------------------------------------------------------------------------
    def bits_to_ns(self, bits: int) -> int:
        return bits * self.bit_ns

    @property
    def idle(self) -> bool:
        return self.scheduler.now_ns >= self._idle_at_ns

    def _wake(self) -> None:
        """Make sure an arbitration is scheduled for when the wire is next idle."""
        t = max(self.scheduler.now_ns, self._idle_at_ns)
        if self._arbitration is not None:
            if self._arbitration.time_ns <= t:
                return
            self._arbitration.cancel()  # a suspended passive node's retry; a ready node goes first
        self._arbitration = self.scheduler.call_at(t, self._arbitrate, priority=PRIORITY_BUS)

    def _arbitrate(self) -> None:
        self._arbitration = None
        now = self.scheduler.now_ns
        winner: Node | None = None
        later: int | None = None
        for node in self.nodes:
            if not node.tx_queue or not node.connected or node.counters.bus_off:
                continue
            if node.earliest_tx_ns > now:
                later = node.earliest_tx_ns if later is None else min(later, node.earliest_tx_ns)
                continue
            if winner is None or node.tx_queue[0].arbitration_key < winner.tx_queue[0].arbitration_key:
                winner = node
        if winner is None:
            if later is not None:
                self._arbitration = self.scheduler.call_at(later, self._arbitrate, priority=PRIORITY_BUS)
            return
        self._transmit(winner, winner.tx_queue[0], now)

    def _receivers(self, sender: Node) -> list[Node]:
        return [n for n in self.nodes if n is not sender and n.connected and not n.counters.bus_off]

    def _transmit(self, sender: Node, frame: Frame, sof_ns: int) -> None:
        any_bus_off = self._bus_off_count > 0
        if any_bus_off:
            self._count_recovery_sequences(sof_ns)
        if frame.is_fd:
            frame = self._stamp_error_state(sender, frame)
            nominal_bits, data_bits = frame.phase_bits()
            bits = nominal_bits + data_bits
            end_ns = sof_ns + nominal_bits * self.bit_ns + data_bits * self.data_bit_ns
        else:
            bits = frame.bit_length()
            end_ns = sof_ns + bits * self.bit_ns
        receivers = self._receivers(sender)
        faults = self.faults
        rule = faults.pick(("drop", "corrupt"), frame.can_id, sender.name, sof_ns) if faults.rules else None
        if not receivers:
            self._error_frame(sender, frame, sof_ns, end_ns - ACK_ERROR_TAIL_BITS * self.bit_ns, receivers,
                              ack_error=True)
        elif rule is not None and rule.kind == "corrupt":
            self._error_frame(sender, frame, sof_ns, end_ns - CRC_ERROR_TAIL_BITS * self.bit_ns, receivers,
                              ack_error=False)
        else:
            eof_ns = end_ns - INTERMISSION_BITS * self.bit_ns
            self._occupy(sender, sof_ns, end_ns, end_ns - RECESSIVE_TAIL_BITS * self.bit_ns)
            self.stats.frame(frame.can_id, bits)
            self.scheduler.call_at(eof_ns, self._deliver, sender, frame, receivers,
                                   rule is not None, priority=PRIORITY_BUS)
        if any_bus_off:
            self._reschedule_recoveries()

    @staticmethod
    def _stamp_error_state(sender: Node, frame: Frame) -> Frame:
        """The FD frame as it goes on the wire: ESI recessive iff the transmitter is error-passive
        (ISO 11898-1:2015 §10.4.2.4). The queued frame is replaced, so delivery still finds it."""
        passive = sender.counters.state is NodeState.ERROR_PASSIVE
        if frame.error_state_indicator == passive:
            return frame
        wire = dataclasses.replace(frame, error_state_indicator=passive)
        if sender.tx_queue and sender.tx_queue[0] is frame:
            sender.tx_queue[0] = wire
        if sender._babble is frame:
            sender._babble = wire
        return wire

    def _occupy(self, sender: Node, sof_ns: int, end_ns: int, recessive_from_ns: int) -> None:
        self._idle_at_ns = end_ns
        self._recessive_since_ns = recessive_from_ns
        self.stats.busy(sof_ns, end_ns)
        if sender.state is NodeState.ERROR_PASSIVE:
            sender.earliest_tx_ns = end_ns + SUSPEND_TRANSMISSION_BITS * self.bit_ns
        for node in self.nodes:  # a plain loop: any() over a generator costs more per frame
            if node.tx_queue:
                self._arbitration = self.scheduler.call_at(end_ns, self._arbitrate, priority=PRIORITY_BUS)
                break

    def _deliver(self, sender: Node, frame: Frame, receivers: list[Node], dropped: bool) -> None:
        t = self.scheduler.now_ns
        if sender.tx_queue and sender.tx_queue[0] is frame and frame is not sender._babble:
            sender.tx_queue.popleft()
        sender.counters.transmit_success()
        sender.tx_frames += 1
        for callback in sender.on_transmitted:
            callback(frame, t)
        if dropped:
            self.stats.dropped_frames += 1
        for tap in self.taps:
            tap("drop" if dropped else "frame", frame, t, sender.name)
        for node in receivers:
            if not node.connected or node.counters.bus_off:
                continue  # went away while the frame was on the wire
            node.counters.receive_success()
            if dropped:
                continue
            node.rx_frames += 1
            for listener in node.listeners:
                listener(frame, t)

    def _error_frame(self, sender: Node, frame: Frame, sof_ns: int, flag_ns: int,
                     receivers: list[Node], ack_error: bool) -> None:
        end_ns = flag_ns + (ERROR_FRAME_BITS + INTERMISSION_BITS) * self.bit_ns
        self.stats.error_frames += 1
        self._occupy(sender, sof_ns, end_ns, end_ns - RECESSIVE_TAIL_BITS * self.bit_ns)
        self.scheduler.call_at(flag_ns, self._error_flag, sender, frame, receivers, ack_error, end_ns,
                               priority=PRIORITY_BUS)

    def _error_flag(self, sender: Node, frame: Frame, receivers: list[Node], ack_error: bool,
                    end_ns: int) -> None:
        """The error is detected where its flag starts (ISO 11898-1 error signalling), so the
        counters and the node states change now, not at the frame's start of frame."""
        flag_ns = self.scheduler.now_ns
        was_off = sender.counters.bus_off
        sender.counters.transmit_error(ack_error=ack_error)
        sender.tx_errors += 1
        for node in receivers:
            if node.connected:
                node.counters.receive_error()
        if sender.state is NodeState.ERROR_PASSIVE:   # passive from this error on: suspend transmission
            sender.earliest_tx_ns = end_ns + SUSPEND_TRANSMISSION_BITS * self.bit_ns
        for tap in self.taps:
            tap("error", frame, flag_ns, sender.name)
        if sender.counters.bus_off and not was_off and sender in self.nodes:
            sender.bus_off_count += 1
            self._bus_off_count += 1
            sender._recovery_sequences = 0
            self._schedule_recovery(sender)

    # -- bus-off recovery ----------------------------------------------------------------------
    def _count_recovery_sequences(self, sof_ns: int) -> None:
        """An SOF ends the recessive stretch: bus-off nodes count its whole 11-bit sequences."""
        seq_ns = RECOVERY_SEQUENCE_BITS * self.bit_ns
        for node in self.nodes:
            if node.counters.bus_off and node._recovery_event is not None:
                node._recovery_event.cancel()
                node._recovery_event = None
                node._recovery_sequences += max(0, sof_ns - self._recessive_since_ns) // seq_ns

    def _reschedule_recoveries(self) -> None:
        for node in self.nodes:
            if node.counters.bus_off and node._recovery_event is None:
                self._schedule_recovery(node)

    def _schedule_recovery(self, node: Node) -> None:
        seq_ns = RECOVERY_SEQUENCE_BITS * self.bit_ns
        remaining = max(0, RECOVERY_SEQUENCES - node._recovery_sequences)
        t = max(self.scheduler.now_ns, self._recessive_since_ns + remaining * seq_ns)
        node._recovery_event = self.scheduler.call_at(t, self._recover, node, priority=PRIORITY_BUS - 1)

    def _recover(self, node: Node) -> None:
        node._recovery_event = None
        self._bus_off_count -= 1
        node.counters.recover()
        node._recovery_sequences = 0
        self._wake()

    # -- statistics ----------------------------------------------------------------------------
    def status(self) -> dict:
        now = self.scheduler.now_ns
        return {"bus": self.name, "bitrate_bps": self.bitrate_bps, "data_bitrate_bps": self.data_bitrate_bps,
                "t_s": now / 1e9,
                **self.stats.as_dict(now), "nodes": [n.status() for n in self.nodes]}
