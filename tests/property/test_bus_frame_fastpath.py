"""The cached-header fast path of ``frame_bit_length`` equals the whole-integer reference count."""
from hypothesis import given, settings, strategies as st

from hil.bus.frame import frame_bit_length, frame_bit_length_reference

frames = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.just(False), st.binary(max_size=8)),
    st.tuples(st.integers(0, 0x1FFFFFFF), st.just(True), st.binary(max_size=8)),
    st.tuples(st.integers(0, 0x7FF), st.just(False), st.lists(st.sampled_from([0, 0xFF]), max_size=8).map(bytes)),
)


@settings(max_examples=400, deadline=None)
@given(frames)
def test_fast_path_matches_reference(frame):
    can_id, extended, data = frame
    assert frame_bit_length.__wrapped__(can_id, extended, False, len(data), data) == \
        frame_bit_length_reference(can_id, extended, False, len(data), data)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0x7FF), st.booleans(), st.integers(0, 15))
def test_fast_path_matches_reference_for_remote_frames(can_id, extended, dlc):
    assert frame_bit_length.__wrapped__(can_id, extended, True, dlc, b"") == \
        frame_bit_length_reference(can_id, extended, True, dlc, b"")
