"""Frame length against an independent, brute-force bitstream builder (Bosch CAN 2.0 spec)."""
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bus.frame import Frame, frame_bit_length, worst_case_bit_length


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _crc15(bits: list[int]) -> list[int]:
    # Bosch CAN 2.0 part A §3.1.1: CRC_RG shifted left, XOR 0x4599 when CRCNXT
    register = [0] * 15
    for bit in bits:
        crc_next = bit ^ register[0]
        register = register[1:] + [0]
        if crc_next:
            register = [r ^ p for r, p in zip(register, _bits(0x4599, 15))]
    return register


def _stuffed(bits: list[int]) -> list[int]:
    out, run_bit, run = [], None, 0
    for bit in bits:
        out.append(bit)
        run = run + 1 if bit == run_bit else 1
        run_bit = bit
        if run == 5:
            out.append(1 - bit)
            run_bit, run = 1 - bit, 1
    return out


def brute_force_length(can_id: int, extended: bool, remote: bool, data: bytes) -> int:
    dlc = len(data)
    if extended:
        head = [0] + _bits(can_id >> 18, 11) + [1, 1] + _bits(can_id & 0x3FFFF, 18) + [int(remote), 0, 0]
    else:
        head = [0] + _bits(can_id, 11) + [int(remote), 0, 0]
    head += _bits(dlc, 4)
    payload = [] if remote else [b for byte in data for b in _bits(byte, 8)]
    crc_input = head + payload
    stuffed = _stuffed(crc_input + _crc15(crc_input))
    trailer = [1] + [1] + [1] + [1] * 7 + [1] * 3  # CRC delim, ACK slot (sent recessive), ACK delim, EOF, IFS
    return len(stuffed) + len(trailer)


frames = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.just(False), st.binary(max_size=8)),
    st.tuples(st.integers(0, 0x1FFFFFFF), st.just(True), st.binary(max_size=8)),
)


@settings(max_examples=400, deadline=None)
@given(frames)
def test_length_matches_brute_force_bitstream(frame):
    can_id, extended, data = frame
    assert frame_bit_length(can_id, extended, False, len(data), data) == brute_force_length(can_id, extended, False, data)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 0x7FF), st.integers(0, 8))
def test_remote_frame_length_matches_brute_force(can_id, dlc):
    # a remote frame carries the DLC of the data it requests, but no data field
    frame = Frame(can_id, b"", is_remote=True, dlc=dlc)
    assert frame.bit_length() == brute_force_length(can_id, False, True, bytes(dlc))


@settings(max_examples=300, deadline=None)
@given(frames)
def test_length_within_unstuffed_and_worst_case_bounds(frame):
    can_id, extended, data = frame
    n = len(data)
    length = frame_bit_length(can_id, extended, False, n, data)
    unstuffed = (67 if extended else 47) + 8 * n
    assert unstuffed <= length <= worst_case_bit_length(n, extended)
