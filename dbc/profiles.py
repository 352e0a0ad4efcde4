"""Named traffic sets: which messages a robot puts on the bus and at which cycle time (ms).

Kept as plain data so a robot description file can carry the same mapping later. ``None`` as the
message map means "every periodic message of the DBC at its GenMsgCycleTime".
"""
from __future__ import annotations

# The one-leg posture bench (paper section 3.1): the left-leg MCU drives the ankle pair and reads
# one foot; the Brain loop, setpoints, joint state and corner forces run at 1 kHz.
POSTURE_LEG = {
    "Sync": 1,
    "LeftLeg_Setpoint0": 1,
    "LeftLeg_JointState0": 1,
    "LeftFoot_Corners": 1,
    "LeftFoot_Wrench": 10,
    "LeftLeg_Status": 100,
    "LeftLeg_Counters": 500,
}

PROFILES: dict[str, dict | None] = {
    "biped15": None,  # the full robot with the Brain loop at 200 Hz: the DBC's own cycle times
    "posture_leg": POSTURE_LEG,
}


def profile(name: str) -> dict | None:
    """The message -> cycle time (ms) map of a named profile (None: the DBC's cycle times)."""
    if name not in PROFILES:
        raise ValueError(f"profile: unknown profile {name!r} (known: {', '.join(PROFILES)})")
    value = PROFILES[name]
    return None if value is None else dict(value)
