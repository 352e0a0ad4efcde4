"""Record every frame on a simulated bus through python-can's writers (.asc, .blf, .log, ...).

    recorder = Recorder("run.blf").attach(world.bus)   # a bus tap
    ...
    recorder.close()

The format follows the file suffix (``can.Logger``). Timestamps are the simulated clock in seconds.
What is recorded: every successful frame (``tap`` kind "frame"), and error frames (kind "error") as
python-can error frames unless ``errors=False``. A frame lost to a ``drop`` fault is not recorded
(no receiver saw it; a logger is a receiver).

Exactness of what reads back (python-can's own readers):
- ``.blf``: nanoseconds. The writer's start time is pinned to 0 (sim epoch) and each timestamp is
  nudged by +0.5 ns so the writer's truncation to integer ns gives back exactly ``t_ns``.
- ``.asc``: microseconds (the format prints 6 decimals). A "Start of measurement" at sim time 0 is
  written first so the timestamps in the file are absolute sim times; read with
  ``can.ASCReader(path)`` (relative timestamps, the default) to get them back.
- ``.log`` (candump -L): microseconds (6 decimals), absolute.
At 1 Mbit/s frame ends fall on whole microseconds whenever frames start on them (bit time 1 µs);
a CAN FD frame's data phase at, say, 5 Mbit/s (200 ns bits) ends between them, so .asc and .log
round such times to the microsecond while .blf keeps them. All three keep the FD flags (FD, BRS,
ESI) through python-can's writers and readers.

Durability: the file is flushed every ``flush_every_frames`` frames or when ``flush_interval_ns`` of
simulated time has passed since the last flush (checked at each frame), and on ``flush()``; a
killed process loses at most what came since the last flush. For .blf a flush closes the current
compressed container (python-can's ``BLFWriter._flush``), so frequent flushes cost a little size;
a killed .blf still reads back with ``can.BLFReader`` (the header's counts stay 0, the reader does
not need them). For .asc a killed file lacks its closing "End TriggerBlock" line, which the reader
does not need either.
"""
from __future__ import annotations

import pathlib

import can
from can.util import channel2int

from hil.bus import Frame, SimBus
from hil.clock import NS_PER_S
from hil.pycan import message_from_frame

DEFAULT_FLUSH_EVERY_FRAMES = 256
DEFAULT_FLUSH_INTERVAL_NS = 100_000_000


class Recorder:
    """A bus tap that writes frames to ``path`` in the format its suffix names."""

    def __init__(self, path: str | pathlib.Path, channel: str | None = None, errors: bool = True,
                 flush_every_frames: int = DEFAULT_FLUSH_EVERY_FRAMES,
                 flush_interval_ns: int = DEFAULT_FLUSH_INTERVAL_NS):
        if flush_every_frames <= 0:
            raise ValueError(f"flush_every_frames must be positive, got {flush_every_frames}")
        if flush_interval_ns <= 0:
            raise ValueError(f"flush_interval_ns must be positive, got {flush_interval_ns}")
        self.path = pathlib.Path(path)
        suffix = self.path.suffix.lower()
        try:
            self.writer = can.Logger(str(self.path))
        except ValueError as exc:
            raise ValueError(f"path {str(self.path)!r}: {exc}") from None
        self.format = suffix.lstrip(".")
        self.channel = channel
        self.errors = errors
        self.flush_every_frames = flush_every_frames
        self.flush_interval_ns = flush_interval_ns
        self.frames = 0
        self.error_frames = 0
        self.flushes = 0
        self._since_flush = 0
        self._last_flush_ns = 0
        self._buses: list[SimBus] = []
        self._closed = False
        self._nudge_s = 0.0
        if isinstance(self.writer, can.BLFWriter):
            self.writer.start_timestamp = 0.0  # pin the file's time base to the sim epoch
            self._nudge_s = 0.5 / NS_PER_S
        elif isinstance(self.writer, can.ASCWriter):
            self.writer.log_event("Start of measurement (hil simulated time)", 0.0)

    def attach(self, bus: SimBus) -> "Recorder":
        bus.taps.append(self.tap)
        self._buses.append(bus)
        if self.channel is None:
            self.channel = bus.name
        self.channel = self._writer_channel(self.channel)
        return self

    def _writer_channel(self, name: str | int) -> str | int:
        """The channel as the format stores it. .blf and .asc store a number, which python-can's
        writers take from the name's trailing digits plus one: "hil0" is channel 1, but a name
        ending in many digits ("hil-run-16033830") overflows the .blf's 16-bit field. Such names,
        and names without digits, are written as channel 1 (a one-bus log); .log keeps the name."""
        if self.format not in ("blf", "asc"):
            return name
        number = channel2int(name)
        return number if number is not None and 0 <= number < 0xFFFF else 0

    def detach(self) -> None:
        for bus in self._buses:
            if self.tap in bus.taps:
                bus.taps.remove(self.tap)
        self._buses.clear()

    def tap(self, kind: str, frame: Frame, t_ns: int, sender: str) -> None:
        if self._closed:
            return
        if kind == "frame":
            msg = message_from_frame(frame, t_ns, self.channel)
            msg.timestamp += self._nudge_s
            self.frames += 1
        elif kind == "error" and self.errors:
            msg = can.Message(timestamp=t_ns / NS_PER_S + self._nudge_s, is_error_frame=True,
                              arbitration_id=frame.can_id, is_extended_id=frame.is_extended,
                              channel=self.channel, is_rx=True)
            self.error_frames += 1
        else:
            return
        self.writer.on_message_received(msg)
        self._since_flush += 1
        if self._since_flush >= self.flush_every_frames or t_ns - self._last_flush_ns >= self.flush_interval_ns:
            self._last_flush_ns = t_ns
            self.flush()

    def flush(self) -> None:
        """Push everything written so far to the file (the OS has it; a kill loses nothing before)."""
        if self._closed:
            return
        writer = self.writer
        if isinstance(writer, can.BLFWriter):
            writer._flush()  # close the current container (python-can has no public flush for BLF)
        file = getattr(writer, "file", None)
        if file is not None and not file.closed:
            file.flush()
        self._since_flush = 0
        self.flushes += 1

    def close(self) -> None:
        if self._closed:
            return
        self.detach()
        self.writer.stop()
        self._closed = True

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def status(self) -> dict:
        return {"path": str(self.path), "format": self.format, "frames": self.frames,
                "error_frames": self.error_frames, "flushes": self.flushes}
