"""python-can's stock socketcand client, can.logger and a raw-socket reader against our server.

Realtime tests: the server paces the simulated bus to the wall clock in a background thread. Every
wait is bounded (socket timeouts, recv timeouts, a bounded number of frames).
"""
import re
import signal
import subprocess
import sys

import can
import pytest

from hil.bus import Frame

from _socketcand_helpers import HEARTBEAT_ID, RawClient, served

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


def _recv_until(bus, predicate, max_frames=500, timeout_s=3.0):
    for _ in range(max_frames):
        msg = bus.recv(timeout_s)
        assert msg is not None, "timed out waiting for a frame"
        if predicate(msg):
            return msg
    raise AssertionError("no matching frame")


def _socketcand_bus(port):
    return can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=port)


def test_two_python_can_clients_exchange_frames_and_see_the_emulated_node():
    with served() as ts:
        a, b = _socketcand_bus(ts.port), _socketcand_bus(ts.port)
        try:
            beat = _recv_until(a, lambda m: m.arbitration_id == HEARTBEAT_ID)
            assert not beat.is_extended_id and beat.dlc == 8
            b.send(can.Message(arbitration_id=0x123, data=[1, 2, 3], is_extended_id=False))
            b.send(can.Message(arbitration_id=0x1ABCDEF, data=[], is_extended_id=True))
            got = _recv_until(a, lambda m: m.arbitration_id == 0x123)
            assert bytes(got.data) == b"\x01\x02\x03" and not got.is_extended_id
            ext = _recv_until(a, lambda m: m.arbitration_id == 0x1ABCDEF)
            assert ext.is_extended_id and ext.dlc == 0
            # b's two frames share one wire: the second ends at least its own length after the first
            # (each is injected at the wall-derived time its TCP segment arrived; µs timestamps)
            min_gap_s = (Frame(0x1ABCDEF, b"", True).bit_length()) * 1e-6
            assert ext.timestamp - got.timestamp >= min_gap_s - 1e-6
            a.send(can.Message(arbitration_id=0x222, data=[9], is_extended_id=False))
            back = _recv_until(b, lambda m: m.arbitration_id == 0x222)
            assert bytes(back.data) == b"\x09"
        finally:
            a.shutdown()
            b.shutdown()
        status = ts.call(ts.service.server.status)
    # b never saw its own frames: a client does not get its frames back
    assert status["frames_from_clients"] == 3
    assert status["dropped_to_clients"] == 0 and status["bad_input"] == 0


def test_a_client_does_not_get_its_own_frames_back():
    with served() as ts:
        raw = RawClient(ts.port)
        raw.handshake()
        raw.send(b"< send 321 1 AA >")
        raw.send(b"< echo >")
        # everything up to the echo reply: heartbeats maybe, never our own 0x321
        seen = []
        while True:
            element = raw.element()
            if element == "< echo >":
                break
            seen.append(element)
        # give the frame time to cross the wire, then probe again
        _ = raw.until(lambda e: e.startswith(f"< frame {HEARTBEAT_ID:X}"), timeout_s=3)
        raw.send(b"< echo >")
        while (element := raw.element()) != "< echo >":
            seen.append(element)
        assert not any(e.startswith("< frame 321") for e in seen)
        raw.close()
        status = ts.call(ts.service.server.status)
        assert status["frames_from_clients"] == 1


def test_raw_socket_reader_sees_well_formed_frames_with_simulated_timestamps():
    with served(server_options={"timestamps": "sim"}) as ts:
        raw = RawClient(ts.port)
        raw.handshake()
        beats = [raw.until(lambda e: e.startswith(f"< frame {HEARTBEAT_ID:X} ")) for _ in range(3)]
        raw.close()
    pattern = re.compile(rf"^< frame {HEARTBEAT_ID:X} (\d+)\.(\d{{6}}) ([0-9A-F]{{16}}) >$")
    starts = []
    for element in beats:
        m = pattern.match(element)
        assert m, element
        end_us = int(m.group(1)) * 1_000_000 + int(m.group(2))
        # the frame's timestamp is its end of frame: start + its bitstream length (1 µs per bit)
        starts.append(end_us - (Frame(HEARTBEAT_ID, bytes.fromhex(m.group(3))).bit_length() - 3))
    # the heartbeat starts every 100 ms of simulated time, exactly
    assert all(s % 100_000 == 0 for s in starts), starts
    assert [t2 - t1 for t1, t2 in zip(starts, starts[1:])] == [100_000, 100_000]


def test_can_logger_records_through_the_server(tmp_path):
    out = tmp_path / "out.log"
    with served(server_options={"timestamps": "sim"}) as ts:
        cmd = [sys.executable, "-m", "can.logger", "-i", "socketcand", "-c", "hil0",
               "--bus-kwargs", "host=127.0.0.1", f"port={ts.port}", "-f", str(out)]
        # SIGINT at its default in the child: a shell that starts pytest in the background hands
        # it down ignored, and then can.logger would never stop and flush (seen in a flake audit)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            # wait (bounded: 200 heartbeats) until the logger has joined and received a few frames
            raw = RawClient(ts.port)
            raw.handshake()
            me = "%s:%d" % raw.sock.getsockname()[:2]

            def logger_frames():
                clients = ts.service.server.status()["clients"]
                return sum(c["frames_out"] for c in clients if c["peer"] != me)
            for _ in range(200):
                raw.until(lambda e: e.startswith(f"< frame {HEARTBEAT_ID:X}"), timeout_s=3)
                if ts.call(logger_frames) >= 3:
                    break
            else:
                raise AssertionError("can.logger never joined the server")
            raw.send(b"< send 0AB 2 DE AD >")
            raw.until(lambda e: e.startswith(f"< frame {HEARTBEAT_ID:X}"), timeout_s=3)
            raw.until(lambda e: e.startswith(f"< frame {HEARTBEAT_ID:X}"), timeout_s=3)
            raw.close()
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                _, stderr = proc.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, stderr = proc.communicate()
    assert proc.returncode == 0, stderr.decode(errors="replace")[-2000:]
    messages = list(can.LogReader(str(out)))
    ids = [m.arbitration_id for m in messages]
    assert ids.count(HEARTBEAT_ID) >= 3
    assert 0x0AB in ids
    sent = messages[ids.index(0x0AB)]
    assert bytes(sent.data) == b"\xde\xad"
    starts = [round(m.timestamp * 1e6) - (Frame(m.arbitration_id, bytes(m.data)).bit_length() - 3)
              for m in messages if m.arbitration_id == HEARTBEAT_ID]
    assert all(s % 100_000 == 0 for s in starts), starts


def _babbler(world):
    world.bus.start_babbling(world.bus.attach("babbler"), Frame(0x600, bytes(8)))


def test_python_can_handshake_holds_on_a_fully_loaded_bus():
    """The rawmode ``< ok >`` must reach python-can's client alone even at 100 % bus load."""
    with served(setup=_babbler) as ts:
        for _ in range(3):
            bus = _socketcand_bus(ts.port)   # raises CanError if a frame got glued to the ok
            try:
                msg = _recv_until(bus, lambda m: m.arbitration_id == 0x600)
                assert msg.dlc == 8
            finally:
                bus.shutdown()


def test_many_clients_each_frame_reaches_every_other_client():
    with served() as ts:
        raws = [RawClient(ts.port) for _ in range(6)]
        for raw in raws:
            raw.handshake()
        pycan = _socketcand_bus(ts.port)
        try:
            raws[0].send(b"< send 1F0 1 5A >")
            for raw in raws[1:]:
                assert raw.until(lambda e: e.startswith("< frame 1F0 "), timeout_s=3).endswith(" 5A >")
            assert bytes(_recv_until(pycan, lambda m: m.arbitration_id == 0x1F0).data) == b"\x5a"
            pycan.send(can.Message(arbitration_id=0x1F1, data=[1], is_extended_id=False))
            for raw in raws:
                raw.until(lambda e: e.startswith("< frame 1F1 "), timeout_s=3)
        finally:
            pycan.shutdown()
            for raw in raws:
                raw.close()
        status = ts.call(ts.service.server.status)
    assert status["connections"] == 7 and status["dropped_to_clients"] == 0
