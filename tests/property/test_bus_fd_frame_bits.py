"""CAN FD frame length and phase split against a brute-force bitstream built from ISO 11898-1:2015.

The builder here is deliberately naive and shares nothing with ``hil.bus.frame``: lists of bits,
the field order of §10.4 written out, the stuff-count table written as the standard prints it,
the CRC register as a list, each bit tagged with the bit rate it is sent at.
"""
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.bus.frame import (FD_LENGTHS, FdFrame, fd_frame_bitstream, fd_frame_phase_bits,
                           fd_worst_case_bit_length, fd_worst_case_phase_bits)

NOMINAL, DATA = "n", "d"
# Stuff count modulo 8 -> (Gray code, parity), ISO 11898-1:2015 §10.4.2.6
STUFF_COUNT_TABLE = {0: "0000", 1: "0011", 2: "0110", 3: "0101", 4: "1100", 5: "1111", 6: "1010", 7: "1001"}
CRC17_TERMS = (16, 14, 13, 11, 6, 4, 3, 1, 0)          # x^17 implied
CRC21_TERMS = (20, 13, 11, 7, 4, 3, 0)                 # x^21 implied


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _crc(bits: list[int], width: int, terms: tuple[int, ...]) -> list[int]:
    register = [1] + [0] * (width - 1)                  # index 0 = x^(width-1); starts 1 0 0 ... 0
    for bit in bits:
        feedback = bit ^ register[0]
        register = register[1:] + [0]
        if feedback:
            for t in terms:
                register[width - 1 - t] ^= 1
    return register


def brute_force_fd(can_id: int, extended: bool, brs: bool, esi: bool, data: bytes) -> list[tuple[int, str]]:
    """Every bit of the frame with the rate it goes at: [(bit, 'n' or 'd'), ...]."""
    dlc = FD_LENGTHS.index(len(data))
    if extended:
        arbitration = [0] + _bits(can_id >> 18, 11) + [1, 1] + _bits(can_id & 0x3FFFF, 18) + [0]
    else:
        arbitration = [0] + _bits(can_id, 11) + [0, 0]   # SOF, ID, RRS, IDE
    before_switch = arbitration + [1, 0, int(brs)]       # FDF, res, BRS
    after_switch = [int(esi)] + _bits(dlc, 4) + [b for byte in data for b in _bits(byte, 8)]
    fast = DATA if brs else NOMINAL
    tagged = [(b, NOMINAL) for b in before_switch] + [(b, fast) for b in after_switch]

    stuffed, run_bit, run = [], None, 0                  # dynamic stuffing, SOF to end of data
    for i, (bit, rate) in enumerate(tagged):
        if run == 5:
            stuffed.append((1 - run_bit, rate))          # sent before this bit, at this bit's rate
            run_bit, run = 1 - run_bit, 1
        stuffed.append((bit, rate))
        run = run + 1 if bit == run_bit else 1
        run_bit = bit
    n_dynamic = len(stuffed) - len(tagged)               # a run of 5 at the very end: no stuff bit

    count = [int(c) for c in STUFF_COUNT_TABLE[n_dynamic % 8]]
    width, terms = (17, CRC17_TERMS) if len(data) <= 16 else (21, CRC21_TERMS)
    crc = _crc([b for b, _ in stuffed] + count, width, terms)
    field = count + crc
    crc_field = [1 - stuffed[-1][0]]                     # fixed stuff bit before the stuff count
    for i, bit in enumerate(field):
        crc_field.append(bit)
        if (i + 1) % 4 == 0 and i + 1 < len(field):
            crc_field.append(1 - bit)                    # fixed stuff bit after every 4th bit
    tail = [(1, fast)] + [(1, NOMINAL)] * (1 + 1 + 7 + 3)  # CRC delim; ACK slot, ACK delim, EOF, IFS
    return stuffed + [(b, fast) for b in crc_field] + tail


def split(bits: list[tuple[int, str]]) -> tuple[int, int]:
    return sum(r == NOMINAL for _, r in bits), sum(r == DATA for _, r in bits)


fd_frames = st.tuples(
    st.booleans(),
    st.integers(0, 0x1FFFFFFF),
    st.sampled_from(FD_LENGTHS).flatmap(lambda n: st.one_of(
        st.binary(min_size=n, max_size=n),
        st.lists(st.sampled_from([0x00, 0xFF, 0x0F, 0xF0]), min_size=n, max_size=n).map(bytes))),
    st.booleans(), st.booleans(),
).map(lambda t: (t[1] if t[0] else t[1] & 0x7FF, t[0], t[2], t[3], t[4]))


@settings(max_examples=400, deadline=None)
@given(fd_frames)
def test_fd_phase_bits_match_brute_force_bitstream(frame):
    can_id, extended, data, brs, esi = frame
    expected = split(brute_force_fd(can_id, extended, brs, esi, data))
    assert fd_frame_phase_bits.__wrapped__(can_id, extended, brs, esi, data) == expected
    assert FdFrame(can_id, data, extended, bitrate_switch=brs,
                 error_state_indicator=esi).phase_bits() == expected


@settings(max_examples=200, deadline=None)
@given(fd_frames)
def test_fd_reference_bitstream_is_the_brute_force_one(frame):
    can_id, extended, data, brs, esi = frame
    wire = brute_force_fd(can_id, extended, brs, esi, data)
    stream = fd_frame_bitstream(can_id, extended, brs, esi, data)
    assert stream.n_bits == len(wire)
    assert stream.value == int("".join(str(b) for b, _ in wire), 2)
    assert stream.phase_bits(brs) == split(wire)


@settings(max_examples=300, deadline=None)
@given(fd_frames)
def test_fd_length_within_unstuffed_and_worst_case_bounds(frame):
    can_id, extended, data, brs, esi = frame
    n = len(data)
    length = sum(fd_frame_phase_bits(can_id, extended, brs, esi, data))
    width = 17 if n <= 16 else 21
    fixed_stuff_bits = 6 if width == 17 else 7
    unstuffed = (41 if extended else 22) + 8 * n + 4 + width + fixed_stuff_bits + 1 + 12
    assert unstuffed <= length <= fd_worst_case_bit_length(n, extended)


@settings(max_examples=300, deadline=None)
@given(fd_frames)
def test_fd_phases_within_the_worst_case_split(frame):
    can_id, extended, data, brs, esi = frame
    nominal, fast = fd_frame_phase_bits(can_id, extended, brs, esi, data)
    bound_nominal, bound_fast = fd_worst_case_phase_bits(len(data), extended, brs)
    assert nominal <= bound_nominal and nominal + fast <= bound_nominal + bound_fast
    assert bound_nominal + bound_fast == fd_worst_case_bit_length(len(data), extended)
    assert nominal * 1000 + fast * 200 <= bound_nominal * 1000 + bound_fast * 200   # ns at 1 / 5 Mbit/s


def test_fd_worst_case_split_by_hand():
    # standard, BRS: SOF..BRS 17 bits + 3 stuff bits (after bits 5, 9, 13) + ACK..intermission 12
    assert fd_worst_case_phase_bits(64, False, True) == (32, 712 - 32)
    # 64 bytes: m = 22 + 512 = 534 bits, 133 stuff bits, stuff count 4, CRC-21, 7 fixed stuff bits,
    # CRC delimiter, 12 tail bits
    assert fd_worst_case_bit_length(64) == 534 + 133 + 4 + 21 + 7 + 1 + 12
    # extended: SOF..BRS 36 bits + 8 stuff bits + 12
    assert fd_worst_case_phase_bits(8, True, True)[0] == 36 + 8 + 12
    assert fd_worst_case_phase_bits(8, True, False) == (fd_worst_case_bit_length(8, True), 0)
