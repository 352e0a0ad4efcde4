"""Traffic profiles, read from the DBC: which periodic messages a robot sends, at which cycle time.

A profile ``P`` is the message attribute ``GenMsgCycleTime_P`` (``dbc/build_robot_dbc.py`` writes
one per profile, ``BA_DEF_ BO_ "GenMsgCycleTime_P" INT``); a message without it (or with 0) is not
sent in that profile. The standard ``GenMsgCycleTime`` (what ``cantools dump`` shows) is the
default profile's: the full robot.
"""
from __future__ import annotations

from dbc.codec import robot

PROFILE_ATTRIBUTE_PREFIX = "GenMsgCycleTime_"


def _db(db):
    return robot().db if db is None else db


def profile_names(db=None) -> tuple[str, ...]:
    """The profiles the DBC defines (``robot.dbc`` by default), in definition order."""
    db = _db(db)
    definitions = db.dbc.attribute_definitions if db.dbc is not None else {}
    return tuple(name[len(PROFILE_ATTRIBUTE_PREFIX):] for name in definitions
                 if name.startswith(PROFILE_ATTRIBUTE_PREFIX))


def profile(name: str, db=None) -> dict[str, int]:
    """Message -> cycle time (ms) of the named profile; ValueError naming the known ones."""
    db = _db(db)
    known = profile_names(db)
    if name not in known:
        raise ValueError(f"profile: unknown profile {name!r} (known: {', '.join(known)})")
    attribute = PROFILE_ATTRIBUTE_PREFIX + name
    out = {}
    for msg in db.messages:
        attrs = msg.dbc.attributes if msg.dbc is not None else {}
        if attribute in attrs and attrs[attribute].value:
            out[msg.name] = attrs[attribute].value
    return out
