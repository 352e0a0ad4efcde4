"""The joint test stand (sim/test_stand.py): holding, driving into a stop, spring, thermal stall."""

import math

import pytest

from pdu_model.actuator import LeadScrewActuatorParams
from pdu_model.linkage import EndStopParams
from pdu_model.lmd18200 import Lmd18200Params
from pdu_model.transmission import LeadScrewParams
from sim.test_stand import TestStand, TestStandParams, stand_step, TestStandState

DT = 125e-6


def test_self_locking_stand_holds_the_gravity_load_exactly():
    stand = TestStand(TestStandParams(), theta_rad=0.2)
    for _ in range(2000):
        out = stand.step(0.0, True, False, 25.0, DT)  # sign-magnitude duty 0: brake
    assert out.theta_rad == 0.2 and out.omega_rad_s == 0.0 and out.stuck
    assert out.actuator_torque_nm == pytest.approx(-out.gravity_torque_nm)


def test_full_drive_runs_into_the_end_stop_and_stalls():
    p = TestStandParams()
    stand = TestStand(p)
    for _ in range(int(0.6 / DT)):
        out = stand.step(1.0, True, False, 25.0, DT)
    assert out.theta_rad > p.end_stops.upper_rad  # pressing into the rubber stop
    assert out.theta_rad - p.end_stops.upper_rad < math.radians(1.5)
    assert abs(out.omega_rad_s) < 1e-3
    assert out.actuator.motor_current_a == pytest.approx(25.0 / (2.32 + 0.66), rel=1e-3)  # stalled
    assert out.end_stop_torque_nm < -10.0


def test_top_speed_matches_the_no_load_speed_less_the_load():
    p = TestStandParams(load_mass_kg=0.0)
    stand = TestStand(p, theta_rad=-0.4)
    for _ in range(int(0.15 / DT)):
        out = stand.step(1.0, True, False, 25.0, DT)
    no_load = p.actuator.no_load_joint_speed_rad_s(25.0, out.theta_rad)
    assert 0.8 * no_load < out.omega_rad_s < no_load


def test_back_drivable_screw_with_spring_settles_inside_the_friction_band():
    act = LeadScrewActuatorParams(screw=LeadScrewParams(nut_friction_coefficient=0.02))
    p = TestStandParams(actuator=act, load_mass_kg=0.0, spring_stiffness_nm_per_rad=50.0,
                        spring_rest_angle_rad=0.0)
    stand = TestStand(p, theta_rad=0.3)
    for _ in range(int(5.0 / 5e-4)):
        out = stand.step(0.0, True, True, 25.0, 5e-4)  # all switches off: the motor floats
    assert out.stuck
    assert abs(out.theta_rad) < 0.3  # the spring back-drove the screw
    band = act.slide_friction.static_force_n * act.linkage.jacobian_m_per_rad(out.theta_rad)
    assert abs(p.spring_torque_nm(out.theta_rad)) <= band + 1e-9


def test_stalled_motor_with_the_default_heatsink_ends_in_thermal_shutdown():
    # the RL and thermal steps are exact/stable at any step: 1 ms steps for a 60 s stall
    p = TestStandParams()
    state = TestStandState.initial(p, theta_rad=p.end_stops.upper_rad)
    flag_t = shutdown_t = None
    for k in range(60_000):
        state, out = stand_step(p, state, 1.0, True, False, 25.0, 1e-3)
        if flag_t is None and out.actuator.thermal_flag:
            flag_t = k * 1e-3
        if out.actuator.thermal_shutdown:
            shutdown_t = k * 1e-3
            break
    assert flag_t is not None and shutdown_t is not None and flag_t < shutdown_t
    assert 5.0 < shutdown_t < 60.0
    assert out.actuator.junction_temperature_c >= 170.0
    state, out = stand_step(p, state, 1.0, True, False, 25.0, 1e-3)
    assert out.actuator.motor_current_end_a == 0.0  # switches off, current stopped in the diodes


def test_bad_stand_params_raise():
    with pytest.raises(ValueError, match="load_mass_kg"):
        TestStandParams(load_mass_kg=-1.0)
    with pytest.raises(ValueError, match="end_stops"):
        TestStandParams(end_stops=EndStopParams(lower_rad=-3.0, upper_rad=0.5))
    assert Lmd18200Params().thermal_release_c == 145.0
