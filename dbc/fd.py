"""CAN FD data lengths: the one table both the database builder and the timed bus use."""
from __future__ import annotations

# The data length of each DLC code (ISO 11898-1:2015 Table 5): 0..8, then 12..64 bytes.
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def fd_length(n_bytes: int) -> int:
    """The shortest CAN FD data length that holds ``n_bytes``; ValueError beyond 64."""
    for n in FD_LENGTHS:
        if n >= n_bytes:
            return n
    raise ValueError(f"{n_bytes} bytes do not fit a CAN FD frame (64 at most)")
