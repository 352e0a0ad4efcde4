"""Malformed socketcand traffic against a live server while a python-can client keeps receiving.

Every bad element gets one ``< error ... >`` (the connection stays usable: ``< echo >`` still
answers), abrupt disconnects only drop that client, and the watching client loses nothing: the
heartbeat counter it sees never skips and a valid frame sent after all the abuse still arrives.
"""
import socket
import struct

import can
import pytest

from hil.bus import Frame

from _socketcand_helpers import HEARTBEAT_ID, RawClient, served

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]

BAD_ELEMENTS = [
    (b"hello world\n", "garbage outside"),
    (b"< " + b"A" * 2000 + b" >", "longer than 1024"),
    (b"< frobnicate >", "unknown command"),
    (b"< send 12G 1 00 >", "bad CAN ID"),
    (b"< send 800 0 >", "out of range"),
    (b"< send 123 3 01 02 >", "does not match"),
    (b"< send 123 9 1 2 3 4 5 6 7 8 9 >", "at most 8"),
    (b"< send 123 1 1FF >", "bad data byte"),
    (b"< send 123 x >", "bad length"),
    (b"< \xff\xfe >", "non-ASCII"),
    (b"< send 123 1 < echo >", "nested opening bracket"),
    (b"<>", "empty command"),
    (b"< open hil0 >", "already open"),
    (b"< isotpmode >", "not supported"),
    (b"< statistics 1000 >", "unknown command"),  # only valid in control mode
]


def _echo_works(raw: RawClient) -> None:
    raw.send(b"< echo >")
    raw.until(lambda e: e == "< echo >", timeout_s=3)


def _heartbeat_counters(messages):
    return [m.data[0] >> 4 for m in messages if m.arbitration_id == HEARTBEAT_ID]


def test_bad_input_gets_errors_and_the_others_lose_nothing():
    with served() as ts:
        watcher = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=ts.port)
        seen = []
        try:
            bad = RawClient(ts.port)
            bad.handshake()
            for data, text in BAD_ELEMENTS:
                bad.send(data)
                error = bad.until(lambda e: e.startswith("< error ") and not e.startswith("< error 0"),
                                  timeout_s=3)
                assert text in error, (data[:40], error)
                _echo_works(bad)
            # an unterminated element longer than the limit, then the rest of it, then a good one
            bad.send(b"<" + b"x" * 5000)
            assert "longer than" in bad.until(lambda e: e.startswith("< error "), timeout_s=3)
            bad.send(b" still the same element > < echo >")
            bad.until(lambda e: e == "< echo >", timeout_s=3)
            # a half line, then an abrupt reset
            half = RawClient(ts.port)
            half.handshake()
            half.send(b"< send 123 1 ")
            half.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            half.close()
            # a client that vanishes before the handshake ends
            RawClient(ts.port).close()
            # and the bad client, still connected, sends one valid frame
            bad.send(b"< send 0AB 2 DE AD >")
            for _ in range(2000):
                msg = watcher.recv(3)
                assert msg is not None, "watcher stopped receiving"
                seen.append(msg)
                if msg.arbitration_id == 0x0AB:
                    break
            # a few more heartbeats after the abuse
            for _ in range(3):
                msg = watcher.recv(3)
                assert msg is not None
                seen.append(msg)
            bad.close()
        finally:
            watcher.shutdown()
        status = ts.call(ts.service.server.status)
    ids = [m.arbitration_id for m in seen]
    assert 0x0AB in ids and bytes(seen[ids.index(0x0AB)].data) == b"\xde\xad"
    assert 0x123 not in ids                     # no bad or half frame ever reached the bus
    counters = _heartbeat_counters(seen)
    assert len(counters) >= 3
    assert all((b - a) % 16 == 1 for a, b in zip(counters, counters[1:])), counters
    assert status["bad_input"] >= len(BAD_ELEMENTS) + 1
    assert status["dropped_to_clients"] == 0


def test_unknown_bus_and_commands_before_open():
    with served() as ts:
        raw = RawClient(ts.port)
        assert raw.element() == "< hi >"
        raw.send(b"< rawmode >")
        assert "open a bus first" in raw.element()
        raw.send(b"< open nosuchbus >")
        assert raw.element() == "< error could not open bus >"
        raw.send(b"< open hil0 >")
        assert raw.element() == "< ok >"
        raw.send(b"< controlmode >")
        assert raw.element() == "< ok >"
        raw.send(b"< statistics 100 >")
        stat = raw.until(lambda e: e.startswith("< stat "), timeout_s=3)
        rb, rp, tb, tp = map(int, stat[7:-2].split())
        assert rp >= 1 and rb == 8 * rp and tb == tp == 0
        raw.close()


def _babbler(world):
    world.bus.start_babbling(world.bus.attach("babbler"), Frame(0x600, bytes(8)))


@pytest.mark.parametrize("policy", ["drop", "close"])
def test_a_slow_client_does_not_stall_the_sim_or_the_others(policy):
    """A client that never reads, at 100 % bus load: its bounded buffer overflows (counted, or it
    is closed), while a reading client gets every frame and the simulation keeps wall time."""
    options = {"client_buffer_bytes": 64 * 1024, "overflow": policy, "socket_send_buffer_bytes": 16 * 1024}
    with served(setup=_babbler, server_options=options) as ts:
        slow = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        slow.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        slow.settimeout(5)
        slow.connect(("127.0.0.1", ts.port))
        slow.sendall(b"< open hil0 >< rawmode >")      # and never read again
        reader = RawClient(ts.port)
        reader.handshake()
        frames = 0
        def slow_dropped():
            status = ts.service.server.status()
            return any(c["dropped_out"] for c in status["clients"] + status["closed_clients"])
        for _ in range(40_000):  # at most ~5 s of a 100 % loaded bus
            if reader.element().startswith("< frame 600"):
                frames += 1
                if frames % 500 == 0 and ts.call(slow_dropped):
                    break
        status = ts.call(ts.service.server.status)
        report = ts.call(ts.service.runner.report)
        reader.close()
        slow.close()
    everyone = status["clients"] + status["closed_clients"]
    slow_status = [c for c in everyone if c["dropped_out"]]
    assert slow_status, everyone
    if policy == "close":
        assert slow_status[0]["close_reason"] == "output buffer overflow"
    reader_status = [c for c in everyone if c["frames_out"] >= frames and not c["dropped_out"]]
    assert reader_status, everyone
    assert report.sim_s > 0.05
