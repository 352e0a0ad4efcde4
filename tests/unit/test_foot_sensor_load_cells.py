"""Four corner load cells: forces -> integer counts -> newtons (the firmware's linear calibration)."""
import numpy as np
import pytest

from sim.foot_sensor import (
    BridgeChainParams,
    LoadCellArray,
    LoadCellCalibration,
    LoadCellParams,
    fit_load_cell_calibration,
    load_cell_counts,
    nominal_load_cell_calibration,
)

QUIET = LoadCellParams(chain=BridgeChainParams(amplifier_gain=400.0, zero_output_fraction=0.05, input_noise_v_rms=0.0))


def test_default_scale_is_the_documented_one():
    p = LoadCellParams()
    # 5 V * 2 mV/V / 200 N = 50 uV/N; x400 = 20 mV/N; 4096 / 5 V -> 16.384 counts/N.
    assert p.counts_per_newton == pytest.approx(16.384)
    assert p.offset_counts == pytest.approx(0.05 * 4096)


def test_round_trip_within_half_a_count_without_noise():
    forces = np.random.default_rng(0).uniform(0, 230, size=(500, 4))
    counts = load_cell_counts(forces, QUIET)
    assert counts.dtype == np.int64
    back = nominal_load_cell_calibration(QUIET).newtons(counts)
    assert np.abs(back - forces).max() <= 0.5 / QUIET.counts_per_newton + 1e-12


def test_array_matches_the_pure_function_and_is_seeded():
    forces = np.random.default_rng(1).uniform(0, 60, size=(50, 4))
    p = LoadCellParams()
    a = LoadCellArray(p, np.random.default_rng(5)).counts(forces)
    b = load_cell_counts(forces, p, np.random.default_rng(5))
    assert np.array_equal(a, b)
    single = LoadCellArray(p, np.random.default_rng(5))
    rows = np.stack([single.counts(f) for f in forces])
    assert np.array_equal(rows, a)  # one call per 1 kHz sample draws the same stream


def test_noise_is_small_and_zero_mean():
    p = LoadCellParams()  # 1 uV rms input noise -> 0.4 mV -> ~0.33 counts
    counts = LoadCellArray(p, np.random.default_rng(2)).counts(np.full((4000, 4), 14.7))
    back = nominal_load_cell_calibration(p).newtons(counts)
    assert abs(back.mean() - 14.7) < 0.01
    assert 0.01 < back.std() < 0.05


def test_saturation_clips_to_the_adc_range():
    counts = load_cell_counts([[1e4, -1e4, 0.0, 0.0]], QUIET)
    assert counts[0, 0] == 4095 and counts[0, 1] == 0


def test_fitted_calibration_absorbs_sensitivity_and_offset_errors():
    built = LoadCellParams(
        chain=QUIET.chain, sensitivity_ratio=(1.0, 1.05, 0.97, 1.02), zero_offset_v=(1e-5, -2e-5, 0.0, 3e-5)
    )
    loads = np.repeat(np.linspace(0, 200, 11)[:, None], 4, axis=1)
    cal = fit_load_cell_calibration(loads, load_cell_counts(loads, built))
    test = np.random.default_rng(3).uniform(0, 200, size=(100, 4))
    err = np.abs(cal.newtons(load_cell_counts(test, built)) - test).max()
    assert err < 1.0 / built.counts_per_newton  # within a count
    nominal_err = np.abs(nominal_load_cell_calibration(built).newtons(load_cell_counts(test, built)) - test).max()
    assert nominal_err > 5.0  # 5 % gain error at 200 N


def test_bad_input():
    with pytest.raises(ValueError, match="corner_forces_n"):
        LoadCellArray().counts(np.zeros(3))
    with pytest.raises(ValueError, match="corner_forces_n"):
        LoadCellArray().counts([np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="sensitivity_ratio"):
        LoadCellParams(sensitivity_ratio=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="counts_per_newton"):
        LoadCellCalibration(counts_per_newton=(0.0, 1.0, 1.0, 1.0), offset_counts=(0.0,) * 4)
    with pytest.raises(ValueError, match="corner 2"):
        fit_load_cell_calibration(np.array([[0, 0, 5, 0], [1, 1, 5, 1.0]]), np.zeros((2, 4)))


def test_sample_is_counts_of_one_foot_with_the_same_noise_draws():
    params = LoadCellParams(sensitivity_ratio=(1.0, 0.98, 1.03, 1.0), zero_offset_v=(1e-4, 0.0, -2e-4, 0.0))
    fast, ref = (LoadCellArray(params, np.random.default_rng(7)) for _ in range(2))
    rng = np.random.default_rng(1)
    forces = np.concatenate([rng.uniform(-50.0, 400.0, (500, 4)), [[0.0] * 4, [1e300, -1e300, 1e6, -1e6]]])
    for f in forces:
        got = fast.sample(f)
        assert got == ref.counts(f).tolist() and all(type(c) is int for c in got)


def test_sample_rejects_bad_forces():
    cells = LoadCellArray()
    for bad in ([1.0, 2.0, 3.0], [[1.0, 2.0], [3.0, 4.0]], [0.0, float("nan"), 0.0, 0.0], [float("inf")] * 4):
        with pytest.raises(ValueError, match="corner_forces_n"):
            cells.sample(bad)
