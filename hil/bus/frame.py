"""A CAN 2.0 frame and its bitstream length (ISO 11898-1 / Bosch CAN 2.0 part A and B).

The frame duration on the wire is counted from the real bitstream:
SOF, arbitration and control fields, data, CRC-15 (polynomial 0x4599 over SOF..data), with the
actual stuff bits (after five equal bits a complementary one, from SOF through the CRC sequence,
stuff bits counting toward the next run), then CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF
and 3-bit intermission. Unstuffed that is 47 + 8n bits (standard) and 67 + 8n (extended).

The hot path works on Python ints: the CRC runs bit by bit over the few header bits that are not
byte-aligned, then byte-wise through a table; stuff bits are counted byte-wise through a
finite-state table (state = last bit, run length). ``tests/unit/test_bus_frame.py`` checks both
against a brute-force bit-list builder.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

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


@dataclass(frozen=True, slots=True)
class Frame:
    """One classic CAN frame as the bus sees it."""

    can_id: int
    data: bytes = b""
    is_extended: bool = False
    is_remote: bool = False
    dlc: int | None = None  # remote frames carry a DLC without data; defaults to len(data)

    def __post_init__(self):
        limit = EXTENDED_ID_MAX if self.is_extended else STANDARD_ID_MAX
        if not 0 <= self.can_id <= limit:
            kind = "extended" if self.is_extended else "standard"
            raise ValueError(f"can_id 0x{self.can_id:X} out of range for a {kind} frame")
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
        against SRR/IDE recessive); a data frame beats a remote frame with the same ID.
        """
        if self.is_extended:
            base, ext = self.can_id >> 18, self.can_id & 0x3FFFF
            return (base << 21) | (1 << 20) | (1 << 19) | (ext << 1) | int(self.is_remote)
        return (self.can_id << 21) | (int(self.is_remote) << 20)

    def bit_length(self) -> int:
        return frame_bit_length(self.can_id, self.is_extended, self.is_remote, self.length,
                                b"" if self.is_remote else self.data)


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
                if run and bit == last:
                    run += 1
                else:
                    last, run = bit, 1
                if run == 5:
                    inserted += 1
                    last, run = 1 - bit, 1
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
        if run and bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == 5:
            inserted += 1
            last, run = 1 - bit, 1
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
                if run and bit == last:
                    run += 1
                else:
                    last, run = bit, 1
                if run == 5:
                    inserted += 1
                    last, run = 1 - bit, 1
            table[state][chunk] = inserted
    return table


_STUFF_COUNT7 = _stuff_table_partial(7)
# (can_id, is_extended, is_remote, dlc) -> (CRC register, stuff FSM state, stuff bits so far) after
# the header (SOF..DLC). Both the CRC and the stuff counter are bit-serial machines, so a frame can
# continue from its header's state byte by byte through the data and the CRC field.
_HEADER_STATES: dict[tuple[int, bool, bool, int], tuple[int, int, int]] = {}
_HEADER_STATES_MAX = 1 << 16


def _header_state(can_id: int, is_extended: bool, is_remote: bool, dlc: int) -> tuple[int, int, int]:
    head, n_head = header_bits(can_id, is_extended, is_remote, dlc)
    crc = crc15_bits(head, n_head)
    last = run = inserted = 0
    for i in range(n_head - 1, -1, -1):
        bit = (head >> i) & 1
        if run and bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == 5:
            inserted += 1
            last, run = 1 - bit, 1
    return crc, (last << 3) | run, inserted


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
