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
