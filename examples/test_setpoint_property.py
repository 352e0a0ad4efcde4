"""A hypothesis property over setpoints: any POSITION setpoint the DBC can carry is taken as it is
inside the joint's soft limits, clamped and flagged (Status Event_SetpointClamped) outside them,
and never faults the MCU.

The property runs inside the test (``@given`` on an inner function) so that every example talks to
the same robot; each example drives the pair for one frame time only (the setpoint, then Mode OFF).

Which Status reports an example's event? Event flags go out in the first Status built after the
setpoint arrived. A configuration READ sent after the setpoint is a fence (the MCU handles frames
in order): the first Status received after its response was built after the setpoint, and the
last one of the previous example was built before it. So the event is in the Status frames
received between those two, however late the frames travel (a served robot on a loaded host).
"""
from hypothesis import example, given, settings, strategies as st

MCU = "LeftLeg"
SETPOINT = "LeftLeg_Setpoint0"
SCALE_DEG = 0.01                    # the Position signals' DBC scaling (int16 x 0.01 deg)
RAW = st.integers(-18000, 18000)    # the DBC range, +/- 180 deg
STATUS_CYCLE_MS = 100.0


def test_position_setpoints_are_clamped_to_the_soft_limits_and_flagged(hil):
    limits = {ch: (hil.read_config(MCU, "POSITION_MIN_DEG", channel=ch),
                   hil.read_config(MCU, "POSITION_MAX_DEG", channel=ch)) for ch in (0, 1)}
    hil.configure(MCU, "WATCHDOG_MS", 2000.0)     # margin for a loaded host when served
    feed = hil.periodic("Sync", period_ms=5.0, Counter=1)
    hil.send("Nmt", Command="START", NodeId="ALL")
    previous = {"status": hil.expect(f"{MCU}_Status", State="OPERATIONAL", within_ms=1000)}

    @settings(max_examples=8, deadline=None, derandomize=True, database=None)
    @given(pitch_raw=RAW, roll_raw=RAW)
    @example(pitch_raw=3000, roll_raw=-3000)      # on the limits: not clamped
    @example(pitch_raw=3001, roll_raw=0)          # just outside: clamped
    def prop(pitch_raw, roll_raw):
        pitch, roll = pitch_raw * SCALE_DEG, roll_raw * SCALE_DEG
        outside = not (limits[0][0] <= pitch <= limits[0][1] and limits[1][0] <= roll <= limits[1][1])
        hil.send(SETPOINT, Mode="POSITION", AnklePitch_Position=pitch, AnkleRoll_Position=roll)
        hil.send(SETPOINT, Mode="OFF")
        fence = hil.config(MCU, "READ", "POSITION_KP")
        status = hil.expect(f"{MCU}_Status", within_ms=STATUS_CYCLE_MS + 1000, after=fence)
        statuses = hil.between(f"{MCU}_Status", previous["status"], status)
        previous["status"] = status
        assert all(str(s["State"]) == "OPERATIONAL" for s in statuses), status.describe()
        flagged = any(str(s["Event_SetpointClamped"]) == "ACTIVE" for s in statuses)
        assert flagged == outside, f"pitch {pitch:.2f}, roll {roll:.2f}, limits {limits}"

    prop()
    feed.stop()
