"""The socketcand server's connections over their life: timestamps, silent and idle connections,
clients that send and leave at once, and running totals over many clients.

Realtime tests (the server paces its bus to the wall clock in a background thread); deadlines are
short constructor parameters, every wait is bounded and generous, and nothing asserts a duration.
"""
import json
import socket
import struct
import time

import can
import pytest

from hil.bus import Frame
from hil.cli import main

from _socketcand_helpers import HEARTBEAT_ID, RawClient, served

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


def _wait_for(predicate, timeout_s=10.0, what="the condition"):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def _heartbeat(bus):
    for _ in range(200):
        msg = bus.recv(3)
        assert msg is not None, "no frame from the server"
        if msg.arbitration_id == HEARTBEAT_ID:
            return msg
    raise AssertionError("no heartbeat")


# -- timestamps (item: like the real daemon) --------------------------------------------------
def test_frame_timestamps_are_epoch_seconds_by_default():
    with served() as ts:
        bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=ts.port)
        try:
            first, second = _heartbeat(bus), _heartbeat(bus)
            now = time.time()
        finally:
            bus.shutdown()
    # the simulated clock mapped to the wall clock: near time.time() (not 1970 + a few seconds)
    assert abs(second.timestamp - now) < 5.0, (second.timestamp, now)
    assert second.timestamp - first.timestamp == pytest.approx(0.1, abs=30e-6)   # 100 ms simulated (± stuff bits)


def test_frame_timestamps_are_simulated_seconds_with_sim():
    with served(server_options={"timestamps": "sim"}) as ts:
        bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=ts.port)
        try:
            msg = _heartbeat(bus)
            sim_s = ts.call(lambda: ts.service.world.scheduler.now_s)
        finally:
            bus.shutdown()
    assert 0 < msg.timestamp <= sim_s


def test_serve_cli_takes_timestamps(capsys):
    assert main(["serve", "--socketcand", "127.0.0.1:0", "--duration", "0.2", "--timestamps", "sim",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["server"]["timestamps"] == "sim"
    with pytest.raises(SystemExit) as exc:
        main(["serve", "--timestamps", "gps"])
    assert exc.value.code == 2


# -- silent and idle connections ------------------------------------------------------------------
def test_silent_connections_are_closed_and_no_longer_lock_others_out():
    options = {"max_clients": 2, "idle_timeout_s": 0.15, "handshake_timeout_s": 30.0}
    with served(server_options=options) as ts:
        good = RawClient(ts.port)
        good.send(b"< open hil0 >")     # at once (not after < hi >): no stall of this thread can time it out
        assert good.element() == "< hi >" and good.element() == "< ok >"
        silent = RawClient(ts.port)
        assert silent.element() == "< hi >"
        refused = RawClient(ts.port)     # both places are taken
        assert refused.element() == "< error too many clients >"
        refused.close()
        assert silent.element(timeout_s=10) == "< error no input for 0.15 s before opening a bus >"
        with pytest.raises(ConnectionError):
            silent.element(timeout_s=10)        # and the server closed it
        silent.close()
        # the place is free again: python-can's client gets through its handshake (the idle
        # timeout off, so that a stalled test thread cannot fail it)
        ts.call(setattr, ts.service.server, "idle_timeout_s", None)
        bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=ts.port)
        try:
            _heartbeat(bus)
        finally:
            bus.shutdown()
        good.send(b"< echo >")     # a listener with a bus, its deadlines long past: still served
        good.until(lambda e: e == "< echo >", timeout_s=5)
        good.close()
        status = ts.call(ts.service.server.status)
    assert status["timed_out_connections"] == 1 and status["rejected_connections"] == 1


def test_a_client_that_talks_but_never_opens_a_bus_meets_the_handshake_deadline():
    options = {"handshake_timeout_s": 0.3, "idle_timeout_s": None}
    with served(server_options=options) as ts:
        chatty = RawClient(ts.port)
        assert chatty.element() == "< hi >"
        deadline = time.monotonic() + 10
        reply = None
        while time.monotonic() < deadline:
            try:
                chatty.send(b"< echo >")
                reply = chatty.element(timeout_s=5)
            except (ConnectionError, OSError):
                break
            if reply != "< echo >":
                break
        assert reply == "< error no bus opened within 0.3 s >"
        chatty.close()
        status = ts.call(ts.service.server.status)
    assert status["timed_out_connections"] == 1


@pytest.mark.skipif(not hasattr(socket, "TCP_KEEPIDLE"), reason="TCP_KEEPIDLE is Linux's option")
def test_connections_get_tcp_keepalive():
    with served(server_options={"keepalive_idle_s": 7}) as ts:
        raw = RawClient(ts.port)
        assert raw.element() == "< hi >"

        def options():
            sock = ts.service.server.clients[0].transport.get_extra_info("socket")
            return (sock.getsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE),
                    sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_KEEPIDLE))
        keepalive, idle_s = ts.call(options)
        raw.close()
    assert keepalive == 1 and idle_s == 7


# -- a client that sends and leaves at once -------------------------------------------------------
N_FRAMES = 500     # a burst that fits the TCP windows: all of it reaches the server's kernel


def _listener(got):
    def setup(world):
        world.bus.attach("listener").listeners.append(lambda frame, t_ns: got.append(frame))
    return setup


def _send_lines():
    """N_FRAMES sends, a bad element half-way and a half element at the end (dropped, no harm)."""
    lines = [f"< send 1AB 2 {i >> 8:X} {i & 0xFF:X} >".encode() for i in range(N_FRAMES)]
    lines.insert(N_FRAMES // 2, b"< frobnicate >")
    return b"".join(lines) + b"< send 1AB 2 FF"


@pytest.mark.parametrize("leave", ["close", "reset", "python-can"])
def test_a_client_that_sends_and_closes_at_once_loses_nothing(leave):
    got = []
    # a short transmit queue: most of the frames are still in TCP when the client goes
    with served(setup=_listener(got), server_options={"node_queue_size": 8}) as ts:
        n = N_FRAMES
        if leave == "python-can":       # as can.player --ignore-timestamps does
            bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=ts.port)
            for i in range(n):
                bus.send(can.Message(arbitration_id=0x1AB, data=[i >> 8, i & 0xFF], is_extended_id=False))
            bus.shutdown()               # it has unread frames from the bus: the close is a reset
        else:
            raw = RawClient(ts.port)
            if leave == "close":         # nothing unread: an orderly close (FIN)
                assert raw.element() == "< hi >"
                raw.send(b"< open hil0 >")
                assert raw.element() == "< ok >"
            else:                        # a reset right behind the data
                raw.handshake()
                raw.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            raw.send(_send_lines())
            raw.close()

        def settled():
            s = ts.service.server.status()
            return s["closed_clients_total"] == 1 and not s["leaving_clients"]
        _wait_for(lambda: ts.call(settled), what="the client's node to leave the bus")
        ours = ts.call(lambda: [bytes(f.data) for f in got if f.can_id == 0x1AB])
        status = ts.call(ts.service.server.status)
    assert ours == [bytes([i >> 8, i & 0xFF]) for i in range(n)]
    assert status["frames_from_clients"] == n and status["frames_discarded"] == 0
    assert status["bad_input"] == (0 if leave == "python-can" else 1)


# -- running totals -----------------------------------------------------------------------------
def test_status_totals_count_every_client_not_only_the_last_64():
    with served() as ts:
        for _ in range(100):
            raw = RawClient(ts.port)
            assert raw.element() == "< hi >"
            raw.send(b"< open hil0 >< frobnicate >< send 0AA 1 01 >")
            assert raw.element() == "< ok >"
            assert raw.element().startswith("< error unknown command")
            raw.close()
        _wait_for(lambda: ts.call(lambda: ts.service.server.status()["closed_clients_total"]) == 100,
                  what="100 closed clients")
        status = ts.call(ts.service.server.status)
    assert len(status["closed_clients"]) == 64          # the details of the last 64 only
    assert status["bad_input"] == 100 and status["frames_from_clients"] == 100


def _dominant_babbler(world):
    world.bus.start_babbling(world.bus.attach("babbler"), Frame(0x000, bytes(8)))   # wins every arbitration


def test_a_leaving_client_whose_frames_cannot_win_the_bus_is_let_go_and_counted():
    options = {"node_queue_size": 8, "leave_timeout_s": 0.05}
    with served(setup=_dominant_babbler, heartbeat=False, server_options=options) as ts:
        raw = RawClient(ts.port)
        assert raw.element() == "< hi >"
        raw.send(b"< open hil0 >")
        assert raw.element() == "< ok >"
        raw.send(_send_lines())
        raw.close()

        def gone():
            s = ts.service.server.status()
            return s["closed_clients_total"] == 1 and not s["leaving_clients"]
        _wait_for(lambda: ts.call(gone), what="the leave timeout")
        status = ts.call(ts.service.server.status)
    # its 8 queued frames and the one waiting for room were parsed and never sent: counted
    assert status["frames_from_clients"] == 9 and status["frames_discarded"] == 9
