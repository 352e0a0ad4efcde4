"""Composed lead-screw actuator: friction interval, stick spring, reflected inertia, bank = scalar."""

import math

import numpy as np
import pytest

from pdu_model.actuator import (ActuatorState, LeadScrewActuator, LeadScrewActuatorParams,
                                actuator_step, hold_force_n, rigid_joint_step)
from pdu_model.bank import ActuatorBank
from pdu_model.lmd18200 import Lmd18200Params
from pdu_model.motor import DCMotorParams
from pdu_model.transmission import LeadScrewParams, SlideFrictionParams

NO_SLIDE = SlideFrictionParams(coulomb_force_n=0.0, static_force_n=0.0, viscous_n_s_per_m=0.0)


def test_hold_set_of_a_back_drivable_screw_is_the_efficiency_cone():
    free = LeadScrewActuatorParams(screw=LeadScrewParams(nut_friction_coefficient=0.02))
    eta_f, eta_b = free.forward_efficiency, free.back_drive_efficiency
    assert 0 < eta_b < eta_f < 1
    assert hold_force_n(free, 100.0, 60.0, 0.0) == (pytest.approx(eta_f * 100.0), False)  # motor wins
    assert hold_force_n(free, 100.0, 200.0, 0.0) == (pytest.approx(100.0 / eta_b), False)  # load wins
    assert hold_force_n(free, 100.0, 100.0, 0.0) == (100.0, True)
    assert hold_force_n(free, 0.0, 5.0, 2.0) == (2.0, False)  # only slide friction holds it
    assert hold_force_n(free, 0.0, 1.5, 2.0) == (1.5, True)


def test_hold_set_of_a_self_locking_screw():
    lock = LeadScrewActuatorParams()
    eta_f, eta_b = lock.forward_efficiency, lock.back_drive_efficiency
    assert eta_b < 0
    for load in (-1e6, -5.0, 0.0, 3.0, 1e6):  # unpowered: holds anything
        assert hold_force_n(lock, 0.0, load, 0.0) == (load, True)
    # motor pushes +100 N: moves + unless the load needs more than eta_f F_m to hold ...
    assert hold_force_n(lock, 100.0, 10.0, 0.0) == (pytest.approx(eta_f * 100.0), False)
    assert hold_force_n(lock, 100.0, 50.0, 0.0) == (50.0, True)
    # ... or the load pulls + so hard that the thread locks (|F| >= |F_m / eta_b|)
    assert hold_force_n(lock, 100.0, -10.0, 0.0) == (pytest.approx(eta_f * 100.0), False)
    assert hold_force_n(lock, 100.0, 100.0 / eta_b - 1.0, 0.0) == (pytest.approx(100.0 / eta_b - 1.0), True)
    # mirror image
    assert hold_force_n(lock, -100.0, 10.0, 0.0) == (pytest.approx(-eta_f * 100.0), False)
    assert hold_force_n(lock, -100.0, -50.0, 0.0) == (-50.0, True)


def test_reflected_inertia_and_ratio():
    p = LeadScrewActuatorParams()
    g = 4.4 * 2 * math.pi / 0.002
    m_r = (1.03e-6 + 0.05e-6) * g * g + 5e-7 * (2 * math.pi / 0.002) ** 2
    assert p.motor_side_mass_kg == pytest.approx(m_r)
    m_eq = m_r + 0.05
    assert p.screw_equivalent_mass_kg == pytest.approx(m_eq)
    j = p.linkage.jacobian_m_per_rad(0.2)
    assert p.reflected_inertia_kgm2(0.2) == pytest.approx(m_eq * j * j)
    assert p.motor_per_joint_ratio(0.2) == pytest.approx(g * j)
    assert LeadScrewActuator(p).reflected_inertia_kgm2(0.2) == p.reflected_inertia_kgm2(0.2)


def test_stalled_forward_drive_gives_forward_efficiency_torque():
    p = LeadScrewActuatorParams(slide_friction=NO_SLIDE)
    act = LeadScrewActuator(p)
    for _ in range(100):
        out = act.step(0.5, True, False, 25.0, 0.0, 0.0, 125e-6)
    i = 0.5 * 25.0 / (2.32 + 0.66)
    assert out.motor_current_a == pytest.approx(i, rel=1e-9)
    expected = p.joint_torque_from_current_nm(i, 0.0)
    assert out.joint_torque_nm == pytest.approx(expected, rel=1e-9)  # no load: the motor wins
    assert not out.holding
    assert out.motor_force_n * p.forward_efficiency * out.jacobian_m_per_rad == pytest.approx(expected)


def test_back_emf_follows_joint_velocity():
    p = LeadScrewActuatorParams()
    state = ActuatorState.initial(p)
    omega = 0.5
    _, out = actuator_step(p, state, 0.0, True, False, 25.0, 0.1, omega, 125e-6)
    assert out.motor_speed_rad_s == pytest.approx(p.motor_per_joint_ratio(0.1) * omega)


def test_torque_only_plant_holds_a_load_with_the_stick_spring_without_drift():
    # explicit 1 ms plant, as sim.posture's PosturePlant would couple: no current, 8 Nm load
    p = LeadScrewActuatorParams()
    state = ActuatorState.initial(p)
    inertia = 1.0 + p.reflected_inertia_kgm2(0.0)
    theta = omega = 0.0
    history = []
    for _ in range(3000):
        torques = []
        for _ in range(8):  # actuator sub-steps inside one plant step
            state, out = actuator_step(p, state, 0.0, True, False, 25.0, theta, omega, 125e-6)
            torques.append(out.joint_torque_nm)
        omega += 1e-3 * (np.mean(torques) - 8.0) / inertia
        theta += 1e-3 * omega
        history.append(theta)
    k_joint = p.screw_equivalent_mass_kg * 200.0 ** 2 * p.linkage.jacobian_m_per_rad(0.0) ** 2
    assert abs(history[-1] - (-8.0 / k_joint)) < 1e-6  # settles at the spring deflection
    assert abs(history[-1] - history[1000]) < 1e-7  # and does not creep
    assert abs(math.degrees(history[-1])) < 0.05


def _random_params(k: int) -> LeadScrewActuatorParams:
    bridge = Lmd18200Params(pwm_scheme="locked_antiphase" if k % 2 else "sign_magnitude")
    motor = DCMotorParams.re35() if k % 3 == 0 else DCMotorParams()
    screw = LeadScrewParams(nut_friction_coefficient=0.02 if k % 4 == 1 else 0.1)
    return LeadScrewActuatorParams(bridge=bridge, motor=motor, screw=screw)


def test_bank_matches_scalar_actuators_bit_for_bit():
    rng = np.random.default_rng(11)
    n = 7
    ps = [_random_params(k) for k in range(n)]
    bank = ActuatorBank(ps)
    bstate = bank.initial_state()
    states = [ActuatorState.initial(p) for p in ps]
    fallbacks = 0
    for _ in range(400):
        duty = rng.uniform(0, 1, n)
        duty[rng.random(n) < 0.1] = 1.0
        dr, br = rng.random(n) < 0.5, rng.random(n) < 0.2
        theta, omega = rng.uniform(-0.3, 0.3, n), rng.uniform(-1.5, 1.5, n)
        vs = float(rng.choice([25.0, 25.0, 25.0, 10.0, 8.0]))
        bstate, bout = bank.step(bstate, duty, dr, br, vs, theta, omega, 125e-6)
        fallbacks += bout.scalar_fallbacks
        for k in range(n):
            states[k], out = actuator_step(ps[k], states[k], duty[k], dr[k], br[k], vs, theta[k], omega[k], 125e-6)
            for name in ("joint_torque_nm", "motor_force_n", "dry_friction_n", "motor_current_a",
                         "sense_current_a", "junction_temperature_c", "screw_force_n"):
                a, b = getattr(out, name), getattr(bout, name)[k]
                assert a == b or abs(a - b) <= 1e-12 * (1 + abs(a)), (name, k, a, b)
            assert out.thermal_shutdown == bout.thermal_shutdown[k]
            assert out.holding == bout.holding[k]
            assert out.undervoltage_lockout == bout.undervoltage_lockout[k]
        np.testing.assert_allclose(bank.reflected_inertia_kgm2(theta),
                                   [ps[k].reflected_inertia_kgm2(theta[k]) for k in range(n)], rtol=1e-12)
    assert 0 < fallbacks < 400 * n  # both paths exercised


def test_bank_rejects_bad_input():
    bank = ActuatorBank([LeadScrewActuatorParams()] * 2)
    s = bank.initial_state()
    with pytest.raises(ValueError, match="pwm_duty"):
        bank.step(s, np.array([0.5, 1.5]), [True, True], [False, False], 25.0, [0, 0], [0, 0], 1e-4)
    with pytest.raises(ValueError, match="params"):
        ActuatorBank([])


def _stand_out(p, current_a, theta=0.0, omega=0.0):
    """Actuator output at a given current: all switches off for 1 ns keeps the current."""
    state = ActuatorState(motor_current_a=current_a, bridge=ActuatorState.initial(p).bridge)
    _, out = actuator_step(p, state, 0.0, True, True, 0.0, theta, omega, 1e-9)
    return out


def test_rigid_step_unpowered_self_locking_screw_never_moves_from_rest():
    p = LeadScrewActuatorParams()
    out = _stand_out(p, 0.0)
    for tau in (-500.0, -8.0, 0.0, 8.0, 500.0):
        upd = rigid_joint_step(p, out, 0.2, tau, 0.0, 1e-3)
        assert upd.stuck and upd.omega_rad_s == 0.0 and upd.actuator_torque_nm == pytest.approx(-tau)


def test_rigid_step_back_drivable_screw_falls_when_the_load_beats_friction():
    p = LeadScrewActuatorParams(screw=LeadScrewParams(nut_friction_coefficient=0.02))
    out = _stand_out(p, 0.0)
    dry_torque = 2.4 * out.jacobian_m_per_rad
    assert rigid_joint_step(p, out, 0.2, 0.9 * dry_torque, 0.0, 1e-3).stuck
    upd = rigid_joint_step(p, out, 0.2, -5.0, 0.0, 1e-3)
    assert upd.flank == "pull" and upd.omega_rad_s < 0.0
    # acceleration from the 2-body equations by hand (F_m = 0, pull flank)
    jac, eta_b = out.jacobian_m_per_rad, p.back_drive_efficiency
    m_r, m_l = p.motor_side_mass_kg, 0.2 / jac ** 2 + 0.05
    f_ext, b = -5.0 / jac, 20.0
    acc = -eta_b * (-f_ext - out.dry_friction_n) / (m_r + eta_b * (m_l + b * 1e-3))
    assert upd.omega_rad_s == pytest.approx(1e-3 * acc / jac, rel=1e-9)


def test_rigid_step_forward_drive_against_a_resisting_load():
    p = LeadScrewActuatorParams(slide_friction=NO_SLIDE)
    state = ActuatorState.initial(p)
    for _ in range(100):
        state, out = actuator_step(p, state, 1.0, True, False, 25.0, 0.0, 0.0, 1e-4)
    tau_m = out.motor_force_n * out.jacobian_m_per_rad
    upd = rigid_joint_step(p, out, 0.2, -2.0, 0.0, 1e-4)
    assert upd.flank == "push" and upd.omega_rad_s > 0
    j_total = 0.2 + p.reflected_inertia_kgm2(0.0)
    # with m_r >> load the rotor inertia carries most of the motor force; check the balance
    m_r = p.motor_side_mass_kg
    jac = out.jacobian_m_per_rad
    acc = upd.omega_rad_s / 1e-4
    f_in = out.motor_force_n - m_r * jac * acc
    f_t = (upd.actuator_torque_nm) / jac
    assert f_in == pytest.approx(f_t / p.forward_efficiency, rel=1e-9)
    assert 0 < acc < tau_m / j_total


def test_numba_bank_matches_numpy_bank():
    pytest.importorskip("numba")
    rng = np.random.default_rng(5)
    n = 6
    ps = [_random_params(k) for k in range(n)]
    a, b = ActuatorBank(ps), ActuatorBank(ps, backend="numba")
    sa, sb = a.initial_state(), b.initial_state()
    for _ in range(300):
        duty = rng.uniform(0, 1, n)
        dr, br = rng.random(n) < 0.5, rng.random(n) < 0.2
        theta, omega = rng.uniform(-0.3, 0.3, n), rng.uniform(-1.5, 1.5, n)
        vs = rng.choice([25.0, 8.0, 30.0], n)
        sa, oa = a.step(sa, duty, dr, br, vs, theta, omega, 125e-6)
        sb, ob = b.step(sb, duty, dr, br, vs, theta, omega, 125e-6)
        for name in ("joint_torque_nm", "motor_current_a", "sense_current_a", "junction_temperature_c",
                     "screw_force_n", "motor_force_n"):
            np.testing.assert_allclose(getattr(ob, name), getattr(oa, name), rtol=1e-12, atol=1e-15)
        assert np.array_equal(oa.holding, ob.holding) and oa.scalar_fallbacks == ob.scalar_fallbacks
        np.testing.assert_allclose(sb.stick_anchor_m, sa.stick_anchor_m, rtol=1e-12)
    with pytest.raises(ValueError, match="backend"):
        ActuatorBank(ps, backend="cuda")
