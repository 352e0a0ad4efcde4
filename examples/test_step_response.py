"""A step-response limit: a 3 deg POSITION step of the ankle pitch rises (10-90 %) within 50 ms,
overshoots by less than 10 % and ends within 0.3 deg of the setpoint.

Times come from the frames' own timestamps (the bus's clock: simulated time in lockstep, the
server's or the adapter's otherwise), so the limits hold however late the frames reach the test.
When did the step start on that clock? A configuration READ sent right after the step setpoint is
a fence (the MCU handles frames in order): its response's timestamp is within a frame time of the
moment the MCU took the new setpoint. ``hil_fresh_robot``: the leg must not have fallen earlier.
"""
import pytest

from hil.benchlib.metrics import step_metrics

MCU = "LeftLeg"
JOINT_STATE = f"{MCU}_JointState0"
STEP_DEG = 3.0
RECORD_S = 0.3


@pytest.mark.hil_fresh_robot
def test_ankle_pitch_step_rises_fast_and_settles(hil):
    hil.configure(MCU, "WATCHDOG_MS", 2000.0)      # margin for a loaded host when served
    pitch0 = hil.signal(JOINT_STATE, "AnklePitch_Position")
    roll0 = hil.signal(JOINT_STATE, "AnkleRoll_Position")
    hold = hil.periodic(f"{MCU}_Setpoint0", period_ms=5.0, Mode="POSITION",
                        AnklePitch_Position=pitch0, AnkleRoll_Position=roll0)
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect(f"{MCU}_Status", State="OPERATIONAL", within_ms=1000)
    hil.wait_ms(100)
    start = hil.signal(JOINT_STATE, "AnklePitch_Position")
    target = start + STEP_DEG
    hold.update(AnklePitch_Position=target)
    hil.send(f"{MCU}_Setpoint0", Mode="POSITION", AnklePitch_Position=target, AnkleRoll_Position=roll0)
    fence = hil.config(MCU, "READ", "POSITION_KP")        # a fence, not a deadline
    frames = [fence]
    while frames[-1].bus_timestamp_s < fence.bus_timestamp_s + RECORD_S:
        frames.append(hil.expect(JOINT_STATE, within_ms=1000, after=frames[-1]))
    hold.stop()

    t_s = [f.bus_timestamp_s - fence.bus_timestamp_s for f in frames[1:]]
    m = step_metrics(t_s, [f["AnklePitch_Position"] for f in frames[1:]], initial_deg=start, setpoint_deg=target)
    assert m.rise_time_s is not None and m.rise_time_s < 0.050, m
    assert m.overshoot_percent < 10.0, m
    assert abs(m.steady_state_error_deg) < 0.3, m
    assert str(hil.last(f"{MCU}_Status")["State"]) == "OPERATIONAL"
