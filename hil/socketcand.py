"""A socketcand-compatible server (raw mode) in front of a simulated bus, on asyncio.

Protocol (linux-can/socketcand ``doc/protocol.md``; see /work/shared/REFERENCE.md):
``< hi >`` on connect; ``< open CH >`` → ``< ok >`` (``< error could not open bus >`` for an unknown
channel); ``< rawmode >`` / ``< bcmmode >`` / ``< controlmode >`` → ``< ok >``; ``< send ID LEN B0 .. >``
and ``< sendrtr ID LEN >`` (hex ID: up to 3 digits standard, more extended, as python-can's client
writes them; decimal LEN; hex bytes); ``< echo >`` → ``< echo >``. In raw mode every frame on the
bus from *another* node reaches the client as ``< frame ID SEC.USEC HEX >`` (simulated timestamp,
data unspaced upper-case hex), remote frames as ``< rtr ID SEC.USEC LEN >``, error frames as
``< error CLASS SEC.USEC >`` (SocketCAN error class: 0x008 protocol violation, 0x020 no ACK). In
control mode ``< statistics MS >`` sends ``< stat rbytes rpackets tbytes tpackets >`` every MS ms of
simulated time (0 stops it).

CAN FD: socketcand's raw mode (linux-can/socketcand master, ``src/state_raw.c``) reads and writes
classic ``struct can_frame`` only, and python-can's socketcand client parses ``< frame >`` and
``< error >`` elements only (an ``< fdframe >``, as an unmerged socketcand branch writes it, is
"Could not parse"). So FD frames on a served bus are not sent to raw-mode clients: each one is
counted in the client's ``fd_withheld``; ``< sendfd >`` is an unknown command like any other.

Each client is its own ``Node`` on the ``SimBus``: its frames take real bus time, arbitrate and are
ACKed by the others; it does not get its own frames back (as a real socketcand). A client that
sends faster than its node's transmit queue drains is throttled through TCP (reading pauses until
the queue has room): nothing it sends is lost.

Handshake: each ``< hi >`` / ``< ok >`` is its own write, and after the ``< ok >`` to ``< rawmode >``
frames are held for ``handshake_grace_s`` (default 0.1 s, buffered, not lost) because python-can's
client reads that ``< ok >`` with one ``recv`` and compares it exactly: a frame written right behind
it could be glued to it in the client's socket buffer.

Backpressure: every client has a bounded output buffer (``client_buffer_bytes``, counting asyncio's
own transport buffer; the kernel's socket buffer comes on top, bounded by
``socket_send_buffer_bytes`` if given). A slow reader never stalls the simulation or the other clients: when its
buffer is full, frames for it are dropped and counted (``overflow="drop"``, the default) or the
connection is closed (``overflow="close"``); ``status()`` says which, per client.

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
from collections import deque

from hil.bus import Frame, SimBus
from hil.bus.frame import EXTENDED_ID_MAX, STANDARD_ID_MAX
from hil.clock import NS_PER_MS, NS_PER_S, PRIORITY_DEFAULT
from hil.realtime import RealtimeRunner

DEFAULT_PORT = 29536
DEFAULT_HOST = "127.0.0.1"
MAX_ELEMENT_BYTES = 1024
MAX_BUS_NAME = 16
# SocketCAN error classes (linux/can/error.h) used in ``< error CLASS SEC.USEC >``.
CAN_ERR_PROT = 0x008
CAN_ERR_ACK = 0x020
_HEX = frozenset("0123456789abcdefABCDEF")
_MIN_STATISTICS_MS = 10
_CLOSED_CLIENTS_KEPT = 64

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
                 socket_send_buffer_bytes: int | None = None):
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
        self.clients: list[_Client] = []
        self.closed_clients: deque[dict] = deque(maxlen=_CLOSED_CLIENTS_KEPT)
        self.connections = 0
        self.rejected_connections = 0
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
        self._server = await loop.create_server(lambda: _Client(self), self.host, self.port)
        self.port = self._server.sockets[0].getsockname()[1]

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for client in list(self.clients):
            client.close("server shutdown")
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None
        for client in list(self.clients):
            client._detach()

    # -- fan-out -------------------------------------------------------------------------------
    def format_cached(self, frame: Frame, t_ns: int) -> bytes:
        """Format a frame once for all the clients that receive it."""
        key = (frame, t_ns)
        if self._format_key is not None and self._format_key[0] is frame and self._format_key[1] == t_ns:
            return self._format_line
        self._format_key = key
        self._format_line = format_frame(frame, t_ns)
        return self._format_line

    def _make_tap(self, bus: SimBus):
        def tap(kind: str, frame: Frame, t_ns: int, sender: str) -> None:
            if kind != "error":
                return
            others = [n for n in bus.nodes if n.name != sender and n.connected and not n.counters.bus_off]
            error_class = CAN_ERR_PROT if others else CAN_ERR_ACK
            line = f"< error {error_class:03X} {format_timestamp(t_ns)} >".encode()
            for client in self.clients:
                if client.bus is bus and client.mode == RAW:
                    client.emit(line)
        return tap

    # -- statistics ----------------------------------------------------------------------------
    def status(self) -> dict:
        live = [c.status() for c in self.clients]
        every = live + list(self.closed_clients)
        return {
            "host": self.host,
            "port": self.port,
            "buses": sorted(self.buses),
            "overflow_policy": self.overflow,
            "client_buffer_bytes": self.client_buffer_bytes,
            "connections": self.connections,
            "rejected_connections": self.rejected_connections,
            "clients": live,
            "closed_clients": list(self.closed_clients),
            "frames_to_clients": sum(c["frames_out"] for c in every),
            "frames_from_clients": sum(c["frames_in"] for c in every),
            "dropped_to_clients": sum(c["dropped_out"] for c in every),
            "bad_input": sum(c["bad_input"] for c in every),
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
        self.closed = False
        self.close_reason: str | None = None
        self._inbuf = b""
        self._skipping = False          # discarding the rest of an over-long element
        self._out: list[bytes] = []
        self._out_bytes = 0
        self._flush_pending = False
        self._holding = False           # handshake grace after the rawmode ok
        self._blocked: Frame | None = None  # waiting for room in the node's transmit queue
        self._stats_task = None
        self.frames_out = 0
        self.dropped_out = 0
        self.frames_in = 0
        self.fd_withheld = 0            # CAN FD frames raw mode cannot carry (see the module doc)
        self.bad_input = 0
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
            self.closed = True
            transport.close()
            return
        server.clients.append(self)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            if server.socket_send_buffer_bytes is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, server.socket_send_buffer_bytes)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        transport.write(b"< hi >")

    def data_received(self, data: bytes) -> None:
        if self.closed:
            return
        self._inbuf += data
        self._process()

    def eof_received(self):
        return False  # close our side too

    def connection_lost(self, exc) -> None:
        if self.close_reason is None:
            self.close_reason = "peer closed" if exc is None else f"connection lost: {exc}"
        self.closed = True
        self._detach()

    # -- input ---------------------------------------------------------------------------------
    def _process(self) -> None:
        """Handle every complete ``< ... >`` element in the input buffer (I/O context only)."""
        buf = self._inbuf
        n = len(buf)
        pos = 0
        limit = self.server.max_element_bytes
        synced = False
        injected = False
        while pos < n and not self.closed and self._blocked is None:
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
                    self._blocked = frame   # transmit queue full: stop reading until it drains
                    self.transport.pause_reading()
        self._inbuf = buf[pos:]
        if injected:
            self.server.runner.wake()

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
        self.reply(b"< ok >")
        if mode == RAW and self.server.handshake_grace_s > 0:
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
        self.emit(f"< error {text.replace('<', '(').replace('>', ')')} >".encode())

    # -- the bus side (runs inside simulation events) -----------------------------------------
    def _on_frame(self, frame: Frame, t_ns: int) -> None:
        self.rx_frames += 1
        self.rx_bytes += frame.length if not frame.is_remote else 0
        if self.mode == RAW:
            if frame.is_fd:
                self.fd_withheld += 1
                return
            self.emit(self.server.format_cached(frame, t_ns))

    def _on_transmitted(self, frame: Frame, t_ns: int) -> None:
        self.tx_frames += 1
        self.tx_bytes += frame.length if not frame.is_remote else 0
        if self._blocked is not None:
            self.loop.call_soon(self._unblock)  # back in I/O context, not inside a sim event

    def _unblock(self) -> None:
        frame = self._blocked
        if frame is None or self.closed:
            return
        self.server.runner.sync()
        if self.node.send(frame):
            self._blocked = None
            self.server.runner.wake()
            self.transport.resume_reading()
            self._process()

    # -- output --------------------------------------------------------------------------------
    def emit(self, line: bytes) -> None:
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
        self.frames_out += line.startswith(b"< frame") or line.startswith(b"< rtr")
        if not self._flush_pending and not self._holding:
            self._flush_pending = True
            self.loop.call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_pending = False
        if self._out and not self.closed:
            self.transport.write(b"".join(self._out))
        self._out.clear()
        self._out_bytes = 0

    def reply(self, line: bytes) -> None:
        """A handshake/command reply in a write of its own (pending output goes first)."""
        if self.closed:
            return
        if self._out and not self._holding:
            self._flush()
        if self._holding:
            self.emit(line)
        else:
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
        if self._stats_task is not None:
            self._stats_task.cancel()
            self._stats_task = None
        if self.node is not None and self.bus is not None:
            self.bus.detach(self.node)
            self.node.listeners.clear()
            self.node = None
        if self in self.server.clients:
            self.server.clients.remove(self)
            self.server.closed_clients.append(self.status())

    def status(self) -> dict:
        return {
            "peer": self.peer,
            "node": self.node_name,
            "mode": self.mode,
            "frames_out": self.frames_out,
            "dropped_out": self.dropped_out,
            "frames_in": self.frames_in,
            "fd_withheld": self.fd_withheld,
            "bad_input": self.bad_input,
            "last_error": self.last_error,
            "closed": self.closed,
            "close_reason": self.close_reason,
        }
