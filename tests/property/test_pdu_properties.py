"""Hypothesis properties of the drive-chain physics (issue 3)."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdu_model.actuator import LeadScrewActuatorParams
from pdu_model.lmd18200 import Lmd18200Params, Lmd18200State, bridge_step
from pdu_model.motor import DCMotorParams
from pdu_model.transmission import GearboxParams, LeadScrewParams
from sim.test_stand import TestStandParams, TestStandState, stand_step

SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
M = DCMotorParams()
R, L = M.winding_resistance_ohm, M.winding_inductance_h

pins = st.tuples(st.floats(0.0, 1.0), st.booleans(), st.booleans())
schemes = st.sampled_from(["sign_magnitude", "locked_antiphase"])


@SETTINGS
@given(mu=st.floats(0.08, 0.15), load=st.floats(-400.0, 400.0), theta=st.floats(-0.4, 0.4),
       unpowered=st.sampled_from([(0.0, True, False), (0.0, True, True), (1.0, True, True),
                                  (1.0, False, True), (0.0, False, False)]))
def test_self_locking_screw_never_back_drives_unpowered(mu, load, theta, unpowered):
    act = LeadScrewActuatorParams(screw=LeadScrewParams(nut_friction_coefficient=mu))
    p = TestStandParams(actuator=act)
    state = TestStandState.initial(p, theta_rad=theta)
    for _ in range(200):
        state, out = stand_step(p, state, *unpowered, 25.0, 125e-6, external_torque_nm=load)
    assert state.theta_rad == theta and state.omega_rad_s == 0.0


@SETTINGS
@given(mu=st.floats(0.08, 0.15), load=st.floats(5.0, 400.0), duty=st.floats(0.0, 1.0),
       load_sign=st.sampled_from([1.0, -1.0]))
def test_self_locking_screw_never_moves_the_loads_way_when_the_motor_pushes_against_it(
        mu, load, duty, load_sign):
    act = LeadScrewActuatorParams(screw=LeadScrewParams(nut_friction_coefficient=mu))
    p = TestStandParams(actuator=act, load_mass_kg=0.0)
    state = TestStandState.initial(p)
    motor_dir_high = load_sign < 0  # DIR high drives +, i.e. against a negative load
    for _ in range(400):
        state, _ = stand_step(p, state, duty, motor_dir_high, False, 25.0, 125e-6,
                              external_torque_nm=load_sign * load)
        assert state.theta_rad * load_sign <= 0.0


@SETTINGS
@given(mu=st.one_of(st.just(0.0), st.floats(1e-3, 0.6)), pitch_mm=st.floats(0.5, 6.0), diameter_mm=st.floats(8.0, 30.0),
       starts=st.integers(1, 4), alpha_deg=st.floats(0.0, 30.0), gear_eta=st.floats(0.3, 1.0))
def test_efficiencies_in_the_unit_interval(mu, pitch_mm, diameter_mm, starts, alpha_deg, gear_eta):
    screw = LeadScrewParams(major_diameter_m=diameter_mm / 1e3, pitch_m=pitch_mm / 1e3, starts=starts,
                            thread_half_angle_rad=math.radians(alpha_deg), nut_friction_coefficient=mu)
    if screw.lead_angle_rad + screw.friction_angle_rad >= math.pi / 2:
        return  # no such screw can be driven at all
    if mu > 0:
        assert 0.0 < screw.forward_efficiency < 1.0
        assert screw.back_drive_efficiency < 1.0
        assert (screw.back_drive_efficiency > 0.0) == (not screw.is_self_locking) or \
            abs(screw.back_drive_efficiency) < 1e-12
        # back-driving is the harder way for every screw with a lead angle up to 45 deg (all
        # practical lead screws); beyond 45 deg the inclined plane favours the load (Shigley)
        if screw.lead_angle_rad <= math.pi / 4:
            assert screw.back_drive_efficiency <= screw.forward_efficiency + 1e-12
        else:
            assert screw.back_drive_efficiency >= screw.forward_efficiency - 1e-12
    act = LeadScrewActuatorParams(screw=screw, gearbox=GearboxParams(efficiency=gear_eta))
    if mu > 0 or gear_eta < 1:
        assert 0.0 < act.forward_efficiency < 1.0


@SETTINGS
@given(i0=st.floats(-8.0, 8.0), emf=st.floats(-30.0, 30.0), vs=st.floats(12.0, 40.0),
       p=pins, scheme=schemes, steps=st.integers(1, 20))
def test_sense_is_377ua_per_amp_of_sourcing_current_only(i0, emf, vs, p, scheme, steps):
    duty, dir_high, brake_high = p
    params = Lmd18200Params(pwm_scheme=scheme)
    state = Lmd18200State.at_ambient(params)
    i = i0
    for _ in range(steps):
        state, out = bridge_step(params, state, i, duty, dir_high, brake_high, vs, R, L, emf, 125e-6)
        i = out.current_end_a
    if out.overcurrent_tripped or state.overcurrent_off_remaining_s > 0 or out.outputs_enabled_fraction < 1:
        return
    if scheme == "sign_magnitude":
        if brake_high:  # brake or all-off phases only: nothing flows from V_S through a source
            assert out.sense_current_a == 0.0
            return
        s_on = 1.0 if dir_high else -1.0
        phases = [(duty, s_on), (1 - duty, 0.0)]
    else:
        phases = [(duty, 0.0), (1 - duty, 0.0)] if brake_high else [(duty, 1.0), (1 - duty, -1.0)]
    expected = 377e-6 * sum(f * max(s * out.current_mean_a, 0.0) for f, s in phases)
    assert out.sense_current_a == pytest.approx(expected, rel=1e-9, abs=1e-15)
    assert out.sense_current_a >= 0.0


@SETTINGS
@given(seq=st.lists(st.tuples(pins, st.floats(-45.0, 45.0), st.floats(0.0, 45.0)), min_size=1, max_size=40),
       scheme=schemes, i0=st.floats(-9.0, 9.0))
def test_bridge_never_delivers_more_energy_than_the_supply_gives(seq, scheme, i0):
    params = Lmd18200Params(pwm_scheme=scheme)
    state = Lmd18200State.at_ambient(params)
    i = i0
    supplied = delivered = 0.0
    dt = 125e-6
    for (duty, dir_high, brake_high), emf, vs in seq:
        state, out = bridge_step(params, state, i, duty, dir_high, brake_high, vs, R, L, emf, dt)
        assert out.loss_energy_j >= 0.0
        assert out.load_energy_j <= out.supply_energy_j + 1e-12
        assert out.supply_energy_j - out.load_energy_j == pytest.approx(out.loss_energy_j, abs=1e-12)
        # the motor side: winding heat + EMF work + magnetic energy (+ ripple heat >= 0)
        motor = (R * out.current_squared_mean_a2 * dt + emf * out.current_mean_a * dt
                 + 0.5 * L * (out.current_end_a ** 2 - i ** 2))
        assert out.load_energy_j >= motor - 1e-9 * (1 + abs(motor))
        if duty in (0.0, 1.0):
            assert out.load_energy_j == pytest.approx(motor, rel=1e-7, abs=1e-9)
        supplied += out.supply_energy_j
        delivered += out.load_energy_j
        i = out.current_end_a
        assert abs(i) <= max(abs(i0), params.overcurrent_threshold_a, abs(emf) / R) + 1e-9
    assert delivered <= supplied + 1e-12


@pytest.mark.slow
@settings(max_examples=5, deadline=None)
@given(duty=st.floats(0.85, 1.0), vs=st.floats(20.0, 30.0), big_motor=st.booleans(),
       scheme=st.sampled_from(["sign_magnitude"]))
def test_stalled_motor_at_high_duty_ends_in_thermal_shutdown_never_overcurrent(duty, vs, big_motor, scheme):
    motor = DCMotorParams.re35() if big_motor else DCMotorParams.re25()
    act = LeadScrewActuatorParams(bridge=Lmd18200Params.without_heatsink(pwm_scheme=scheme), motor=motor)
    p = TestStandParams(actuator=act)
    dt = 2.5e-4
    state = TestStandState.initial(p, theta_rad=p.end_stops.upper_rad)
    flag_k = shutdown_k = None
    limit = act.bridge.overcurrent_threshold_a
    for k in range(int(30.0 / dt)):
        state, out = stand_step(p, state, duty, True, False, vs, dt)
        b = out.actuator.bridge
        assert b.peak_current_a <= limit + 1e-9  # overcurrent cycling cuts off at the limit
        if flag_k is None and b.thermal_flag:
            flag_k = k
        if b.thermal_shutdown:
            shutdown_k = k
            break
    assert flag_k is not None and shutdown_k is not None and flag_k < shutdown_k
    for _ in range(8):  # 2 ms later the switches are off and the current has died in the diodes
        state, out = stand_step(p, state, duty, True, False, vs, dt)
    assert out.actuator.motor_current_end_a == 0.0 and out.actuator.thermal_shutdown
