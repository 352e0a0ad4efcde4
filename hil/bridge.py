"""Bridge a simulated bus to any python-can bus (vcan0, a real adapter, python-can ``virtual``).

The bridge is one ``Node`` on the simulated bus. Every frame another sim node puts on the wire goes
out on the external bus (``ext.send``) at the moment it ends on the simulated wire; every frame
received on the external bus is injected into the simulation through the bridge node, at the
wall-derived simulated time (``RealtimeRunner.sync()`` first), where it takes real bus time and
arbitrates like any other transmission.

CAN FD passes both ways when the simulated bus has a data bit rate (``SimBus(...,
data_bitrate_bps=...)``) and the external bus is FD-capable. A message the simulated bus cannot
carry (FD on a classic-only bus, an FD length no DLC has, BRS without FD, an error frame) is
counted in ``from_external_rejected`` with the reason in ``last_error``, never raised.

No echo loops: the bridge node never hears its own transmissions (the bus does not deliver a
node's frames back to it), and messages the external bus reports as our own (``is_rx`` False, e.g.
``receive_own_messages=True``) are ignored.

Reading the external bus stays on the asyncio thread: with a ``fileno()`` (socketcan) the loop
watches the descriptor; otherwise the bridge polls ``recv(0)`` every ``poll_interval_s`` (1 ms by
default). ``pump()`` drains whatever is waiting and can be called directly (lockstep use, tests).
"""
from __future__ import annotations

import asyncio

import can

from hil.bus import Frame, SimBus
from hil.pycan import frame_from_message, message_from_frame
from hil.realtime import RealtimeRunner

DEFAULT_POLL_INTERVAL_S = 0.001
MAX_PUMP_BATCH = 4096


class Bridge:
    def __init__(self, bus: SimBus, external: can.BusABC, runner: RealtimeRunner | None = None,
                 node_name: str = "bridge", queue_size: int = 1024,
                 poll_interval_s: float = DEFAULT_POLL_INTERVAL_S):
        if poll_interval_s <= 0:
            raise ValueError(f"poll_interval_s must be positive, got {poll_interval_s}")
        self.bus = bus
        self.external = external
        self.runner = runner
        self.poll_interval_s = poll_interval_s
        self.node = bus.attach(node_name, queue_size=queue_size)
        self.node.listeners.append(self._to_external)
        self.to_external = 0
        self.to_external_errors = 0
        self.from_external = 0
        self.from_external_rejected = 0   # frames the sim bus cannot carry / error frames / own echoes
        self.from_external_overflows = 0  # the bridge node's transmit queue was full
        self.last_error: str | None = None
        self._task: asyncio.Task | None = None
        self._reader_fd: int | None = None

    # -- sim → external ------------------------------------------------------------------------
    def _to_external(self, frame: Frame, t_ns: int) -> None:
        msg = message_from_frame(frame, t_ns, str(self.external.channel_info), is_rx=False)
        msg.channel = None
        try:
            self.external.send(msg)
            self.to_external += 1
        except can.CanError as exc:
            self.to_external_errors += 1
            self.last_error = f"send to external bus: {exc}"

    # -- external → sim ------------------------------------------------------------------------
    def pump(self) -> int:
        """Inject every frame waiting on the external bus; returns how many were injected."""
        injected = 0
        synced = False
        for _ in range(MAX_PUMP_BATCH):
            try:
                msg = self.external.recv(0)
            except can.CanError as exc:
                self.last_error = f"recv from external bus: {exc}"
                break
            if msg is None:
                break
            if not msg.is_rx or msg.is_error_frame:
                self.from_external_rejected += 1
                continue
            try:
                frame = frame_from_message(msg)
                self.bus.check_frame(frame)
            except (can.CanOperationError, ValueError) as exc:
                self.from_external_rejected += 1
                self.last_error = f"refused from external bus: {exc}"
                continue
            if self.runner is not None and not synced:
                self.runner.sync()  # land at the wall-derived simulated time
                synced = True
            if self.node.send(frame):
                self.from_external += 1
                injected += 1
            else:
                self.from_external_overflows += 1
        if injected and self.runner is not None:
            self.runner.wake()
        return injected

    def start(self) -> None:
        """Start reading the external bus on the running asyncio loop."""
        loop = asyncio.get_running_loop()
        fd = -1
        try:
            fd = self.external.fileno()
        except (NotImplementedError, AttributeError, OSError, ValueError):
            fd = -1
        if isinstance(fd, int) and fd >= 0:
            loop.add_reader(fd, self.pump)
            self._reader_fd = fd
        else:
            self._task = loop.create_task(self._poll())

    async def _poll(self) -> None:
        while True:
            self.pump()
            await asyncio.sleep(self.poll_interval_s)

    def stop(self) -> None:
        if self._reader_fd is not None:
            asyncio.get_event_loop().remove_reader(self._reader_fd)
            self._reader_fd = None
        if self._task is not None:
            self._task.cancel()
            self._task = None

    def close(self) -> None:
        """Stop reading and take the bridge node off the simulated bus (the external bus stays open)."""
        self.stop()
        self.bus.detach(self.node)

    def status(self) -> dict:
        return {
            "external": str(self.external.channel_info),
            "to_external": self.to_external,
            "to_external_errors": self.to_external_errors,
            "from_external": self.from_external,
            "from_external_rejected": self.from_external_rejected,
            "from_external_overflows": self.from_external_overflows,
            "last_error": self.last_error,
        }
