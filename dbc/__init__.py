"""The robot's CAN protocol: ``robot.dbc`` and the pure helpers around it.

- ``load(path=None, strict=True)`` -> ``cantools.database.can.Database`` (``robot.dbc`` by default);
  a file that does not load raises ``ValueError`` with one line naming the file (and the line when
  the parser reports one).
- ``profile_names(db=None)`` / ``profile(name, db=None)``: the DBC's traffic profiles (message ->
  cycle time in ms, the ``GenMsgCycleTime_<profile>`` attributes).
- ``dbc.codec``: every message's layout compiled into fast pack/unpack functions.

Pure: cantools only; no python-can, no clock.
"""
from __future__ import annotations

from dbc.loader import DEFAULT_DBC_PATH, load
from dbc.profiles import profile, profile_names

__all__ = [
    "DEFAULT_DBC_PATH", "load", "profile", "profile_names",
]
