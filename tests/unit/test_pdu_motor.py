"""Exact RL step against a fine-step reference, motor constants."""

import math

import numpy as np
import pytest

from pdu_model.motor import DCMotorParams, rl_crossing_time_s, rl_step, rl_step_array


def _reference(i0, v, r, l, dt, n=200_000):
    """Classical RK4 with n steps, integrating i, int i, int i^2 together."""
    h = dt / n
    i, q, q2 = i0, 0.0, 0.0

    def f(i):
        return (v - r * i) / l

    for _ in range(n):
        k1 = f(i)
        k2 = f(i + 0.5 * h * k1)
        k3 = f(i + 0.5 * h * k2)
        k4 = f(i + h * k3)
        i_next = i + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        # Simpson on the step for the integrals
        i_mid = i + 0.5 * h * k1 + 0.125 * h * h * (-(r / l)) * k1
        q += h / 6.0 * (i + 4 * i_mid + i_next)
        q2 += h / 6.0 * (i * i + 4 * i_mid * i_mid + i_next * i_next)
        i = i_next
    return i, q, q2


@pytest.mark.parametrize("i0,v,dt", [(0.0, 24.0, 125e-6), (3.0, -10.0, 1e-3), (-2.0, 5.0, 62.5e-6)])
def test_exact_rl_step_matches_fine_step_reference(i0, v, dt):
    m = DCMotorParams()
    exact = rl_step(i0, v, m.winding_resistance_ohm, m.winding_inductance_h, dt)
    ref = _reference(i0, v, m.winding_resistance_ohm, m.winding_inductance_h, dt, n=20_000)
    assert exact == pytest.approx(ref, rel=1e-7, abs=1e-12)


def test_exact_step_composes_one_big_step_equals_many_small():
    m = DCMotorParams.re35()
    r, l = m.winding_resistance_ohm, m.winding_inductance_h
    i, q, q2 = 1.0, 0.0, 0.0
    for _ in range(16):
        i, dq, dq2 = rl_step(i, 12.0, r, l, 1e-3 / 16)
        q += dq
        q2 += dq2
    assert (i, q, q2) == pytest.approx(rl_step(1.0, 12.0, r, l, 1e-3), rel=1e-12)


def test_rl_step_array_matches_scalar():
    rng = np.random.default_rng(3)
    i0, v = rng.normal(size=50), rng.normal(scale=20, size=50)
    got = rl_step_array(i0, v, 2.0, 0.3e-3, 1e-4)
    for k in range(50):
        assert np.array(got)[:, k] == pytest.approx(rl_step(i0[k], v[k], 2.0, 0.3e-3, 1e-4), rel=1e-12, abs=1e-15)


def test_crossing_time_is_where_the_exponential_reaches_the_level():
    t = rl_crossing_time_s(0.0, 25.0, 2.0, 0.24e-3, 10.0)
    assert t == pytest.approx(-(0.24e-3 / 2.0) * math.log(1 - 10.0 / 12.5))
    assert rl_step(0.0, 25.0, 2.0, 0.24e-3, t)[0] == pytest.approx(10.0)
    assert rl_crossing_time_s(0.0, 10.0, 2.0, 0.24e-3, 10.0) == math.inf  # i_inf = 5 A < level


def test_motor_presets_and_derived_values():
    re25, re35 = DCMotorParams.re25(), DCMotorParams.re35()
    assert (re25.winding_resistance_ohm, re25.winding_inductance_h) == (2.32, 0.24e-3)
    assert re25.torque_constant_nm_per_a == 23.4e-3 and re25.rotor_inertia_kgm2 == 1.03e-6
    assert (re35.winding_resistance_ohm, re35.torque_constant_nm_per_a) == (1.2, 38.9e-3)
    assert 0.1e-3 <= re25.electrical_time_constant_s <= 0.3e-3
    assert 0.1e-3 <= re35.electrical_time_constant_s <= 0.3e-3
    assert re25.back_emf_constant_v_s_per_rad == re25.torque_constant_nm_per_a
    assert re25.no_load_speed_rad_s(24.0) == pytest.approx(24.0 / 23.4e-3)


def test_bad_motor_params_raise():
    with pytest.raises(ValueError, match="winding_resistance_ohm"):
        DCMotorParams(winding_resistance_ohm=0.0)
