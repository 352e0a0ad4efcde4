"""``hil serve --robot NAME`` in its own process, for the served target of the pytest plugin.

Started on an ephemeral loopback port (the port is read from the line ``hil serve`` prints when it
is ready), joined with python-can's socketcand interface, stopped with SIGINT so that it prints its
JSON summary (realtime lateness, frames, the robot's state), killed if it does not stop.
"""
from __future__ import annotations

import json
import os
import re
import signal as _signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

_READY_RE = re.compile(r"host='(?P<host>[^']+)', port=(?P<port>\d+)\)")


@dataclass
class ServedRobot:
    """``hil serve --robot NAME`` in a subprocess on an ephemeral loopback port (realtime)."""

    robot: str
    workdir: Path
    channel: str = "hil0"
    startup_timeout_s: float = 120.0
    host: str = ""
    port: int = 0
    summary: dict | None = None
    starts: int = 0
    released: bool = False      # an MCU was seen OPERATIONAL: the plant may have left its stand
    killed: bool = False        # it did not stop on SIGINT and was killed
    _proc: subprocess.Popen | None = None
    _files: list = field(default_factory=list)

    def start(self) -> "ServedRobot":
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.starts += 1
        self.killed = False
        err_path = self.workdir / f"serve{self.starts}.stderr"
        out_path = self.workdir / f"serve{self.starts}.json"
        err, out = open(err_path, "w+b"), open(out_path, "w+b")
        self._files = [err, out]
        cmd = [sys.executable, "-m", "hil", "serve", "--robot", self.robot, "--channel", self.channel,
               "--socketcand", "127.0.0.1:0", "--json"]
        self._proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=dict(os.environ))
        deadline = time.monotonic() + self.startup_timeout_s
        while True:
            text = err_path.read_text(errors="replace")
            match = _READY_RE.search(text)
            if match:
                self.host, self.port = match["host"], int(match["port"])
                self.released = False
                return self
            if self._proc.poll() is not None:
                raise RuntimeError(f"hil serve --robot {self.robot} exited with {self._proc.returncode}: "
                                   f"{text.strip()[-500:]}")
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"hil serve --robot {self.robot} not ready after {self.startup_timeout_s:g} s")
            time.sleep(0.05)

    def open_bus(self) -> can.BusABC:
        # tcp_tune: TCP_NODELAY, so 1-5 ms Sync/Setpoint writes are not batched by Nagle's algorithm
        return can.Bus(interface="socketcand", channel=self.channel, host=self.host, port=self.port,
                       tcp_tune=True)

    def stop(self) -> dict | None:
        """Stop the server (SIGINT: it prints its JSON summary) and return that summary."""
        proc, self._proc = self._proc, None
        if proc is None:
            return self.summary
        if proc.poll() is None:
            proc.send_signal(_signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
                self.killed = True
        out = self._files[1]
        out.seek(0)
        try:
            self.summary = json.loads(out.read().decode() or "null")
        except ValueError:
            self.summary = None
        for f in self._files:
            f.close()
        self._files = []
        return self.summary

    def restart(self) -> "ServedRobot":
        self.stop()
        return self.start()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None


def parse_kwargs(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` items as python-can's CLI casts them (``hil.benchlib.busopen``)."""
    from hil.benchlib.busopen import parse_bus_kwargs
    return parse_bus_kwargs(items)
