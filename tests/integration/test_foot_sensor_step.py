"""The paper's hardware validation test (Fig. 6) through sensor model + calibrated T + low-pass."""
import numpy as np
import pytest

from sim.foot_sensor import CylinderSensorParams, StepParams, simulate_step, step_loads, vertical_force_bw


@pytest.fixture(scope="module")
def step_summary():
    return simulate_step(seed=0).summary()


def test_applied_force_has_the_slow_walk_double_hump():
    p = StepParams()
    s = np.linspace(0, 1, 3001)
    f = vertical_force_bw(s, p)
    assert f[0] == 0 and f[-1] == 0
    i1 = np.argmax(np.where(s <= 0.5, f, 0))
    i2 = np.argmax(np.where(s > 0.5, f, 0))
    assert s[i1] == pytest.approx(0.25, abs=1e-3) and f[i1] == pytest.approx(1.15)
    assert s[i2] == pytest.approx(0.75, abs=1e-3) and f[i2] == pytest.approx(1.12)
    assert f[(s > s[i1]) & (s < s[i2])].min() == pytest.approx(0.80)
    assert np.all(f >= 0)


def test_measured_step_reproduces_fig6(step_summary):
    s = step_summary
    assert 1.05 <= s["peak_fz_bw"] <= 1.25
    assert 0.2 <= s["first_peak_stance_fraction"] <= 0.32  # the causal filter lags ~10-20 ms
    assert 0.7 <= s["second_peak_stance_fraction"] <= 0.82
    assert 0.7 <= s["valley_fz_bw"] <= 0.9
    assert s["peak_abs_my_nm"] > 10.0  # My is clear...
    assert s["peak_abs_mx_nm"] < 0.1 * s["peak_abs_my_nm"]  # ...and Mx is almost zero
    assert abs(s["post_step_mean_fz_n"]) < 10.0  # no artifact: back to zero after the step


def test_force_is_the_noisy_channel(step_summary):
    rel = step_summary["raw_noise_relative_to_peak"]
    assert rel["Fz"] > 3 * rel["My"]


def test_calibrated_t_beats_eq10_on_the_as_built_sensor(step_summary):
    s = step_summary
    assert abs(s["peak_fz_bw"] - s["true_peak_fz_bw"]) < 0.03
    assert abs(s["analytic_T_peak_fz_bw"] - s["true_peak_fz_bw"]) > abs(s["peak_fz_bw"] - s["true_peak_fz_bw"])


def test_mounting_artifact_leaves_a_positive_force_after_the_step():
    p = StepParams(mounting_artifact=True)
    s = simulate_step(p, seed=0).summary()
    t, loads = step_loads(p)
    # After the step the extra axial force is artifact_fraction times the running peak (= the true peak).
    expected = p.artifact_fraction * loads[:, 0].max()
    assert s["post_step_mean_fz_n"] > 40.0
    assert s["post_step_mean_fz_n"] == pytest.approx(p.artifact_fraction * p.first_peak_bw * p.body_weight_n, rel=0.1)
    assert loads[-1, 0] == pytest.approx(expected, rel=0.01)


def test_same_seed_same_result_different_seed_different_noise():
    a = simulate_step(seed=3)
    b = simulate_step(seed=3)
    c = simulate_step(seed=4)
    assert np.array_equal(a.counts, b.counts) and np.array_equal(a.filtered_loads, b.filtered_loads)
    assert not np.array_equal(a.counts, c.counts)


def test_ideal_sensor_step_also_passes():
    s = simulate_step(sensor=CylinderSensorParams(), seed=1).summary()
    assert 1.05 <= s["peak_fz_bw"] <= 1.25
    assert abs(s["analytic_T_peak_fz_bw"] - s["true_peak_fz_bw"]) < 0.03


def test_bad_step_params():
    with pytest.raises(ValueError, match="body_mass_kg"):
        StepParams(body_mass_kg=-90.0)
    with pytest.raises(ValueError, match="first_peak_fraction"):
        StepParams(first_peak_fraction=0.6)
