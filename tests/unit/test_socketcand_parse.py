"""socketcand command parsing and frame formatting (no sockets)."""
import pytest

from hil.bus import Frame
from hil.socketcand import BadCommand, format_frame, format_timestamp, is_loopback, parse_send


def test_python_can_style_send_lines_parse():
    # python-can's client writes "< send 123 3 1 f1 a >", "< send 01234567 0  >"
    assert parse_send("send 123 3 1 f1 a".split(), remote=False) == Frame(0x123, b"\x01\xf1\x0a")
    assert parse_send("send 01234567 0".split(), remote=False) == Frame(0x1234567, b"", True)
    assert parse_send("send 7FF 8 0 1 2 3 4 5 6 7".split(), remote=False) == Frame(0x7FF, bytes(range(8)))
    assert parse_send("send 1 0".split(), remote=False) == Frame(1, b"")
    assert parse_send("sendrtr 1AAAAAAA 2".split(), remote=True) == Frame(0x1AAAAAAA, b"", True, True, 2)


@pytest.mark.parametrize("line, text", [
    ("send", "needs an ID"),
    ("send 12G 0", "bad CAN ID"),
    ("send 800 0", "out of range for a standard"),
    ("send 20000000 0", "out of range for an extended"),
    ("send 123456789 0", "bad CAN ID"),
    ("send 123 x", "bad length"),
    ("send 123 9 1 2 3 4 5 6 7 8 9", "at most 8"),
    ("send 123 2 1", "does not match"),
    ("send 123 1 1 2", "does not match"),
    ("send 123 1 100", "bad data byte"),
    ("send 123 1 zz", "bad data byte"),
    ("sendrtr 123 1 5", "no data"),
])
def test_bad_send_lines_are_rejected_with_a_reason(line, text):
    with pytest.raises(BadCommand, match=text):
        parse_send(line.split(), remote=line.startswith("sendrtr"))


def test_frame_format_matches_socketcand():
    assert format_frame(Frame(0x123, b"\x11\x22\xab"), 23_424_242_999) == b"< frame 123 23.424242 1122AB >"
    assert format_frame(Frame(0x1ABCDEF, b"", True), 5_000) == b"< frame 01ABCDEF 0.000005  >"
    assert format_frame(Frame(0x10, b"", False, True, 4), 1_000_000_000) == b"< rtr 010 1.000000 4 >"
    assert format_timestamp(999) == "0.000000"


def test_loopback_detection():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.1.2.3") and not is_loopback("example.org")


# -- the server's timestamps and its writes (a server object, no sockets) -------------------------
import asyncio  # noqa: E402

from hil.bus import SimBus  # noqa: E402
from hil.clock import Scheduler  # noqa: E402
from hil.realtime import RealtimeRunner  # noqa: E402
from hil.socketcand import SocketcandServer, _Client  # noqa: E402

EPOCH_NS = 1_797_000_000_123_456_789   # a wall-clock instant in 2026


def _server(**options):
    scheduler = Scheduler()
    bus = SimBus(scheduler)
    return SocketcandServer(bus, RealtimeRunner(scheduler), port=0, **options), scheduler


def test_epoch_timestamps_are_the_wall_clock_at_the_first_timestamp_plus_simulated_time():
    server, scheduler = _server(epoch_clock_ns=lambda: EPOCH_NS)
    scheduler.run_until(2_000_000_000)          # the first timestamp is written at 2 s simulated
    line = server.format_cached(Frame(0x123, b"\x01"), 2_000_000_000)
    assert line.lstrip() == b"< frame 123 1797000000.123456 01 >" and len(line) == 64   # one slot
    # later frames: the same offset plus their simulated time (exact simulated intervals)
    assert server.format_cached(Frame(0x123, b"\x02"), 2_250_000_000).lstrip() == b"< frame 123 1797000000.373456 02 >"
    assert server.status()["timestamps"] == "epoch"
    assert server.status()["timestamp_offset_s"] == pytest.approx((EPOCH_NS - 2_000_000_000) / 1e9)


def test_sim_timestamps_are_the_simulated_time():
    server, scheduler = _server(timestamps="sim", epoch_clock_ns=lambda: EPOCH_NS)
    scheduler.run_until(2_000_000_000)
    assert server.format_cached(Frame(0x123, b"\x01"), 2_000_250_000).lstrip() == b"< frame 123 2.000250 01 >"


def test_bad_server_options_are_refused():
    with pytest.raises(ValueError, match="timestamps"):
        _server(timestamps="gps")
    with pytest.raises(ValueError, match="idle_timeout_s"):
        _server(idle_timeout_s=0)
    with pytest.raises(ValueError, match="max_write_bytes"):
        _server(max_write_bytes=-1)


class _RecordingTransport(asyncio.Transport):
    def __init__(self):
        super().__init__()
        self.writes: list[bytes] = []

    def write(self, data):
        self.writes.append(bytes(data))

    def get_write_buffer_size(self):
        return 0

    def is_closing(self):
        return False

    def get_extra_info(self, name, default=None):
        return default


def _written_by_a_burst(**options):
    """The writes a raw-mode client gets for one loop iteration's burst of 100 frames (1..8
    bytes, standard and extended IDs), after its rawmode ``< ok >``."""
    async def run():
        server, _ = _server(handshake_grace_s=0, handshake_timeout_s=None, idle_timeout_s=None, **options)
        client = _Client(server)
        transport = _RecordingTransport()
        client.connection_made(transport)
        client.data_received(b"< open hil0 >< rawmode >")
        assert transport.writes == [b"< hi >", b"< ok >", b"< ok >"]   # each alone, unpadded
        transport.writes.clear()
        for i in range(100):
            frame = Frame(0x100 + i if i % 2 else 0x1ABCDE00 + i, bytes(range(1 + i % 8)), not i % 2)
            client._on_frame(frame, 1_797_000_000_000_000_000 + 1_000_000 * i)
        await asyncio.sleep(0)
        assert client.frames_out == 100
        return transport.writes
    return asyncio.run(run())


def test_frames_are_written_whole_in_bounded_writes_of_whole_slots():
    writes = _written_by_a_burst()            # defaults: writes <= 512 bytes, 64-byte slots
    assert len(writes) > 1
    for data in writes:
        assert data.endswith(b" >") and data.lstrip().startswith(b"< frame "), data
        assert len(data) <= 512 and len(data) % 64 == 0
    stream = b"".join(writes)
    slots = [stream[k:k + 64] for k in range(0, len(stream), 64)]
    assert len(slots) == 100 and all(s.endswith(b" >") and s.count(b"<") == 1 for s in slots)


def test_unpadded_and_unbounded_writes_are_options():
    writes = _written_by_a_burst(max_write_bytes=None, slot_bytes=None)
    assert len(writes) == 1 and writes[0].count(b"< frame ") == 100 and writes[0].startswith(b"< frame ")
