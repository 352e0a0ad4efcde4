"""The cylinder sensor's forward model against beam theory and the paper's eq. 10."""
import math

import numpy as np
import pytest

from sim.foot_sensor import (
    BridgeChainParams,
    CylinderSensorParams,
    analytic_calibration_counts,
    analytic_transform_strain,
    compressive_strains,
    eq10_shape_matrix,
    fit_calibration,
    nominal_strain_from_counts,
    sensor_counts,
)


def test_strains_match_hand_calculation_for_a_20_mm_aluminium_cylinder():
    p = CylinderSensorParams()  # r = 10 mm, E = 70 GPa
    eps = compressive_strains([[883.0, 0.0, 0.0], [0.0, 30.0, 0.0], [0.0, 0.0, 30.0]], p)
    axial = 883.0 / (math.pi * 0.01**2) / 70e9  # F / (A E)
    bending = 30.0 * 0.01 / (math.pi * 0.01**4 / 4) / 70e9  # M c / (I E)
    assert eps[0] == pytest.approx([axial] * 3, rel=1e-12)
    assert axial == pytest.approx(40.15e-6, rel=1e-3)  # beam theory: ~40 ue for 883 N (docs/foot_sensor.md)
    # Mx = y Fz > 0: load on the +y side compresses gauge 2 (120 deg), stretches gauge 3 (240 deg), each
    # by sin(120 deg) of the peak bending strain, ~470 ue (docs/foot_sensor.md).
    s120 = math.sin(math.radians(120))
    assert eps[1] == pytest.approx([0.0, bending * s120, -bending * s120], abs=1e-12)
    assert abs(eps[1, 1]) == pytest.approx(472.6e-6, rel=1e-3)
    # My = -x Fz > 0: load behind the axis (-x) stretches gauge 1 (at +x), compresses gauges 2 and 3.
    assert eps[2] == pytest.approx([-bending, bending / 2, bending / 2], rel=1e-12)


def test_force_through_a_point_gives_the_force_plate_moments():
    p = CylinderSensorParams()
    fz, x, y = 500.0, 0.004, -0.002  # a vertical force acting 4 mm in front, 2 mm right of the axis
    eps = compressive_strains([[fz, y * fz, -x * fz]], p)[0]
    theta = np.deg2rad([0, 120, 240])
    # Eccentric compression: the side under the force is compressed more (Gere & Goodno eq. 11-53).
    gx, gy = p.radius_m * np.cos(theta), p.radius_m * np.sin(theta)
    expected = (fz / p.area_m2 + fz * (x * gx + y * gy) / p.second_moment_m4) / p.youngs_modulus_pa
    assert eps == pytest.approx(expected, rel=1e-12)


def test_analytic_transform_inverts_the_forward_model_of_an_ideal_sensor():
    p = CylinderSensorParams()
    rng = np.random.default_rng(1)
    loads = rng.uniform([-1000, -30, -30], [1000, 30, 30], size=(50, 3))
    recovered = compressive_strains(loads, p) @ analytic_transform_strain(p).T
    np.testing.assert_allclose(recovered, loads, rtol=1e-10, atol=1e-9)


def test_analytic_transform_is_eq10_with_one_scale_per_row():
    p = CylinderSensorParams()
    t = analytic_transform_strain(p)
    shape = eq10_shape_matrix(p.radius_m)
    scale = t / np.where(shape == 0, np.nan, shape)
    assert np.nanmax(scale[0]) == pytest.approx(p.youngs_modulus_pa * p.area_m2)  # force row: E A
    assert np.nanmax(scale[1:]) == pytest.approx(p.youngs_modulus_pa * p.area_m2 / 6)  # torque rows: E A / 6
    assert np.nanmin(scale[1:]) == pytest.approx(p.youngs_modulus_pa * p.area_m2 / 6)
    assert t[1, 0] == 0.0


def test_least_squares_on_noiseless_strains_equals_the_analytic_transform():
    p = CylinderSensorParams()
    rng = np.random.default_rng(2)
    loads = rng.uniform([0, -30, -30], [1200, 30, 30], size=(40, 3))
    fit = fit_calibration(loads, compressive_strains(loads, p))
    t = analytic_transform_strain(p)
    row_scale = np.abs(t).max(axis=1, keepdims=True)
    np.testing.assert_allclose(fit.calibration.matrix / row_scale, t / row_scale, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.calibration.offset, 0.0, atol=1e-6)
    assert fit.residual_rms.max() < 1e-8


def test_counts_chain_is_the_quarter_bridge_times_gain_and_adc_scale():
    chain = BridgeChainParams()
    # 1 ue -> Vex GF eps / 4 = 2.5 uV; x500 -> 1.25 mV; 4096 counts / 5 V -> 1.024 counts.
    assert chain.counts_per_strain == pytest.approx(1.024e6)
    p = CylinderSensorParams()
    loads = np.array([[883.0, 0.0, 0.0], [0.0, 0.0, 25.0]])
    counts = sensor_counts(loads, p)  # noiseless, quantised
    assert counts.dtype == np.int64
    eps = nominal_strain_from_counts(counts, p)
    np.testing.assert_allclose(eps, compressive_strains(loads, p), atol=0.5 / chain.counts_per_strain + 1e-15)


def test_analytic_counts_calibration_reads_an_ideal_sensor_within_quantisation():
    p = CylinderSensorParams()
    loads = np.array([[0.0, 0.0, 0.0], [1000.0, 5.0, -20.0], [300.0, -10.0, 10.0]])
    est = analytic_calibration_counts(p).apply(sensor_counts(loads, p))
    # Half a count on each channel: Fz +- 3 * (E A / 3) / counts_per_strain * 0.5.
    fz_q = p.force_row_scale_n / p.chain.counts_per_strain * 0.5
    assert np.all(np.abs(est[:, 0] - loads[:, 0]) <= fz_q + 1e-9)
    assert np.all(np.abs(est[:, 1:] - loads[:, 1:]) < 0.02)


def test_as_built_errors_make_eq10_wrong_mostly_on_the_force_channel():
    p = CylinderSensorParams.as_built()
    loads = np.array([[0.0, 0.0, 0.0], [900.0, 0.0, 20.0]])
    counts = sensor_counts(loads, p)
    est = analytic_calibration_counts(p, tare_counts=counts[0]).apply(counts)
    fz_error = abs(est[1, 0] - 900.0) / 900.0
    my_error = abs(est[1, 2] - 20.0) / 20.0
    assert fz_error > 0.05  # bending crosstalk into the small axial strain
    assert my_error < fz_error


def test_sensor_noise_is_seeded():
    p = CylinderSensorParams()
    loads = np.zeros((100, 3))
    a = sensor_counts(loads, p, np.random.default_rng(7))
    b = sensor_counts(loads, p, np.random.default_rng(7))
    assert np.array_equal(a, b)
    assert a.std() > 1.0  # ~2 counts rms at the defaults


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"radius_m": 0.0}, "radius_m"),
        ({"youngs_modulus_pa": -1.0}, "youngs_modulus_pa"),
        ({"gauge_factor_ratio": (1.0, 1.0)}, "gauge_factor_ratio"),
        ({"gauge_angle_error_deg": (0.0, float("nan"), 0.0)}, "gauge_angle_error_deg"),
    ],
)
def test_bad_params_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        CylinderSensorParams(**kwargs)


def test_bad_loads_shape_is_a_value_error():
    with pytest.raises(ValueError, match="loads"):
        compressive_strains(np.zeros((3, 2)), CylinderSensorParams())
    with pytest.raises(ValueError, match="loads"):
        compressive_strains([[np.inf, 0, 0]], CylinderSensorParams())


@pytest.mark.parametrize("kwargs, name", [({"adc_bits": 0}, "adc_bits"), ({"amplifier_gain": 0}, "amplifier_gain"),
                                          ({"input_noise_v_rms": -1e-6}, "input_noise_v_rms")])
def test_bad_chain_params_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BridgeChainParams(**kwargs)
