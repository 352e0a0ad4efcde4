"""A CAN frame (classic CAN 2.0 and CAN FD) and its bitstream length (ISO 11898-1:2015).

The frame duration on the wire is counted from the real bitstream:
SOF, arbitration and control fields, data, CRC-15 (polynomial 0x4599 over SOF..data), with the
actual stuff bits (after five equal bits a complementary one, from SOF through the CRC sequence,
stuff bits counting toward the next run), then CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF
and 3-bit intermission. Unstuffed that is 47 + 8n bits (standard) and 67 + 8n (extended).

The hot path works on Python ints: the CRC runs bit by bit over the few header bits that are not
byte-aligned, then byte-wise through a table; stuff bits are counted byte-wise through a
finite-state table (state = last bit, run length). ``tests/property/test_bus_frame_bits.py``
checks both against a brute-force bit-list builder.

CAN FD frames (ISO 11898-1:2015 §10.4, FD base and extended format) are counted below the classic
ones (``fd_frame_phase_bits``), in two parts: the bits sent at the nominal bit rate and those sent
at the data bit rate when the frame has its BRS bit set.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

from dbc.fd import FD_LENGTHS

CRC15_POLY = 0x4599
STANDARD_ID_MAX = 0x7FF
EXTENDED_ID_MAX = 0x1FFFFFFF
# CRC delimiter, ACK slot, ACK delimiter, end of frame (7), intermission (3).
TRAILER_BITS = 1 + 1 + 1 + 7 + 3
INTERMISSION_BITS = 3
# Error frame: 6-bit error flag (superposed flags of other nodes overlap it here), 8-bit delimiter.
ERROR_FRAME_BITS = 6 + 8
# An error-passive transmitter waits 8 more bits after the intermission ("suspend transmission").
SUSPEND_TRANSMISSION_BITS = 8


# CAN FD: the data length of each DLC code (ISO 11898-1:2015 Table 5), from dbc.fd.
_FD_DLC_OF_LENGTH = {n: code for code, n in enumerate(FD_LENGTHS)}


def fd_dlc(n_bytes: int) -> int:
    """The DLC code of an FD frame carrying ``n_bytes``; ValueError if no code has that length."""
    code = _FD_DLC_OF_LENGTH.get(n_bytes)
    if code is None:
        raise ValueError(f"{n_bytes} data bytes is no CAN FD length (0-8, 12, 16, 20, 24, 32, 48 or 64)")
    return code


def _check_can_id(can_id: int, is_extended: bool) -> None:
    limit = EXTENDED_ID_MAX if is_extended else STANDARD_ID_MAX
    if not 0 <= can_id <= limit:
        kind = "extended" if is_extended else "standard"
        raise ValueError(f"can_id 0x{can_id:X} out of range for a {kind} frame")


NOT_FD_FLAGS_ERROR = "bitrate_switch and error_state_indicator exist only in CAN FD frames (is_fd)"


@dataclass(frozen=True, slots=True)
class Frame:
    """One classic CAN frame as the bus sees it (``FdFrame`` is its CAN FD kind)."""

    can_id: int
    data: bytes = b""
    is_extended: bool = False
    is_remote: bool = False
    dlc: int | None = None  # remote frames carry a DLC without data; defaults to len(data)
    is_fd: ClassVar[bool] = False
    bitrate_switch: ClassVar[bool] = False
    error_state_indicator: ClassVar[bool] = False

    def __post_init__(self):
        _check_can_id(self.can_id, self.is_extended)
        if len(self.data) > 8:
            raise ValueError(f"data has {len(self.data)} bytes, a classic CAN frame carries at most 8")
        if self.is_remote and self.data:
            raise ValueError("a remote frame carries no data")
        if self.dlc is not None and not (0 <= self.dlc <= 15):
            raise ValueError(f"dlc {self.dlc} out of range 0..15")

    @property
    def length(self) -> int:
        return self.dlc if self.dlc is not None else len(self.data)

    @property
    def arbitration_key(self) -> int:
        """Lower wins arbitration: the bits as sent, dominant 0 (ID, RTR/SRR, IDE, ID ext, RTR).

        A standard frame beats an extended one with the same base ID (RTR/IDE dominant there
        against SRR/IDE recessive); a data frame beats a remote frame with the same ID. An FD
        frame's RRS bit is dominant, as a classic data frame's RTR.
        """
        if self.is_extended:
            base, ext = self.can_id >> 18, self.can_id & 0x3FFFF
            return (base << 21) | (1 << 20) | (1 << 19) | (ext << 1) | int(self.is_remote)
        return (self.can_id << 21) | (int(self.is_remote) << 20)

    def bit_length(self) -> int:
        return frame_bit_length(self.can_id, self.is_extended, self.is_remote, self.length,
                                b"" if self.is_remote else self.data)

    def phase_bits(self) -> tuple[int, int]:
        """(bits at the nominal bit rate, bits at the data bit rate): all nominal here."""
        return self.bit_length(), 0


@dataclass(frozen=True, slots=True)
class FdFrame(Frame):
    """One CAN FD frame (ISO 11898-1:2015): 0..8, 12, 16, 20, 24, 32, 48 or 64 data bytes.

    ``bitrate_switch`` (BRS) sends the data phase at the bus's data bit rate.
    ``error_state_indicator`` (ESI) is recessive when the transmitter is error-passive; the bus sets
    it from the sending node's state as it puts the frame on the wire (§10.4.2.4), so the value a
    sender passes in is not what receivers see. A separate class keeps the classic frame, which
    most traffic is, as cheap to build as before.
    """

    bitrate_switch: bool = False
    error_state_indicator: bool = False
    is_fd: ClassVar[bool] = True

    def __post_init__(self):
        _check_can_id(self.can_id, self.is_extended)
        if self.is_remote:
            raise ValueError("CAN FD has no remote frames")
        fd_dlc(len(self.data))
        if self.dlc is not None and self.dlc != len(self.data):
            raise ValueError(f"an FD frame's length is its data's ({len(self.data)} bytes), not dlc {self.dlc}")

    def bit_length(self) -> int:
        return sum(self.phase_bits())

    def phase_bits(self) -> tuple[int, int]:
        """(bits at the nominal bit rate, bits at the data bit rate); the second is 0 without BRS."""
        return fd_frame_phase_bits(self.can_id, self.is_extended, self.bitrate_switch,
                                   self.error_state_indicator, self.data)


def _crc15_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 7
        for _ in range(8):
            crc = ((crc << 1) ^ CRC15_POLY) if crc & 0x4000 else (crc << 1)
        table.append(crc & 0x7FFF)
    return table


_CRC_TABLE = _crc15_table()


def crc15_bits(value: int, n_bits: int, crc: int = 0) -> int:
    """CRC-15 of the ``n_bits`` most significant-first bits of ``value``, bit by bit."""
    for i in range(n_bits - 1, -1, -1):
        bit = (value >> i) & 1
        crc_next = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if crc_next:
            crc ^= CRC15_POLY
    return crc


def crc15_bytes(data: bytes, crc: int = 0) -> int:
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
    return crc


def _stuff_bit(last: int, run: int, bit: int) -> tuple[int, int, int]:
    """One bit through the stuffing machine (the stuff bit right after the fifth equal bit, and
    counting toward the next run): (last bit, run length, 1 if a stuff bit follows this one)."""
    if run and bit == last:
        run += 1
    else:
        last, run = bit, 1
    if run == 5:
        return 1 - bit, 1, 1
    return last, run, 0


def _stuff_tables() -> tuple[list[list[int]], list[list[int]]]:
    """For each state (last bit * 8 + run length 1..5; state 0 = start of frame) and byte:
    the stuff bits inserted while shifting the byte in MSB first, and the state after."""
    n_states = 16
    stuff_count = [[0] * 256 for _ in range(n_states)]
    next_state = [[0] * 256 for _ in range(n_states)]
    for state in range(n_states):
        for byte in range(256):
            last, run = state >> 3, state & 7
            inserted = 0
            for i in range(7, -1, -1):
                bit = (byte >> i) & 1
                last, run, stuffed = _stuff_bit(last, run, bit)
                inserted += stuffed
            stuff_count[state][byte] = inserted
            next_state[state][byte] = (last << 3) | run
    return stuff_count, next_state


_STUFF_COUNT, _STUFF_NEXT = _stuff_tables()


def count_stuff_bits(value: int, n_bits: int) -> int:
    """Stuff bits the transmitter inserts into the ``n_bits`` MSB-first bits of ``value``."""
    lead = n_bits % 8
    last = run = inserted = 0
    for i in range(n_bits - 1, n_bits - 1 - lead, -1):
        bit = (value >> i) & 1
        last, run, stuffed = _stuff_bit(last, run, bit)
        inserted += stuffed
    state = (last << 3) | run
    counts, nexts = _STUFF_COUNT, _STUFF_NEXT
    for shift in range(n_bits - lead - 8, -1, -8):
        byte = (value >> shift) & 0xFF
        inserted += counts[state][byte]
        state = nexts[state][byte]
    return inserted


def header_bits(can_id: int, is_extended: bool, is_remote: bool, dlc: int) -> tuple[int, int]:
    """SOF through DLC as (value, bit count), MSB first.

    Standard: SOF, ID(11), RTR, IDE=0, r0, DLC(4) = 19 bits.
    Extended: SOF, ID base(11), SRR=1, IDE=1, ID ext(18), RTR, r1, r0, DLC(4) = 39 bits.
    """
    rtr = int(is_remote)
    if is_extended:
        base, ext = can_id >> 18, can_id & 0x3FFFF
        value = (((((base << 1 | 1) << 1 | 1) << 18 | ext) << 1 | rtr) << 2) << 4 | dlc
        return value, 39
    value = ((can_id << 1 | rtr) << 2) << 4 | dlc
    return value, 19


def _stuff_table_partial(width: int) -> list[list[int]]:
    """Stuff bits inserted while shifting in a ``width``-bit chunk MSB first, per FSM state."""
    table = [[0] * (1 << width) for _ in range(16)]
    for state in range(16):
        for chunk in range(1 << width):
            last, run = state >> 3, state & 7
            inserted = 0
            for i in range(width - 1, -1, -1):
                bit = (chunk >> i) & 1
                last, run, stuffed = _stuff_bit(last, run, bit)
                inserted += stuffed
            table[state][chunk] = inserted
    return table


_STUFF_COUNT7 = _stuff_table_partial(7)
# (can_id, is_extended, is_remote, dlc) -> (CRC register, stuff FSM state, stuff bits so far) after
# the header (SOF..DLC). Both the CRC and the stuff counter are bit-serial machines, so a frame can
# continue from its header's state byte by byte through the data and the CRC field.
_HEADER_STATES: dict[tuple[int, bool, bool, int], tuple[int, int, int]] = {}
_HEADER_STATES_MAX = 1 << 16


def _header_state(can_id: int, is_extended: bool, is_remote: bool, dlc: int) -> tuple[int, int, int]:
    """The header's leading 3 (standard) or 7 (extended) bits bit by bit, then its bytes through
    the CRC and stuff tables."""
    head, n_head = header_bits(can_id, is_extended, is_remote, dlc)
    lead = n_head % 8
    crc = crc15_bits(head >> (n_head - lead), lead)
    last = run = inserted = 0
    for i in range(n_head - 1, n_head - 1 - lead, -1):
        bit = (head >> i) & 1
        last, run, stuffed = _stuff_bit(last, run, bit)
        inserted += stuffed
    state = (last << 3) | run
    table, counts, nexts = _CRC_TABLE, _STUFF_COUNT, _STUFF_NEXT
    for shift in range(n_head - lead - 8, -1, -8):
        byte = (head >> shift) & 0xFF
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
        inserted += counts[state][byte]
        state = nexts[state][byte]
    return crc, state, inserted


@lru_cache(maxsize=4096)
def frame_bit_length(can_id: int, is_extended: bool, is_remote: bool, dlc: int, data: bytes) -> int:
    """Bits on the wire from SOF through intermission, counting the actual stuff bits.

    The header's CRC and stuffing state is cached per (ID, format, RTR, DLC); the data bytes and
    the 15 CRC bits then go through the byte tables (``frame_bit_length_reference`` is the
    straightforward version over one big integer; the property tests check both).
    """
    key = (can_id, is_extended, is_remote, dlc)
    state_after_header = _HEADER_STATES.get(key)
    if state_after_header is None:
        if len(_HEADER_STATES) >= _HEADER_STATES_MAX:
            _HEADER_STATES.clear()
        state_after_header = _HEADER_STATES[key] = _header_state(can_id, is_extended, is_remote, dlc)
    crc, state, inserted = state_after_header
    table, counts, nexts = _CRC_TABLE, _STUFF_COUNT, _STUFF_NEXT
    for byte in data:
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
        inserted += counts[state][byte]
        state = nexts[state][byte]
    high = crc >> 7
    inserted += counts[state][high] + _STUFF_COUNT7[nexts[state][high]][crc & 0x7F]
    return (39 if is_extended else 19) + 8 * len(data) + 15 + inserted + TRAILER_BITS


def frame_bit_length_reference(can_id: int, is_extended: bool, is_remote: bool, dlc: int, data: bytes) -> int:
    """The same count over one integer holding the whole stuffed region (slower, simpler)."""
    head, n_head = header_bits(can_id, is_extended, is_remote, dlc)
    lead = n_head % 8
    crc = crc15_bits(head >> (n_head - lead), lead)
    crc = crc15_bytes(((head & ((1 << (n_head - lead)) - 1)).to_bytes((n_head - lead) // 8, "big")), crc)
    crc = crc15_bytes(data, crc)
    n_data = 8 * len(data)
    stuffed_region = ((head << n_data | int.from_bytes(data, "big")) << 15) | crc
    n_region = n_head + n_data + 15
    return n_region + count_stuff_bits(stuffed_region, n_region) + TRAILER_BITS


def worst_case_bit_length(n_bytes: int, is_extended: bool = False) -> int:
    """Davis, Burns, Bril, Lukkien (2007): g + 8n + 13 + floor((g + 8n - 1)/4), g = 34 or 54."""
    g = 54 if is_extended else 34
    return g + 8 * n_bytes + 13 + (g + 8 * n_bytes - 1) // 4


# -- CAN FD (ISO 11898-1:2015) ------------------------------------------------------------------
# The FD frame: SOF, identifier, RRS (dominant), IDE, [ID extension, RRS], FDF (recessive),
# res (dominant), BRS, ESI, DLC (4), data (0..64 bytes), then the CRC field: stuff count (3-bit
# Gray code of the dynamic stuff bits modulo 8, and an even-parity bit) and the CRC sequence,
# CRC-17 for up to 16 data bytes, CRC-21 above (§10.4.2.6). Dynamic stuff bits (as in classic
# frames) run from SOF to the end of the data field; no dynamic stuff bit stands directly before the
# stuff count, where the CRC field's first fixed stuff bit goes. Fixed stuff bits (each the
# complement of the bit before it) stand before the stuff count and after every fourth bit of the
# stuff count and CRC sequence (§10.5). The CRC covers SOF..data with their dynamic stuff bits and
# the stuff count, not the fixed stuff bits. Then CRC delimiter, ACK slot, ACK delimiter, EOF (7),
# intermission (3).
#
# Bit rates: with BRS set, the bit rate switches from nominal to data at the BRS bit's sample point
# and back at the CRC delimiter's sample point (§11.3.1.3). Split that way, BRS and the CRC
# delimiter together last one nominal plus one data bit whatever the sample points, so counting BRS
# at the nominal rate and the CRC delimiter at the data rate gives the frame's exact duration; every
# time the bus schedules (end of frame, error flags after the ACK slot) lies in the nominal phase.
CRC17_POLY = 0x1685B    # x^17 + x^16 + x^14 + x^13 + x^11 + x^6 + x^4 + x^3 + x + 1
CRC21_POLY = 0x102899   # x^21 + x^20 + x^13 + x^11 + x^7 + x^4 + x^3 + 1
CRC17_MAX_DATA_BYTES = 16
STUFF_COUNT_BITS = 3 + 1
# After the CRC delimiter, at the nominal rate: ACK slot, ACK delimiter, EOF (7), intermission (3).
FD_NOMINAL_TAIL_BITS = 1 + 1 + 7 + 3


def fd_crc_width(n_bytes: int) -> int:
    return 17 if n_bytes <= CRC17_MAX_DATA_BYTES else 21


def fd_crc_bits(value: int, n_bits: int, width: int, init: int | None = None) -> int:
    """CRC-17 or CRC-21 of the ``n_bits`` MSB-first bits of ``value``, bit by bit.

    The register starts as a 1 followed by zeros (ISO 11898-1:2015 §10.4.2.6) unless ``init`` says
    otherwise (the CRC catalogues' check values use 0).
    """
    poly = CRC17_POLY if width == 17 else CRC21_POLY
    top, mask = width - 1, (1 << width) - 1
    crc = (1 << top) if init is None else init
    for i in range(n_bits - 1, -1, -1):
        crc_next = ((value >> i) & 1) ^ ((crc >> top) & 1)
        crc = (crc << 1) & mask
        if crc_next:
            crc ^= poly
    return crc


def stuff_count_field(dynamic_stuff_bits: int) -> int:
    """The 4-bit stuff count: Gray code of the count modulo 8, then even parity over it."""
    n = dynamic_stuff_bits % 8
    gray = n ^ (n >> 1)
    return (gray << 1) | (bin(gray).count("1") & 1)


def fd_fixed_stuff_bits(width: int) -> int:
    """One before the stuff count, one after each 4th bit of stuff count + CRC sequence."""
    return 1 + (STUFF_COUNT_BITS + width - 1) // 4


def fd_header_bits(can_id: int, is_extended: bool, brs: bool, esi: bool, dlc: int) -> tuple[int, int, int]:
    """SOF through DLC as (value, bit count, bits from SOF through BRS), MSB first.

    Base format: SOF, ID(11), RRS=0, IDE=0, FDF=1, res=0, BRS, ESI, DLC(4) = 22 bits.
    Extended: SOF, ID base(11), SRR=1, IDE=1, ID ext(18), RRS=0, FDF=1, res=0, BRS, ESI, DLC(4) = 41.
    """
    tail = ((int(brs) << 1 | int(esi)) << 4) | dlc          # BRS, ESI, DLC
    if is_extended:
        base, ext = can_id >> 18, can_id & 0x3FFFF
        value = ((((base << 1 | 1) << 1 | 1) << 18 | ext) << 3 | 0b010) << 6 | tail
        return value, 41, 36
    value = ((can_id << 4) | 0b0010) << 6 | tail           # RRS, IDE, FDF, res
    return value, 22, 17


@dataclass(frozen=True, slots=True)
class FdBitstream:
    """An FD frame's bits on the wire (MSB first: bit 0 is SOF) and where its data phase lies."""

    value: int
    n_bits: int
    data_phase_start: int  # index of the first bit after BRS
    crc_delimiter: int     # index of the CRC delimiter

    def phase_bits(self, brs: bool) -> tuple[int, int]:
        if not brs:
            return self.n_bits, 0
        fast = self.crc_delimiter + 1 - self.data_phase_start
        return self.n_bits - fast, fast


def fd_frame_bitstream(can_id: int, is_extended: bool, brs: bool, esi: bool, data: bytes) -> FdBitstream:
    """The whole FD bitstream, built bit by bit over one integer (slow, simple: the reference)."""
    head, n_head, n_to_brs = fd_header_bits(can_id, is_extended, brs, esi, fd_dlc(len(data)))
    n_region = n_head + 8 * len(data)
    region = head << (8 * len(data)) | int.from_bytes(data, "big")
    out = n_out = last = run = 0
    data_phase_start = 0
    for k in range(n_region):
        bit = (region >> (n_region - 1 - k)) & 1
        if run == 5:                                       # the stuff bit goes in before the next bit
            out, n_out, last, run = out << 1 | (1 - last), n_out + 1, 1 - last, 1
        out, n_out = out << 1 | bit, n_out + 1
        run = run + 1 if (run and bit == last) else 1
        last = bit
        if k + 1 == n_to_brs:
            data_phase_start = n_out
    # a run of five at the end of the data gets no dynamic stuff bit: the fixed one follows
    count = stuff_count_field(n_out - n_region)
    width = fd_crc_width(len(data))
    crc = fd_crc_bits(out << STUFF_COUNT_BITS | count, n_out + STUFF_COUNT_BITS, width)
    field, n_field = count << width | crc, STUFF_COUNT_BITS + width
    out, n_out, last = out << 1 | (1 - last), n_out + 1, 1 - last
    for k in range(n_field):
        bit = (field >> (n_field - 1 - k)) & 1
        out, n_out, last = out << 1 | bit, n_out + 1, bit
        if (k + 1) % 4 == 0 and k + 1 < n_field:
            out, n_out, last = out << 1 | (1 - bit), n_out + 1, 1 - bit
    crc_delimiter = n_out
    n_trailer = 1 + FD_NOMINAL_TAIL_BITS
    out, n_out = (out << n_trailer) | ((1 << n_trailer) - 1), n_out + n_trailer
    return FdBitstream(out, n_out, data_phase_start, crc_delimiter)


# (can_id, is_extended, brs, esi, dlc) -> (stuff FSM state, stuff bits, nominal-rate header bits)
_FD_HEADER_STATES: dict[tuple[int, bool, bool, bool, int], tuple[int, int, int]] = {}


def _fd_header_state(can_id: int, is_extended: bool, brs: bool, esi: bool, dlc: int) -> tuple[int, int, int]:
    """Stuff bits as the classic tables count them (one right after each fifth equal bit); a stuff
    bit after BRS already belongs to the data phase."""
    head, n_head, n_to_brs = fd_header_bits(can_id, is_extended, brs, esi, dlc)
    last = run = inserted = 0
    nominal = n_to_brs
    for k in range(n_head):
        bit = (head >> (n_head - 1 - k)) & 1
        last, run, stuffed = _stuff_bit(last, run, bit)
        inserted += stuffed
        if stuffed and k + 1 < n_to_brs:
            nominal += 1
    return (last << 3) | run, inserted, nominal


@lru_cache(maxsize=4096)
def fd_frame_phase_bits(can_id: int, is_extended: bool, brs: bool, esi: bool, data: bytes) -> tuple[int, int]:
    """(bits at the nominal rate, bits at the data rate) of an FD frame, SOF through intermission.

    The data bytes' stuff bits come from the classic byte tables, continuing from the header's
    cached state; the stuff bit those tables would put right after the last data bit is not sent
    (§10.5). Only the CRC's width, not its value, enters the length: the CRC field has fixed stuff
    bits only. ``fd_frame_bitstream`` is the bit-by-bit reference; the property tests check both.
    """
    n = len(data)
    dlc = fd_dlc(n)
    key = (can_id, is_extended, brs, esi, dlc)
    state_after_header = _FD_HEADER_STATES.get(key)
    if state_after_header is None:
        if len(_FD_HEADER_STATES) >= _HEADER_STATES_MAX:
            _FD_HEADER_STATES.clear()
        state_after_header = _FD_HEADER_STATES[key] = _fd_header_state(can_id, is_extended, brs, esi, dlc)
    state, inserted, nominal = state_after_header
    counts, nexts = _STUFF_COUNT, _STUFF_NEXT
    for byte in data:
        inserted += counts[state][byte]
        state = nexts[state][byte]
    last_bit = data[-1] & 1 if n else dlc & 1
    if state >> 3 != last_bit:
        inserted -= 1  # the tables stuffed after the last bit: that place is the fixed stuff bit's
    width = fd_crc_width(n)
    total = ((41 if is_extended else 22) + 8 * n + inserted + STUFF_COUNT_BITS + width
             + fd_fixed_stuff_bits(width) + 1 + FD_NOMINAL_TAIL_BITS)
    if not brs:
        return total, 0
    nominal += FD_NOMINAL_TAIL_BITS
    return nominal, total - nominal


def fd_worst_case_bit_length(n_bytes: int, is_extended: bool = False) -> int:
    """An upper bound on an FD frame's bits: every stuffable run of the header and data stuffed as
    often as it can be (one stuff bit per 4 bits after the first 5: floor((m - 1) / 4) over the m
    bits from SOF to the end of the data), plus the fixed CRC field and the tail."""
    return sum(fd_worst_case_phase_bits(n_bytes, is_extended, False))


def fd_worst_case_phase_bits(n_bytes: int, is_extended: bool = False, brs: bool = True) -> tuple[int, int]:
    """Upper bounds (bits at the nominal rate, bits at the data rate) that together bound an FD
    frame's duration at any two rates with data rate >= nominal (``fd_worst_case_bit_length``'s
    count, split where ``fd_frame_phase_bits`` splits it): the nominal part as stuffed as it can be
    (stuff bits after the first j bits: at most floor((j - 1) / 4), j = SOF..the bit before BRS; the
    stuff bit after BRS is sent at the data rate), the data part all the rest. Without BRS:
    (all of them, 0)."""
    fd_dlc(n_bytes)
    m = (41 if is_extended else 22) + 8 * n_bytes
    width = fd_crc_width(n_bytes)
    total = m + (m - 1) // 4 + STUFF_COUNT_BITS + width + fd_fixed_stuff_bits(width) + 1 + FD_NOMINAL_TAIL_BITS
    if not brs:
        return total, 0
    to_brs = 36 if is_extended else 17               # SOF through BRS (fd_header_bits)
    nominal = to_brs + (to_brs - 2) // 4 + FD_NOMINAL_TAIL_BITS
    return nominal, total - nominal
