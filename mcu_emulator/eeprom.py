"""The emulated EEPROM: a small binary image in a file, written atomically.

Image: magic ``b"HILE"``, u16 version, u16 channel count, u16 parameters per channel, then
float32 values (channel-major, in ``CHANNEL_FIELDS`` order), float32 watchdog_ms, then a CRC-32
(zlib) of everything before it. A missing file means a blank EEPROM; a wrong magic, length,
version, channel count or CRC means a corrupt one. Writes go to ``<file>.tmp`` and are moved in
place with ``os.replace`` so a crash mid-write leaves the old image.
"""
from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

from mcu_emulator.config import CHANNEL_FIELDS

MAGIC = b"HILE"
VERSION = 1
_HEADER = struct.Struct("<4sHHH")


def encode_image(channel_values: list[dict[str, float]], watchdog_ms: float) -> bytes:
    n = len(channel_values)
    body = bytearray(_HEADER.pack(MAGIC, VERSION, n, len(CHANNEL_FIELDS)))
    for values in channel_values:
        body += struct.pack(f"<{len(CHANNEL_FIELDS)}f", *(values[f] for f in CHANNEL_FIELDS))
    body += struct.pack("<f", watchdog_ms)
    return bytes(body) + struct.pack("<I", zlib.crc32(body))


def decode_image(image: bytes, n_channels: int) -> tuple[list[dict[str, float]], float] | None:
    """The stored values, or None when the image is not a valid one for ``n_channels``."""
    k = len(CHANNEL_FIELDS)
    expected = _HEADER.size + 4 * (k * n_channels + 1) + 4
    if len(image) != expected:
        return None
    body, crc = image[:-4], struct.unpack("<I", image[-4:])[0]
    if zlib.crc32(body) != crc:
        return None
    magic, version, n, per = _HEADER.unpack_from(body)
    if magic != MAGIC or version != VERSION or n != n_channels or per != k:
        return None
    floats = struct.unpack_from(f"<{k * n_channels + 1}f", body, _HEADER.size)
    channels = [dict(zip(CHANNEL_FIELDS, floats[c * k:(c + 1) * k])) for c in range(n_channels)]
    return channels, floats[-1]


def read_file(path: Path) -> bytes | None:
    """The image bytes, or None when the file does not exist (a blank EEPROM). Raises OSError."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        return None


def write_file_atomic(path: Path, image: bytes) -> None:
    """Write ``image`` to ``path`` atomically (temp file, fsync, os.replace). Raises OSError."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(image)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
