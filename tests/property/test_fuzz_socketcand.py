"""Fuzz (bounded, deterministic): the socketcand parser and server (``hil.fuzzing``; long runs:
``hil fuzz --target socketcand --seconds N``). The server runs on a lockstep scheduler with a
manual clock, so nothing here depends on the wall clock."""
import pytest
from hypothesis import HealthCheck, given, settings

from hil import fuzzing


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(fuzzing.TOKENS)
def test_parse_send_gives_a_valid_frame_or_a_bad_command(tokens):
    fuzzing.check_parse_send(tokens)


@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(fuzzing.SOCKETCAND_CASE)
def test_the_server_survives_any_client_input_and_forwards_exactly_the_good_frames(case):
    fuzzing.run_socketcand_case(case)


def test_the_server_check_sees_a_frame_it_was_not_sent(monkeypatch):
    pieces = (("send", (0x123, False, b"\x01\x02")), ("between", "junk"))
    stream, expected = fuzzing._pieces_bytes(pieces)
    assert stream == b"< send 123 2 1 2 >junk" and expected == [(0x123, False, b"\x01\x02")]
    fuzzing.run_socketcand_case((pieces, (7,)))
    # the same input with a wrong expectation (a frame the client never sent) must fail the check
    monkeypatch.setattr(fuzzing, "_pieces_bytes", lambda p: (stream, expected + [(0x7FF, False, b"")]))
    with pytest.raises(AssertionError, match="observer got"):
        fuzzing.run_socketcand_case((pieces, (7,)))
