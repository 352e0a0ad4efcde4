"""Least-squares affine calibration of T: recovery with noise, refusal of degenerate data, CSV I/O."""
import math

import numpy as np
import pytest

from sim.foot_sensor import (
    CylinderSensorParams,
    compressive_strains,
    dead_weight_loads,
    fit_calibration,
    make_calibration_data,
    read_calibration_csv,
    write_calibration_csv,
)


def float_readings(loads, p: CylinderSensorParams) -> np.ndarray:
    """The sensor chain without noise and without quantisation (the exact affine map of the as-built sensor)."""
    chain = p.chain
    v = chain.excitation_v * chain.gauge_factor * np.asarray(p.gauge_factor_ratio) * compressive_strains(loads, p) / 4
    return chain.zero_counts + (v + np.asarray(p.bridge_offset_v)) * chain.counts_per_bridge_volt


def test_calibration_recovers_the_as_built_map_within_the_noise_bound():
    p = CylinderSensorParams.as_built()
    averaged = 64
    loads, readings = make_calibration_data(p, np.random.default_rng(11), samples_averaged=averaged)
    fit = fit_calibration(loads, readings)
    n = loads.shape[0]
    # Expected residual of the Fz row: per-channel noise (input noise + quantisation, in counts),
    # averaged, times the Fz row gain |T_0i| = E A / 3 / counts_per_strain (gauge factor spread aside).
    sigma_counts = math.sqrt(p.chain.noise_counts_rms**2 + 1 / 12) / math.sqrt(averaged)
    fz_per_count = p.force_row_scale_n / 3 / p.chain.counts_per_strain
    expected_fz_rms = fz_per_count * math.sqrt(3) * sigma_counts * math.sqrt((n - 4) / n)
    assert fit.residual_rms[0] == pytest.approx(expected_fz_rms, rel=0.3)
    # Predictions on fresh exact readings over the calibrated range: error of the fitted plane is
    # ~ residual * sqrt(4 / n); allow 5 of those.
    test_loads = np.random.default_rng(12).uniform([0, -25, -25], [1000, 25, 25], size=(200, 3))
    err = np.abs(fit.calibration.apply(float_readings(test_loads, p)) - test_loads).max(axis=0)
    bound = 5 * fit.residual_rms * math.sqrt(4 / n)
    assert np.all(err < bound), (err, bound)
    assert err[0] < 5.0  # newtons, < 0.6 % of body weight
    assert fit.rank == 4 and fit.n_samples == n


def test_fit_reports_residuals_and_condition_number():
    p = CylinderSensorParams()
    loads, readings = make_calibration_data(p, np.random.default_rng(1), samples_averaged=4)
    fit = fit_calibration(loads, readings)
    d = fit.to_dict()
    assert set(d["residual_rms"]) == {"Fz_N", "Mx_Nm", "My_Nm"}
    assert 1 < d["condition_number"] < 1e4
    assert len(d["T"]) == 3 and len(d["offset"]) == 3
    assert np.all(fit.max_abs_residual >= fit.residual_rms)


def test_too_few_samples_is_refused():
    loads = dead_weight_loads()[:4]
    readings = np.random.default_rng(0).normal(size=(4, 3))
    with pytest.raises(ValueError, match="too few calibration samples: got 4"):
        fit_calibration(loads, readings)


def test_loads_without_mx_variation_are_refused_even_with_noisy_readings():
    p = CylinderSensorParams()
    loads = dead_weight_loads(positions_m=(-0.03, 0.0, 0.03))
    loads = loads[loads[:, 1] == 0.0]  # all weights on the y = 0 line: Mx never varies
    _, readings = make_calibration_data(p, np.random.default_rng(3), loads=loads)
    with pytest.raises(ValueError, match=r"rank 2 of 3"):
        fit_calibration(loads, readings)


def test_rank_deficient_readings_are_refused():
    loads = np.random.default_rng(4).uniform(-1, 1, size=(20, 3))
    readings = np.random.default_rng(5).normal(size=(20, 3))
    readings[:, 2] = readings[:, 0] + 2 * readings[:, 1]  # s3 carries no information
    with pytest.raises(ValueError, match=r"readings matrix \[s1 s2 s3 1\] has rank 3 of 4 \(condition number"):
        fit_calibration(loads, readings)


def test_constant_readings_channel_is_refused():
    loads = np.random.default_rng(4).uniform(-1, 1, size=(20, 3))
    readings = np.random.default_rng(5).normal(size=(20, 3))
    readings[:, 1] = 2048.0  # a dead channel: parallel to the offset column
    with pytest.raises(ValueError, match="rank 3 of 4"):
        fit_calibration(loads, readings)


def test_mismatched_rows_and_bad_values_are_refused():
    with pytest.raises(ValueError, match="same number of rows"):
        fit_calibration(np.zeros((6, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="readings must be finite"):
        fit_calibration(np.zeros((6, 3)), np.full((6, 3), np.nan))


def test_csv_round_trip(tmp_path):
    p = CylinderSensorParams()
    loads, readings = make_calibration_data(p, np.random.default_rng(2), samples_averaged=2)
    path = tmp_path / "cal.csv"
    write_calibration_csv(path, loads, readings)
    assert path.read_text().splitlines()[0] == "Fz_N,Mx_Nm,My_Nm,s1,s2,s3"
    loads2, readings2 = read_calibration_csv(path)
    np.testing.assert_allclose(loads2, loads, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(readings2, readings, atol=1e-6)


def test_csv_columns_in_any_order_and_comments(tmp_path):
    path = tmp_path / "cal.csv"
    path.write_text("# bench run 3\ns3,s2,s1,My_Nm,Mx_Nm,Fz_N\n3,2,1,0.5,0.25,100\n")
    loads, readings = read_calibration_csv(path)
    assert loads.tolist() == [[100, 0.25, 0.5]] and readings.tolist() == [[1, 2, 3]]


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty calibration file"),
        ("Fz_N,Mx_Nm,s1,s2,s3\n1,2,3,4,5\n", "missing column"),
        ("Fz_N,Mx_Nm,My_Nm,s1,s2,s3\n1,2,3,x,5,6\n", "line 2"),
        ("Fz_N,Mx_Nm,My_Nm,s1,s2,s3\n", "no data rows"),
        ("Fz_N,Mx_Nm,My_Nm,s1,s2,s3\n1,2,3,4,5\n", "line 2"),
        ("Fz_N,Mx_Nm,My_Nm,s1,s2,s3\n1,2,3,4,5,nan\n", "non-finite"),
    ],
)
def test_bad_csv_is_one_line_value_error(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_calibration_csv(path)
    assert "\n" not in str(info.value)
