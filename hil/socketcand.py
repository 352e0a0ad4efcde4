"""A socketcand-compatible server (raw mode) in front of a simulated bus, on asyncio.

Protocol (linux-can/socketcand ``doc/protocol.md``):
``< hi >`` on connect; ``< open CH >`` → ``< ok >`` (``< error could not open bus >`` for an unknown
channel); ``< rawmode >`` / ``< bcmmode >`` / ``< controlmode >`` → ``< ok >``; ``< send ID LEN B0 .. >``
and ``< sendrtr ID LEN >`` (hex ID: up to 3 digits standard, more extended, as python-can's client
writes them; decimal LEN; hex bytes); ``< echo >`` → ``< echo >``. In raw mode every frame on the
bus from *another* node reaches the client as ``< frame ID SEC.USEC HEX >`` (data unspaced
upper-case hex), remote frames as ``< rtr ID SEC.USEC LEN >``, error frames as
``< error CLASS SEC.USEC >`` (SocketCAN error class: 0x008 protocol violation, 0x020 no ACK). In
control mode ``< statistics MS >`` sends ``< stat rbytes rpackets tbytes tpackets >`` every MS ms of
simulated time (0 stops it).

Timestamps (``timestamps=``): ``"epoch"`` (the default) writes wall-clock seconds since 1970, as
socketcand does (it reads each frame's ``SO_TIMESTAMP``, ``src/state_raw.c``), so client logs line
up with real captures: the simulated clock is mapped to ``time.time()`` when the server writes its
first timestamp, and from then on a frame's timestamp is that offset plus its simulated time
(intervals between frames are the exact simulated intervals, at any ``--rate``). ``"sim"`` writes
the simulated time itself (seconds since the simulation started).

CAN FD: socketcand's raw mode (linux-can/socketcand master, ``src/state_raw.c``) reads and writes
classic ``struct can_frame`` only, and python-can's socketcand client parses ``< frame >`` and
``< error >`` elements only (an ``< fdframe >``, as an unmerged socketcand branch writes it, is
"Could not parse"). So FD frames on a served bus are not sent to raw-mode clients: each one is
counted in the client's ``fd_withheld``; ``< sendfd >`` is an unknown command like any other.

Each client is its own ``Node`` on the ``SimBus``: its frames take real bus time, arbitrate and are
ACKed by the others; it does not get its own frames back (as a real socketcand). A client that
sends faster than its node's transmit queue drains waits in the server (up to
``max_input_backlog_bytes``, 1 MiB, about 40,000 frames) and beyond that is throttled through TCP
(reading pauses until the queue has room). Nothing that reaches the server is lost, not even when
the client closes at once (``can.player`` sending a log and exiting): what it sent before the close
— already read, or still in our kernel's receive buffer when the close (or the reset that a close
with unread data becomes) arrives — is put on the bus, and its node leaves once that has been
transmitted (within ``leave_timeout_s`` of simulated time; what is left then is counted as
``frames_discarded``). A close with unread data is an abort (RFC 2525 §2.17), and an abort
flushes what the *client's* kernel has not sent yet (RFC 793 §3.9, ABORT): reading at once keeps
that small, but only a client that closes in order (reads its socket empty first) is sure to get
its last frames across; no server can help there.

Handshake: each ``< hi >`` / ``< ok >`` is its own write, and after the ``< ok >`` to ``< rawmode >``
frames are held for ``handshake_grace_s`` (default 0.1 s, buffered, not lost) because python-can's
client reads that ``< ok >`` with one ``recv`` and compares it exactly: a frame written right behind
it could be glued to it in the client's socket buffer.

Connections that hold a place without using it: a client must open a bus within
``handshake_timeout_s`` of connecting and, until it has, may not stay silent longer than
``idle_timeout_s`` (wall seconds; it gets ``< error ... >`` and is closed, counted as
``timed_out_connections``), so ``max_clients`` silent connections cannot lock everyone else out.
TCP keepalive (after ``keepalive_idle_s`` of silence, 3 probes 10 s apart) finds peers whose host
vanished.

Output: every element is written whole, and elements are coalesced into writes of at most
``max_write_bytes`` (default 512; None: everything a loop iteration produced in one write).
python-can's client reads with ``recv(1024)`` and logs "Got incomplete message" whenever a read
ends inside an element — whenever more than 1024 bytes wait in its socket, since a read does not
keep to write boundaries. So in raw mode, after the ``< ok >``, every element is led by spaces to
a whole number of ``slot_bytes`` (64; a frame element is at most 53 bytes): the stream is then a
sequence of 64-byte slots, and a read of any multiple of 64 bytes ends at an element's end.
Readers skip what lies between elements (socketcand's own parser looks for the next ``<``;
python-can's does the same); ``slot_bytes=None`` writes elements unpadded.

Backpressure: every client has a bounded output buffer (``client_buffer_bytes``, counting asyncio's
own transport buffer; the kernel's socket buffer comes on top, bounded by
``socket_send_buffer_bytes`` if given). A slow reader never stalls the simulation or the other clients: when its
buffer is full, frames for it are dropped and counted (``overflow="drop"``, the default) or the
connection is closed (``overflow="close"``); ``status()`` says which, per client, and keeps running
totals over every client since the start.

Bad input — garbage outside ``< >``, elements over ``max_element_bytes`` (1 KiB), unknown commands,
bad hex, a LEN that does not match the data, more than 8 bytes, non-ASCII — gets one
``< error ... >`` line and is counted; half lines wait for the rest (bounded), abrupt disconnects
just detach that client's node. The server and every other client keep running.

Bound to 127.0.0.1 unless ``allow_remote=True``.
"""
from __future__ import annotations

import asyncio
import ipaddress
import socket
import time
from collections import deque
from typing import Callable

from hil.bus import Frame, SimBus
from hil.bus.frame import EXTENDED_ID_MAX, STANDARD_ID_MAX
from hil.clock import NS_PER_MS, NS_PER_S, PRIORITY_DEFAULT
from hil.addresses import DEFAULT_HOST, DEFAULT_PORT, TIMESTAMPS  # noqa: F401  (re-exported)
from hil.realtime import RealtimeRunner

MAX_ELEMENT_BYTES = 1024
MAX_BUS_NAME = 16
# SocketCAN error classes (linux/can/error.h) used in ``< error CLASS SEC.USEC >``.
CAN_ERR_PROT = 0x008
CAN_ERR_ACK = 0x020
_HEX = frozenset("0123456789abcdefABCDEF")
_MIN_STATISTICS_MS = 10
_CLOSED_CLIENTS_KEPT = 64
# TCP keepalive probes after the idle time (tcp(7): TCP_KEEPINTVL, TCP_KEEPCNT).
KEEPALIVE_INTERVAL_S = 10
KEEPALIVE_PROBES = 3
# What a leaving client's socket may still hold (bounded by the kernel's receive buffer anyway).
_MAX_LEFTOVER_BYTES = 8 << 20
# Running totals over every client (live, leaving and closed) that status() reports.
_TOTALS = ("frames_out", "frames_in", "dropped_out", "bad_input", "frames_discarded", "fd_withheld")

NO_BUS, BCM, RAW, CONTROL = "no-bus", "bcm", "raw", "control"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def format_timestamp(t_ns: int) -> str:
    """Simulated ns → socketcand's ``SEC.USEC`` (microseconds, truncated)."""
    return f"{t_ns // NS_PER_S}.{(t_ns // 1000) % 1_000_000:06d}"


def format_frame(frame: Frame, t_ns: int) -> bytes:
    can_id = f"{frame.can_id:08X}" if frame.is_extended else f"{frame.can_id:03X}"
    if frame.is_remote:
        return f"< rtr {can_id} {format_timestamp(t_ns)} {frame.length} >".encode()
    # An empty payload still gets both spaces (as socketcand writes it): python-can splits on them.
    return f"< frame {can_id} {format_timestamp(t_ns)} {frame.data.hex().upper()} >".encode()


class BadCommand(ValueError):
    """One bad ``< ... >`` element; its text goes back as ``< error TEXT >``."""


def parse_send(tokens: list[str], remote: bool) -> Frame:
    """``send ID LEN B0 ..`` / ``sendrtr ID LEN`` tokens → Frame (raises BadCommand)."""
    name = tokens[0]
    if len(tokens) < 3:
        raise BadCommand(f"{name} needs an ID and a length")
    id_text, len_text, data_tokens = tokens[1], tokens[2], tokens[3:]
    if not (1 <= len(id_text) <= 8) or not set(id_text) <= _HEX:
        raise BadCommand(f"bad CAN ID {id_text[:12]!r}")
    can_id = int(id_text, 16)
    extended = len(id_text) > 3
    limit = EXTENDED_ID_MAX if extended else STANDARD_ID_MAX
    if can_id > limit:
        kind = "an extended" if extended else "a standard"
        raise BadCommand(f"CAN ID {id_text} out of range for {kind} frame")
    if not len_text.isdigit() or len(len_text) > 2:
        raise BadCommand(f"bad length {len_text[:12]!r}")
    length = int(len_text)
    if length > 8:
        raise BadCommand(f"length {length}: a classic CAN frame carries at most 8 bytes")
    if remote:
        if data_tokens:
            raise BadCommand("sendrtr takes no data")
        return Frame(can_id, b"", extended, True, length)
    if len(data_tokens) > 8:
        raise BadCommand(f"{len(data_tokens)} data bytes: at most 8")
    if len(data_tokens) != length:
        raise BadCommand(f"length {length} does not match {len(data_tokens)} data bytes")
    data = bytearray()
    for tok in data_tokens:
        if not (1 <= len(tok) <= 2) or not set(tok) <= _HEX:
            raise BadCommand(f"bad data byte {tok[:12]!r}")
        data.append(int(tok, 16))
    return Frame(can_id, bytes(data), extended)


class SocketcandServer:
    """Serve ``buses`` (one ``SimBus`` or a name → bus map on one scheduler) over socketcand."""

    def __init__(self, buses: SimBus | dict[str, SimBus], runner: RealtimeRunner,
                 host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, allow_remote: bool = False,
                 max_clients: int = 64, client_buffer_bytes: int = 1 << 20, overflow: str = "drop",
                 handshake_grace_s: float = 0.1, max_element_bytes: int = MAX_ELEMENT_BYTES,
                 node_queue_size: int = 256, adapter_node: bool = True,
                 socket_send_buffer_bytes: int | None = None, timestamps: str = "epoch",
                 epoch_clock_ns: Callable[[], int] = time.time_ns,
                 handshake_timeout_s: float | None = 30.0, idle_timeout_s: float | None = 10.0,
                 keepalive_idle_s: int | None = 30, max_write_bytes: int | None = 512,
                 slot_bytes: int | None = 64, leave_timeout_s: float = 5.0,
                 max_input_backlog_bytes: int = 1 << 20):
        if isinstance(buses, SimBus):
            buses = {buses.name: buses}
        if not buses:
            raise ValueError("buses: need at least one bus to serve")
        for name, bus in buses.items():
            if bus.scheduler is not runner.scheduler:
                raise ValueError(f"buses: bus {name!r} runs on another scheduler than the runner")
            if len(name) > MAX_BUS_NAME:
                raise ValueError(f"buses: name {name!r} is longer than {MAX_BUS_NAME} characters")
        if not is_loopback(host) and not allow_remote:
            raise ValueError(f"host {host!r} is not loopback: binding it needs allow_remote (--allow-remote)")
        if not 0 <= port <= 65535:
            raise ValueError(f"port must be 0..65535, got {port}")
        if overflow not in ("drop", "close"):
            raise ValueError(f"overflow must be 'drop' or 'close', got {overflow!r}")
        if client_buffer_bytes < 4096:
            raise ValueError(f"client_buffer_bytes must be >= 4096, got {client_buffer_bytes}")
        if timestamps not in TIMESTAMPS:
            raise ValueError(f"timestamps must be one of {', '.join(TIMESTAMPS)}, got {timestamps!r}")
        for name, value in (("handshake_timeout_s", handshake_timeout_s), ("idle_timeout_s", idle_timeout_s),
                            ("keepalive_idle_s", keepalive_idle_s), ("max_write_bytes", max_write_bytes),
                            ("slot_bytes", slot_bytes)):
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be positive or None, got {value}")
        if not leave_timeout_s >= 0:
            raise ValueError(f"leave_timeout_s must be >= 0, got {leave_timeout_s}")
        self.buses = dict(buses)
        self.runner = runner
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self.client_buffer_bytes = client_buffer_bytes
        self.overflow = overflow
        self.handshake_grace_s = handshake_grace_s
        self.max_element_bytes = max_element_bytes
        self.node_queue_size = node_queue_size
        # The kernel's own send buffer per client (None: the OS autotunes it, up to MBs on Linux).
        self.socket_send_buffer_bytes = socket_send_buffer_bytes
        self.timestamps = timestamps
        self._epoch_clock_ns = epoch_clock_ns
        self._timestamp_offset_ns: int | None = 0 if timestamps == "sim" else None
        # a connection's life: wall-clock deadlines before a bus is open, keepalive, the leaving
        self.handshake_timeout_s, self.idle_timeout_s = handshake_timeout_s, idle_timeout_s
        self.keepalive_idle_s = keepalive_idle_s
        self.leave_timeout_ns = round(leave_timeout_s * NS_PER_S)
        # how output is cut into writes, and how much input may wait for the bus
        self.max_write_bytes, self.slot_bytes = max_write_bytes, slot_bytes
        self.max_input_backlog_bytes = max_input_backlog_bytes
        self.clients: list[_Client] = []
        self.leaving: list[_Client] = []     # connection gone, their last frames still going out
        self.closed_clients: deque[dict] = deque(maxlen=_CLOSED_CLIENTS_KEPT)
        self._closed_totals = dict.fromkeys(_TOTALS, 0)
        self.closed_count = 0
        self.connections = 0
        self.rejected_connections = 0
        self.timed_out_connections = 0
        self.shutting_down = False
        self._server: asyncio.AbstractServer | None = None
        self._format_key: tuple | None = None
        self._format_line = b""
        self.adapter_nodes = []
        for bus in self.buses.values():
            bus.taps.append(self._make_tap(bus))
            if adapter_node:
                # The server's own CAN controller (a real socketcand runs on a host whose adapter
                # is a node on the bus): it ACKs every frame, so emulated nodes are not alone on
                # the wire while no client is connected. It never transmits.
                self.adapter_nodes.append(bus.attach("socketcand", queue_size=1))

    async def start(self) -> None:
        """Bind and listen; ``self.port`` is the real port afterwards (useful with port 0)."""
        loop = asyncio.get_running_loop()
        self.shutting_down = False
        self._server = await loop.create_server(lambda: _Client(self), self.host, self.port)
        self.port = self._server.sockets[0].getsockname()[1]

    async def close(self) -> None:
        self.shutting_down = True
        if self._server is not None:
            self._server.close()
        for client in list(self.clients):
            client.close("server shutdown")
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None
        for client in list(self.clients) + list(self.leaving):
            client._detach()

    # -- timestamps ----------------------------------------------------------------------------
    def wire_time_ns(self, t_ns: int) -> int:
        """Simulated ns → the ns the server writes (epoch: offset fixed at its first timestamp)."""
        offset = self._timestamp_offset_ns
        if offset is None:
            runner = self.runner
            sim_now_ns = runner.wall_now_sim_ns() if runner.started else runner.scheduler.now_ns
            offset = self._timestamp_offset_ns = self._epoch_clock_ns() - sim_now_ns
        return t_ns + offset

    # -- fan-out -------------------------------------------------------------------------------
    def format_cached(self, frame: Frame, t_ns: int) -> bytes:
        """Format a frame once for all the clients that receive it."""
        key = (frame, t_ns)
        if self._format_key is not None and self._format_key[0] is frame and self._format_key[1] == t_ns:
            return self._format_line
        self._format_key = key
        self._format_line = self.to_slots(format_frame(frame, self.wire_time_ns(t_ns)))
        return self._format_line

    def to_slots(self, line: bytes) -> bytes:
        """A raw-mode element, led by spaces to a whole number of ``slot_bytes`` (see the module
        docstring: a reader whose ``recv`` size is a multiple of the slot then ends every read on
        an element's end)."""
        slot = self.slot_bytes
        return line if slot is None or not len(line) % slot else b" " * (-len(line) % slot) + line

    def _make_tap(self, bus: SimBus):
        def tap(kind: str, frame: Frame, t_ns: int, sender: str) -> None:
            if kind != "error":
                return
            others = [n for n in bus.nodes if n.name != sender and n.connected and not n.counters.bus_off]
            error_class = CAN_ERR_PROT if others else CAN_ERR_ACK
            line = self.to_slots(f"< error {error_class:03X} {format_timestamp(self.wire_time_ns(t_ns))} >".encode())
            for client in self.clients:
                if client.bus is bus and client.mode == RAW:
                    client.emit(line)
        return tap

    # -- statistics ----------------------------------------------------------------------------
    def _client_closed(self, status: dict) -> None:
        self.closed_clients.append(status)
        self.closed_count += 1
        for key in _TOTALS:
            self._closed_totals[key] += status[key]

    def status(self) -> dict:
        live = [c.status() for c in self.clients]
        leaving = [c.status() for c in self.leaving]
        totals = {key: self._closed_totals[key] + sum(c[key] for c in live + leaving) for key in _TOTALS}
        offset = self._timestamp_offset_ns
        return {
            "host": self.host,
            "port": self.port,
            "buses": sorted(self.buses),
            "overflow_policy": self.overflow,
            "client_buffer_bytes": self.client_buffer_bytes,
            "timestamps": self.timestamps,
            "timestamp_offset_s": None if offset is None else offset / NS_PER_S,
            "connections": self.connections,
            "rejected_connections": self.rejected_connections,
            "timed_out_connections": self.timed_out_connections,
            "clients": live,
            "leaving_clients": leaving,
            "closed_clients": list(self.closed_clients),
            "closed_clients_total": self.closed_count,
            # running totals over every client since the start (closed_clients keeps the last 64)
            "frames_to_clients": totals["frames_out"],
            "frames_from_clients": totals["frames_in"],
            "dropped_to_clients": totals["dropped_out"],
            "bad_input": totals["bad_input"],
            "frames_discarded": totals["frames_discarded"],
            "fd_withheld": totals["fd_withheld"],        # CAN FD frames raw mode cannot carry
        }


class _Client(asyncio.Protocol):
    """One TCP connection: its protocol state, its node on the bus, its bounded output."""

    def __init__(self, server: SocketcandServer):
        self.server = server
        self.loop = asyncio.get_event_loop()
        self.transport: asyncio.Transport | None = None
        self.peer = "?"
        self.mode = NO_BUS
        self.bus: SimBus | None = None
        self.node = None
        self.node_name: str | None = None
        self.closed = False             # the connection is gone (no more output)
        self.leaving = False            # ... but what it sent is still going onto the bus
        self.detached = False           # done: no node, no input
        self.timed_out = False          # closed for holding a place without a bus
        self.close_reason: str | None = None
        self._inbuf = bytearray()       # input not yet handled, from _inpos on
        self._inpos = 0
        self._paused = False            # reading paused: too much input waits for the bus
        self._skipping = False          # discarding the rest of an over-long element
        self._out: list[bytes] = []
        self._out_bytes = 0
        self._flush_pending = False
        self._holding = False           # handshake grace after the rawmode ok
        self._slotted = False           # raw mode: every element in whole slots
        self._blocked: Frame | None = None  # waiting for room in the node's transmit queue
        self._stats_task = None
        self._timers: list[asyncio.TimerHandle] = []
        self._last_input_s = 0.0
        self._leave_deadline = None
        self.frames_out = 0
        self.dropped_out = 0
        self.frames_in = 0
        self.fd_withheld = 0            # CAN FD frames raw mode cannot carry (see the module doc)
        self.bad_input = 0
        self.frames_discarded = 0
        self.last_error: str | None = None
        self.rx_bytes = self.rx_frames = self.tx_bytes = self.tx_frames = 0

    # -- asyncio callbacks ---------------------------------------------------------------------
    def connection_made(self, transport) -> None:
        self.transport = transport
        server = self.server
        server.connections += 1
        peer = transport.get_extra_info("peername")
        self.peer = f"{peer[0]}:{peer[1]}" if peer else "?"
        if len(server.clients) >= server.max_clients:
            server.rejected_connections += 1
            transport.write(b"< error too many clients >")
            self.closed = self.detached = True
            transport.close()
            return
        server.clients.append(self)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            _tune_socket(sock, server)
        transport.write(b"< hi >")
        self._last_input_s = self.loop.time()
        if server.handshake_timeout_s is not None:
            self._timers.append(self.loop.call_later(
                server.handshake_timeout_s, self._time_out, f"no bus opened within {server.handshake_timeout_s:g} s"))
        if server.idle_timeout_s is not None:
            self._timers.append(self.loop.call_later(server.idle_timeout_s, self._check_idle))

    def data_received(self, data: bytes) -> None:
        if self.closed:
            return
        self._last_input_s = self.loop.time()
        self._inbuf += data
        self._process()

    def eof_received(self):
        return False  # close our side too; connection_lost puts what is left on the bus

    def connection_lost(self, exc) -> None:
        if self.close_reason is None:
            self.close_reason = "peer closed" if exc is None else f"connection lost: {exc}"
        self.closed = True
        self._cancel_timers()
        if self.detached:
            return
        if self.server.shutting_down or self.timed_out:
            self._detach()
            return
        self._read_leftover()
        self.leaving = True
        if self in self.server.clients:
            self.server.clients.remove(self)
            self.server.leaving.append(self)
        scheduler = self.server.runner.scheduler
        self._leave_deadline = scheduler.call_later(self.server.leave_timeout_ns, self._leave_expired)
        self._process()

    def _read_leftover(self) -> None:
        """Read what the kernel still holds for us (the transport stops reading on a reset, a
        failed write, or while reading is paused): data queued before a reset stays readable."""
        sock = self.transport.get_extra_info("socket") if self.transport is not None else None
        if sock is None or sock.fileno() < 0:
            return
        try:
            dup = sock.dup()
        except OSError:
            return
        chunks, size = [], 0
        try:
            dup.setblocking(False)
            while size < _MAX_LEFTOVER_BYTES:
                chunk = dup.recv(1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
        except OSError:   # BlockingIOError: nothing more; ConnectionResetError after the data
            pass
        finally:
            dup.close()
        if chunks:
            self._inbuf += b"".join(chunks)

    # -- timeouts (wall clock: they are about sockets, not the simulation) ----------------------
    def _check_idle(self) -> None:
        if self.closed or self.mode != NO_BUS:
            return
        limit = self.server.idle_timeout_s
        quiet_s = self.loop.time() - self._last_input_s
        if quiet_s >= limit:
            self._time_out(f"no input for {limit:g} s before opening a bus")
        else:
            self._timers.append(self.loop.call_later(limit - quiet_s, self._check_idle))

    def _time_out(self, reason: str) -> None:
        if self.closed or self.mode != NO_BUS:
            return
        self.server.timed_out_connections += 1
        self.timed_out = True
        self.close_reason = reason
        self.closed = True
        self._out.clear()
        self.transport.write(f"< error {reason} >".encode())
        if self.transport.get_write_buffer_size():
            self.transport.abort()      # a peer that does not read either
        else:
            self.transport.close()

    def _cancel_timers(self) -> None:
        for handle in self._timers:
            handle.cancel()
        self._timers.clear()

    # -- input ---------------------------------------------------------------------------------
    def _process(self) -> None:
        """Handle every complete ``< ... >`` element in the input buffer (I/O context only)."""
        if self.detached:
            return
        buf = self._inbuf
        n = len(buf)
        pos = self._inpos
        limit = self.server.max_element_bytes
        synced = False
        injected = False
        while pos < n and self._blocked is None and not (self.closed and not self.leaving):
            if self._skipping:
                end = buf.find(b">", pos)
                if end < 0:
                    pos = n
                    break
                pos = end + 1
                self._skipping = False
                continue
            start = buf.find(b"<", pos)
            if start < 0:
                if buf[pos:].strip():
                    self._bad("garbage outside an element")
                pos = n
                break
            if start > pos and buf[pos:start].strip():
                self._bad("garbage outside an element")
            end = buf.find(b">", start + 1)
            if end < 0:
                if n - start > limit:
                    self._bad(f"element longer than {limit} bytes")
                    self._skipping = True
                    pos = n
                else:
                    pos = start  # a half element: wait for the rest
                break
            if end + 1 - start > limit:
                self._bad(f"element longer than {limit} bytes")
                pos = end + 1
                continue
            inner = buf[start + 1:end]
            nested = inner.rfind(b"<")
            if nested >= 0:
                self._bad("nested opening bracket in an element")
                pos = start + 1 + nested
                continue
            pos = end + 1
            frame = self._command(inner)
            if frame is not None:
                if not synced:
                    self.server.runner.sync()  # the input lands at the wall-derived sim time
                    synced = True
                self.frames_in += 1
                if self.node.send(frame):
                    injected = True
                else:
                    self._blocked = frame   # transmit queue full: wait until it drains
        if pos == n:
            buf.clear()
            pos = 0
        elif pos > 65536 and 2 * pos > n:
            del buf[:pos]
            pos = 0
        self._inpos = pos
        # Keep reading while the input waiting for the bus is small: what the client sent is
        # then here, not in its own kernel, should its close become a reset (which discards
        # its unsent data). Beyond the bound, TCP throttles it.
        pause = self._blocked is not None and len(buf) - pos > self.server.max_input_backlog_bytes
        if pause != self._paused and not self.closed:
            self._paused = pause
            (self.transport.pause_reading if pause else self.transport.resume_reading)()
        if injected:
            self.server.runner.wake()
        if self.leaving:
            self._leave_if_done()

    def _command(self, inner: bytes) -> Frame | None:
        try:
            tokens = inner.decode("ascii").split()
        except UnicodeDecodeError:
            self._bad("non-ASCII input")
            return None
        if not tokens:
            self._bad("empty command")
            return None
        cmd = tokens[0]
        try:
            if cmd == "echo" and len(tokens) == 1:
                self.reply(b"< echo >")
                return None
            if self.mode == NO_BUS:
                if cmd != "open":
                    raise BadCommand(f"open a bus first (got {cmd[:20]!r})")
                self._open(tokens)
                return None
            if cmd in ("rawmode", "bcmmode", "controlmode") and len(tokens) == 1:
                self._set_mode({"rawmode": RAW, "bcmmode": BCM, "controlmode": CONTROL}[cmd])
                return None
            if cmd == "isotpmode":
                raise BadCommand("isotpmode is not supported")
            if cmd == "open":
                raise BadCommand("a bus is already open")
            if self.mode in (RAW, BCM) and cmd in ("send", "sendrtr"):
                return parse_send(tokens, remote=cmd == "sendrtr")
            if self.mode == CONTROL and cmd == "statistics":
                self._statistics(tokens)
                return None
            raise BadCommand(f"unknown command {cmd[:20]!r} in {self.mode} mode")
        except BadCommand as exc:
            self._bad(str(exc))
            return None

    def _open(self, tokens: list[str]) -> None:
        name = tokens[1] if len(tokens) == 2 else None
        bus = self.server.buses.get(name) if name else None
        if bus is None:
            self.bad_input += 1
            self.last_error = f"could not open bus {name!r}"
            self.reply(b"< error could not open bus >")
            return
        self._cancel_timers()   # a client with a bus may be as quiet as it likes (a listener)
        self.bus = bus
        index = self.server.connections
        node_name = f"socketcand{index}"
        while any(n.name == node_name for n in bus.nodes):
            index += 1
            node_name = f"socketcand{index}"
        self.node = bus.attach(node_name, queue_size=self.server.node_queue_size)
        self.node_name = node_name
        self.node.listeners.append(self._on_frame)
        self.node.on_transmitted.append(self._on_transmitted)
        self.mode = BCM
        self.reply(b"< ok >")

    def _set_mode(self, mode: str) -> None:
        if mode != CONTROL and self._stats_task is not None:
            self._stats_task.cancel()
            self._stats_task = None
        self.mode = mode
        self._slotted = False
        self.reply(b"< ok >")       # alone and as it is: python-can compares it exactly
        self._slotted = mode == RAW
        if mode == RAW and self.server.handshake_grace_s > 0 and not self.closed:
            self._holding = True
            self.loop.call_later(self.server.handshake_grace_s, self._release)

    def _statistics(self, tokens: list[str]) -> None:
        if len(tokens) != 2 or not tokens[1].isdigit():
            raise BadCommand("statistics needs an interval in ms")
        ms = int(tokens[1])
        if self._stats_task is not None:
            self._stats_task.cancel()
            self._stats_task = None
        if ms == 0:
            return
        if ms < _MIN_STATISTICS_MS:
            raise BadCommand(f"statistics interval must be 0 or >= {_MIN_STATISTICS_MS} ms")
        scheduler = self.server.runner.scheduler
        self._stats_task = scheduler.every(ms * NS_PER_MS, self._send_stat,
                                           start_ns=scheduler.now_ns + ms * NS_PER_MS,
                                           priority=PRIORITY_DEFAULT)

    def _send_stat(self, t_ns: int) -> None:
        self.emit(f"< stat {self.rx_bytes} {self.rx_frames} {self.tx_bytes} {self.tx_frames} >".encode())

    def _bad(self, text: str) -> None:
        self.bad_input += 1
        self.last_error = text
        self.emit(self._framed(f"< error {text.replace('<', '(').replace('>', ')')} >".encode()))

    def _framed(self, line: bytes) -> bytes:
        return self.server.to_slots(line) if self._slotted else line

    # -- the bus side (runs inside simulation events) -----------------------------------------
    def _on_frame(self, frame: Frame, t_ns: int) -> None:
        self.rx_frames += 1
        self.rx_bytes += frame.length if not frame.is_remote else 0
        if self.mode == RAW:
            if frame.is_fd:
                self.fd_withheld += 1
                return
            self.emit(self.server.format_cached(frame, t_ns), True)

    def _on_transmitted(self, frame: Frame, t_ns: int) -> None:
        self.tx_frames += 1
        self.tx_bytes += frame.length if not frame.is_remote else 0
        if self._blocked is not None:
            self.loop.call_soon(self._unblock)  # back in I/O context, not inside a sim event
        elif self.leaving and not self.node.tx_queue:
            self.loop.call_soon(self._leave_if_done)

    def _unblock(self) -> None:
        frame = self._blocked
        if frame is None or self.detached:
            return
        self.server.runner.sync()
        if self.node.send(frame):
            self._blocked = None
            self.server.runner.wake()
            self._process()

    def _leave_if_done(self) -> None:
        if self.leaving and self._blocked is None and (self.node is None or not self.node.tx_queue):
            self._detach()

    def _leave_expired(self, t_ns: int | None = None) -> None:
        self._leave_deadline = None
        self.loop.call_soon(self._detach)   # not inside the simulation event

    # -- output --------------------------------------------------------------------------------
    def emit(self, line: bytes, is_frame: bool = False) -> None:
        """Queue a line for the client, within its bounded buffer (else drop or close)."""
        if self.closed:
            return
        size = len(line)
        if self._out_bytes + size + self.transport.get_write_buffer_size() > self.server.client_buffer_bytes:
            self.dropped_out += 1
            if self.server.overflow == "close":
                self.close("output buffer overflow")
            return
        self._out.append(line)
        self._out_bytes += size
        self.frames_out += is_frame
        if not self._flush_pending and not self._holding:
            self._flush_pending = True
            self.loop.call_soon(self._flush)

    def _flush(self) -> None:
        """Write the queued elements, each whole, in writes of at most ``max_write_bytes``."""
        self._flush_pending = False
        out = self._out
        if out and not self.closed and not self.transport.is_closing():
            write = self.transport.write
            limit = self.server.max_write_bytes
            if limit is None or self._out_bytes <= limit:
                write(b"".join(out))
            else:
                start = size = 0
                closing = self.transport.is_closing
                for i, line in enumerate(out):
                    if size and size + len(line) > limit:
                        write(b"".join(out[start:i]))
                        if closing():       # that write found the peer gone
                            break
                        start, size = i, 0
                    size += len(line)
                else:
                    write(b"".join(out[start:]))
        out.clear()
        self._out_bytes = 0

    def reply(self, line: bytes) -> None:
        """A handshake/command reply in a write of its own (pending output goes first)."""
        if self.closed:
            return
        line = self._framed(line)
        if self._out and not self._holding:
            self._flush()
        if self._holding:
            self.emit(line)
        elif not self.transport.is_closing():
            self.transport.write(line)

    def _release(self) -> None:
        self._holding = False
        if self._out and not self._flush_pending:
            self._flush()

    def close(self, reason: str) -> None:
        if self.closed:
            return
        self.close_reason = reason
        self.closed = True
        self._out.clear()
        self.transport.abort()

    def _detach(self) -> None:
        if self.detached:
            return
        self.detached = True
        self.leaving = False
        self._cancel_timers()
        if self._leave_deadline is not None:
            self._leave_deadline.cancel()
            self._leave_deadline = None
        if self._stats_task is not None:
            self._stats_task.cancel()
            self._stats_task = None
        if self.node is not None and self.bus is not None:
            self.frames_discarded += len(self.node.tx_queue) + (self._blocked is not None)
            self._blocked = None
            self.bus.detach(self.node)
            self.node.listeners.clear()
            self.node = None
        server = self.server
        for group in (server.clients, server.leaving):
            if self in group:
                group.remove(self)
        server._client_closed(self.status())

    def status(self) -> dict:
        return {
            "peer": self.peer,
            "node": self.node_name,
            "mode": self.mode,
            "frames_out": self.frames_out,
            "dropped_out": self.dropped_out,
            "frames_in": self.frames_in,
            "frames_discarded": self.frames_discarded,
            "fd_withheld": self.fd_withheld,
            "bad_input": self.bad_input,
            "last_error": self.last_error,
            "closed": self.closed,
            "close_reason": self.close_reason,
        }


def _tune_socket(sock, server: SocketcandServer) -> None:
    """TCP_NODELAY (frames go out at once), keepalive (tcp(7)), the optional send buffer bound."""
    if server.socket_send_buffer_bytes is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, server.socket_send_buffer_bytes)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    if server.keepalive_idle_s is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        for option, value in (("TCP_KEEPIDLE", server.keepalive_idle_s),
                              ("TCP_KEEPINTVL", KEEPALIVE_INTERVAL_S), ("TCP_KEEPCNT", KEEPALIVE_PROBES)):
            if hasattr(socket, option):     # Linux; other systems keep their defaults
                sock.setsockopt(socket.IPPROTO_TCP, getattr(socket, option), int(value))
