"""Shared helpers for the socketcand integration tests: a served bus and a raw-socket client."""
import contextlib
import socket
import time

import pytest

from hil.serving import Service, ThreadedService

import dbc

HEARTBEAT_ID = dbc.load().get_message_by_name("LeftLeg_Status").frame_id  # sent every 100 ms by the heartbeat node


@contextlib.contextmanager
def served(**options):
    """A realtime ``Service`` on an ephemeral loopback port in a background thread."""
    options.setdefault("port", 0)
    service = Service(**options)
    ts = ThreadedService(service).start()
    try:
        yield ts
    finally:
        ts.stop()


def require_realtime(ts, window_s: float = 1.0, min_rate: float = 0.25) -> None:
    """Skip, saying what was measured, when this machine cannot run the served bus near realtime
    now: over ``window_s`` of wall time its simulated time advanced less than ``min_rate`` times
    as fast (it re-anchors and runs slower when it cannot keep up; the tests' assertions hold
    down to that, checked with one core burnt on a machine at load average 12)."""
    runner = ts.service.runner
    before = ts.call(runner.report)
    time.sleep(window_s)
    after = ts.call(runner.report)
    wall_s = after.wall_s - before.wall_s
    rate = (after.sim_s - before.sim_s) / wall_s if wall_s > 0 else 0.0
    if rate < min_rate:
        pytest.skip(f"this machine cannot run the served bus near realtime now: {rate:.2f}x real time over "
                    f"{wall_s:.2f} s of wall time ({after.re_anchors - before.re_anchors} re-anchorings, "
                    f"{after.late_events - before.late_events} of {after.events - before.events} events later "
                    f"than {after.tolerance_ns / 1e6:g} ms)")


def wait_for(predicate, timeout_s: float, poll_s: float = 0.02) -> bool:
    """Poll ``predicate`` until it holds or ``timeout_s`` of wall time passes; its last value."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


class RawClient:
    """A socketcand client on a plain TCP socket (no python-can), with bounded waits."""

    def __init__(self, port, timeout_s=5.0):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        self.buf = b""
        self.timeout_s = timeout_s

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def element(self, timeout_s=None) -> str:
        """The next ``< ... >`` element from the server."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        while True:
            start = self.buf.find(b"<")
            end = self.buf.find(b">", start + 1) if start >= 0 else -1
            if end >= 0:
                element, self.buf = self.buf[start:end + 1], self.buf[end + 1:]
                return element.decode()
            if time.monotonic() > deadline:
                raise TimeoutError(f"no element from the server; buffer {self.buf[:200]!r}")
            self.sock.settimeout(max(0.01, deadline - time.monotonic()))
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError(f"server closed the connection; buffer {self.buf[:200]!r}")
            self.buf += chunk

    def until(self, predicate, max_elements=100_000, timeout_s=None) -> str:
        """The next element matching ``predicate``, within ``timeout_s`` in all."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        for _ in range(max_elements):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            element = self.element(left)
            if predicate(element):
                return element
        raise AssertionError("no matching element in time")

    def handshake(self, channel="hil0") -> None:
        assert self.element() == "< hi >"
        self.send(f"< open {channel} >".encode())
        assert self.element() == "< ok >"
        self.send(b"< rawmode >")
        assert self.element() == "< ok >"

    def close(self) -> None:
        self.sock.close()
