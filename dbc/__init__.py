"""The robot's CAN protocol: ``robot.dbc`` and the pure helpers around it.

- ``load(path=None, strict=True)`` -> ``cantools.database.can.Database`` (``robot.dbc`` by default);
  a file that does not load raises ``ValueError`` with one line naming the file (and the line when
  the parser reports one).
- ``worst_case_frame_bits(n_bytes, extended=False)``: Davis et al. 2007 worst-case frame length.
- ``bus_load(db, bitrate=..., cycle_times_ms=None, only=None, data_bitrate=None)``: each periodic
  message's share and worst-case latency (CAN FD messages with their data phase at ``data_bitrate``).
- ``profile_names(db=None)`` / ``profile(name, db=None)``: the DBC's traffic profiles (message ->
  cycle time in ms, the ``GenMsgCycleTime_<profile>`` attributes).
- ``dbc.codec``: every message's layout compiled into fast pack/unpack functions.

Pure: cantools only; no python-can, no clock.
"""
from __future__ import annotations

from dbc.loader import DEFAULT_DBC_PATH, load
from dbc.busload import BusLoad, MessageLoad, bus_load, unstuffed_frame_bits, worst_case_frame_bits
from dbc.profiles import profile, profile_names

__all__ = [
    "DEFAULT_DBC_PATH", "load", "BusLoad", "MessageLoad", "bus_load", "unstuffed_frame_bits",
    "worst_case_frame_bits", "profile", "profile_names",
]
