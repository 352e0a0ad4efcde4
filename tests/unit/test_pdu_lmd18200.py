"""LMD18200 bridge: truth table, PWM schemes, sense, diodes, protections, thermal (SNVS091)."""

import math

import pytest

from pdu_model.lmd18200 import (TRUTH_TABLE, BridgeMode, Lmd18200Params, Lmd18200State,
                                PwmScheme, bridge_mode, bridge_step, duty_from_counts, pwm_phases)
from pdu_model.motor import DCMotorParams

M = DCMotorParams()
R, L = M.winding_resistance_ohm, M.winding_inductance_h
DT = 125e-6


def run(params, steps, duty, dir_high, brake_high, vs=25.0, emf=0.0, i=0.0, state=None, dt=DT):
    state = state or Lmd18200State.at_ambient(params)
    outs = []
    for _ in range(steps):
        state, out = bridge_step(params, state, i, duty, dir_high, brake_high, vs, R, L, emf, dt)
        i = out.current_end_a
        outs.append(out)
    return state, outs


@pytest.mark.parametrize("pins,mode", [
    ((1, 1, 0), BridgeMode.SOURCE1_SINK2), ((1, 0, 0), BridgeMode.SINK1_SOURCE2),
    ((0, 1, 0), BridgeMode.BRAKE_SOURCES), ((0, 0, 0), BridgeMode.BRAKE_SOURCES),
    ((1, 1, 1), BridgeMode.BRAKE_SOURCES), ((1, 0, 1), BridgeMode.BRAKE_SINKS),
    ((0, 1, 1), BridgeMode.ALL_OFF), ((0, 0, 1), BridgeMode.ALL_OFF)])
def test_truth_table_every_row(pins, mode):
    assert TRUTH_TABLE[pins] is mode
    assert bridge_mode(*(bool(p) for p in pins)) is mode


def test_truth_table_covers_all_eight_pin_combinations():
    assert len(TRUTH_TABLE) == 8


@pytest.mark.parametrize("pins,expected_a", [
    ((True, False), 25.0 / (R + 0.66)),  # forward drive
    ((False, False), -25.0 / (R + 0.66)),  # reverse drive
])
def test_full_duty_drive_reaches_ohmic_current_and_senses_it(pins, expected_a):
    p = Lmd18200Params()
    _, outs = run(p, 200, 1.0, pins[0], pins[1])
    assert outs[-1].current_end_a == pytest.approx(expected_a, rel=1e-9)
    assert outs[-1].sense_current_a == pytest.approx(377e-6 * abs(expected_a), rel=1e-9)


@pytest.mark.parametrize("dir_high,brake_high", [(True, False), (False, False), (True, True), (False, True)])
def test_brake_decays_with_time_constant_through_two_switches_unsensed(dir_high, brake_high):
    p = Lmd18200Params()
    if brake_high and not dir_high:  # (H, L, H) brakes through the sinks
        duty = 1.0
    elif brake_high:  # (H, H, H) brakes through the sources
        duty = 1.0
    else:  # (L, X, L)
        duty = 0.0
    _, outs = run(p, 1, duty, dir_high, brake_high, i=4.0)
    tau = L / (R + 0.66)
    assert outs[0].current_end_a == pytest.approx(4.0 * math.exp(-DT / tau), rel=1e-12)
    assert outs[0].sense_current_a == 0.0
    assert outs[0].supply_energy_j == pytest.approx(0.013 * 25.0 * DT)  # quiescent only


def test_all_off_current_stops_in_finite_time_through_clamp_diodes_into_supply():
    p = Lmd18200Params()
    clamp = 25.0 + 2 * 1.2
    t_zero = (L / R) * math.log(1 + 4.0 * R / clamp)  # hand solution of L di/dt = -clamp - R i
    assert t_zero < DT
    _, outs = run(p, 1, 0.0, True, True, i=4.0)
    out = outs[0]
    assert out.current_end_a == 0.0
    charge = out.current_mean_a * DT
    assert charge == pytest.approx((L / R) * (4.0 - clamp / R * math.log(1 + 4.0 * R / clamp)), rel=1e-9)
    assert out.supply_energy_j == pytest.approx(-25.0 * charge + 0.013 * 25.0 * DT)  # returned
    assert out.sense_current_a == 0.0


def test_all_off_back_emf_above_supply_regenerates_through_diodes():
    p = Lmd18200Params()
    _, outs = run(p, 50, 0.0, True, True, emf=40.0)
    assert outs[-1].current_end_a == pytest.approx(-(40.0 - 27.4) / R, rel=1e-6)
    _, outs = run(p, 5, 0.0, True, True, emf=20.0)
    assert outs[-1].current_end_a == 0.0


def test_sign_magnitude_averages_to_duty_times_supply():
    p = Lmd18200Params()
    _, outs = run(p, 200, 0.3, True, False)
    i = 0.3 * 25.0 / (R + 0.66)
    assert outs[-1].current_mean_a == pytest.approx(i, rel=1e-9)
    assert outs[-1].sense_current_a == pytest.approx(377e-6 * 0.3 * i, rel=1e-9)  # drive phase only


def test_locked_antiphase_half_duty_is_zero_drive_and_senses_both_halves():
    p = Lmd18200Params(pwm_scheme=PwmScheme.LOCKED_ANTIPHASE)
    _, outs = run(p, 200, 0.5, True, False)
    assert outs[-1].current_mean_a == pytest.approx(0.0, abs=1e-12)
    _, outs = run(p, 200, 0.8, True, False)
    i = (2 * 0.8 - 1) * 25.0 / (R + 0.66)
    assert outs[-1].current_mean_a == pytest.approx(i, rel=1e-9)
    # +phase sources i; -phase regenerates (reverse through a source): not sensed
    assert outs[-1].sense_current_a == pytest.approx(377e-6 * 0.8 * i, rel=1e-9)


def test_locked_antiphase_ripple_heats_more_than_sign_magnitude_at_zero_drive():
    sm, lap = Lmd18200Params(), Lmd18200Params(pwm_scheme="locked_antiphase")
    _, o_sm = run(sm, 1, 0.0, True, False)
    _, o_lap = run(lap, 1, 0.5, True, False)
    pp = 2 * 25.0 * 0.25 / (sm.pwm_frequency_hz * L)  # ripple peak-to-peak, LAP at 50 %
    assert o_lap[0].loss_energy_j - o_sm[0].loss_energy_j == pytest.approx(0.66 * pp * pp / 12 * DT, rel=1e-9)


def test_brake_high_with_pwm_alternates_brake_and_all_off_edge_by_edge():
    # (H,H,H) brakes through the sources, (L,H,H) turns all off: the diodes block any reversal
    p = Lmd18200Params()
    _, outs = run(p, 8, 0.2, True, True, i=4.0)
    assert all(o.current_end_a >= 0.0 for o in outs)
    assert outs[-1].current_end_a == 0.0
    assert outs[0].supply_energy_j < 0.0  # diode phases return energy to the supply
    assert all(o.sense_current_a == 0.0 for o in outs)
    # faster than a pure brake (the diode phases add V_S + 2 V_D against the current)
    _, brake = run(p, 1, 0.0, True, False, i=4.0)
    assert outs[0].current_end_a < brake[0].current_end_a


def test_undervoltage_lockout_with_hysteresis():
    p = Lmd18200Params()
    state, outs = run(p, 5, 1.0, True, False, vs=8.5)
    assert outs[-1].undervoltage_lockout and outs[-1].current_end_a == 0.0
    state, outs = run(p, 5, 1.0, True, False, vs=10.0, state=state)
    assert outs[-1].undervoltage_lockout  # still below the 11 V release
    state, outs = run(p, 5, 1.0, True, False, vs=11.5, state=state)
    assert not outs[-1].undervoltage_lockout and outs[-1].current_end_a > 0.0
    state, outs = run(p, 5, 1.0, True, False, vs=10.0, state=state)
    assert not outs[-1].undervoltage_lockout  # above the 9 V lockout


def test_thermal_flag_shutdown_and_release_with_hysteresis():
    p = Lmd18200Params()
    hot = Lmd18200State(junction_temperature_c=171.0, case_temperature_c=160.0)
    state, outs = run(p, 1, 1.0, True, False, state=hot)
    assert outs[0].thermal_flag and outs[0].thermal_shutdown
    assert state.thermal_shutdown
    state, outs = run(p, 1, 1.0, True, False, state=state)
    assert outs[0].current_end_a == 0.0 and outs[0].outputs_enabled_fraction == 0.0
    cool = Lmd18200State(junction_temperature_c=150.0, case_temperature_c=150.0, thermal_shutdown=True)
    state, outs = run(p, 1, 0.0, True, False, state=cool)
    assert state.thermal_shutdown  # 150 C > 145 C release
    cooler = Lmd18200State(junction_temperature_c=140.0, case_temperature_c=140.0, thermal_shutdown=True)
    state, outs = run(p, 1, 0.0, True, False, state=cooler)
    assert not state.thermal_shutdown and not outs[0].thermal_flag


def test_thermal_steady_state_is_power_times_theta_ja():
    p = Lmd18200Params()
    i = 2.0  # choose the duty so the mean current is 2 A
    duty = i * (R + 0.66) / 25.0
    state, outs = run(p, 200, duty, True, False)
    heat_w = outs[-1].loss_energy_j / DT
    ripple_pp = 25.0 * duty * (1 - duty) / (p.pwm_frequency_hz * L)
    assert heat_w == pytest.approx(0.66 * (i * i + ripple_pp ** 2 / 12) + 0.013 * 25, rel=1e-6)
    big = 2000.0  # long steps: backward Euler reaches the steady state
    state, outs = run(p, 50, duty, True, False, i=i, state=state, dt=big)
    assert state.junction_temperature_c == pytest.approx(25.0 + heat_w * 9.0, rel=1e-6)


def test_overcurrent_cycles_and_never_exceeds_the_limit():
    p = Lmd18200Params()
    re35 = DCMotorParams.re35()
    state = Lmd18200State.at_ambient(p)
    i, peak, trips = 0.0, 0.0, 0
    for _ in range(80):  # 10 ms stalled RE35 at 25 V would want 13.4 A
        state, out = bridge_step(p, state, i, 1.0, True, False, 25.0, re35.winding_resistance_ohm,
                                 re35.winding_inductance_h, 0.0, DT)
        i = out.current_end_a
        peak = max(peak, out.peak_current_a)
        trips += out.overcurrent_tripped
    assert peak <= 10.0 + 1e-9
    assert trips >= 10 and state.overcurrent_trip_count == trips
    assert 0.0 < out.current_mean_a < 10.0


def test_ratings_are_the_papers_75_and_150_watts():
    p = Lmd18200Params()
    assert p.continuous_power_w == 75.0 and p.peak_power_w == 150.0
    assert p.bridge_resistance_ohm == pytest.approx(0.66)


def test_pwm_phases_and_counts():
    assert pwm_phases("sign_magnitude", 0.25, True, False) == (
        (0.25, BridgeMode.SOURCE1_SINK2), (0.75, BridgeMode.BRAKE_SOURCES))
    assert pwm_phases("locked_antiphase", 1.0, False, False) == ((1.0, BridgeMode.SOURCE1_SINK2),)
    assert duty_from_counts(512, 1023) == pytest.approx(512 / 1023)
    assert duty_from_counts(2000, 1023) == 1.0


def test_bad_inputs_raise_naming_the_argument():
    p = Lmd18200Params()
    s = Lmd18200State()
    with pytest.raises(ValueError, match="pwm_duty"):
        bridge_step(p, s, 0.0, 1.5, True, False, 25.0, R, L, 0.0, DT)
    with pytest.raises(ValueError, match="dt_s"):
        bridge_step(p, s, 0.0, 0.5, True, False, 25.0, R, L, 0.0, 0.0)
    with pytest.raises(ValueError, match="supply_v"):
        bridge_step(p, s, 0.0, 0.5, True, False, -1.0, R, L, 0.0, DT)
    with pytest.raises(ValueError, match="pwm_scheme"):
        Lmd18200Params(pwm_scheme="trapezoid")
