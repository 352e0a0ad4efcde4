"""A step-response limit: a 3 deg POSITION step of the ankle pitch rises (10-90 %) within 50 ms,
overshoots by less than 10 % and ends within 0.3 deg of the setpoint.

Times come from the JointState frames' own timestamps (the bus's clock: simulated time in
lockstep, the server's or the adapter's otherwise), so the limits hold on a loaded host too.
``hil_fresh_robot``: the leg must not have fallen in an earlier test.
"""
import pytest

from hil.benchlib.metrics import step_metrics

MCU = "LeftLeg"
STEP_DEG = 3.0
RECORD_MS = 300.0


@pytest.mark.hil_fresh_robot
def test_ankle_pitch_step_rises_fast_and_settles(hil):
    hil.configure(MCU, "WATCHDOG_MS", 2000.0)     # margin for a loaded host when served
    pitch0 = hil.signal(f"{MCU}_JointState0", "AnklePitch_Position")
    roll0 = hil.signal(f"{MCU}_JointState0", "AnkleRoll_Position")
    hold = hil.periodic(f"{MCU}_Setpoint0", period_ms=5.0, Mode="POSITION",
                        AnklePitch_Position=pitch0, AnkleRoll_Position=roll0)
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect(f"{MCU}_Status", State="OPERATIONAL", within_ms=5)
    hil.wait_ms(100)
    start = hil.signal(f"{MCU}_JointState0", "AnklePitch_Position")
    hold.update(AnklePitch_Position=start + STEP_DEG)
    frames = hil.collect(f"{MCU}_JointState0", for_ms=RECORD_MS)
    hold.stop()

    t0 = frames[0].bus_timestamp_s
    m = step_metrics([f.bus_timestamp_s - t0 for f in frames], [f["AnklePitch_Position"] for f in frames],
                     initial_deg=start, setpoint_deg=start + STEP_DEG)
    assert m.rise_time_s is not None and m.rise_time_s < 0.050, m
    assert m.overshoot_percent < 10.0, m
    assert abs(m.steady_state_error_deg) < 0.3, m
    assert str(hil.last(f"{MCU}_Status")["State"]) == "OPERATIONAL"
