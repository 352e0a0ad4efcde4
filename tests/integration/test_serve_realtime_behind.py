"""``hil serve`` that cannot keep its ``--rate`` (posture_leg at 20x: the simulation does a few x on
this kind of machine): it still answers new clients, says at once on stderr that it fell behind,
and stops on SIGINT/SIGTERM within 1 s of wall time with a summary reporting the re-anchoring.
Before the runner ran its events in bounded slices it was still running 60 s after the SIGINT."""
import json
import os
import selectors
import signal
import subprocess
import sys
import time

import pytest

from _socketcand_helpers import RawClient

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(180)]
READY = "on socketcand 127.0.0.1:"


def _cpu_share(cpu_s: float = 0.05) -> float:
    """The share of one core this process gets now: CPU time over wall time of a busy loop."""
    wall0, cpu0 = time.monotonic(), time.process_time()
    while time.process_time() - cpu0 < cpu_s:
        pass
    return cpu_s / (time.monotonic() - wall0)


def _start_server(*args):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "hil", "serve", "--socketcand", "127.0.0.1:0", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    sel = selectors.DefaultSelector()
    sel.register(proc.stderr, selectors.EVENT_READ)
    lines = []
    deadline = time.monotonic() + 120       # imports + building the robot: seconds, more under load
    while time.monotonic() < deadline:
        if not sel.select(timeout=1.0):
            continue
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if READY in line:
            port = int(line.split(READY)[1].split()[0])
            return proc, port, sel, lines
    proc.kill()
    raise AssertionError(f"hil serve did not come up: {''.join(lines)}")


def _stderr_until(proc, sel, lines, predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(predicate(line) for line in lines):
            return True
        if sel.select(timeout=0.2):
            line = proc.stderr.readline()
            if line:
                lines.append(line)
    return any(predicate(line) for line in lines)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_served_robot_that_cannot_keep_its_rate_answers_says_so_and_stops_within_a_second(sig):
    share = _cpu_share()
    if share < 0.15:
        pytest.skip(f"this process gets {share:.0%} of a core now: too little to time a 1 s stop")
    proc, port, sel, lines = _start_server("--robot", "posture_leg", "--rate", "20", "--json")
    try:
        assert _stderr_until(proc, sel, lines, lambda l: "cannot keep rate 20" in l, 30), "".join(lines)
        client = RawClient(port, timeout_s=10.0)       # a new client still gets its < hi >
        client.handshake()
        client.until(lambda e: e.startswith("< frame "), timeout_s=10.0)
        client.close()
        sent = time.monotonic()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
        stopped_s = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert stopped_s < 1.0, f"exit {stopped_s:.2f} s after {sig.name}"
    rt = json.loads(out)["realtime"]
    assert rt["re_anchors"] >= 1 and rt["behind_max_s"] > 0.1
    assert 0 < rt["effective_rate"] < 20
