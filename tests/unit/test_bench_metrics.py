"""Step metrics and sine fits of ``hil.benchlib.metrics`` on synthetic traces with known answers."""
import math

import numpy as np
import pytest

from hil.benchlib import metrics

TAU = 0.02


def _first_order(amplitude=5.0, y0=1.0, dt=1e-5, t_end=0.3):
    t = np.arange(0.0, t_end, dt)
    return t, y0 + amplitude * (1.0 - np.exp(-t / TAU))


def test_first_order_rise_and_settling_are_tau_ln9_and_tau_ln50():
    t, y = _first_order()
    m = metrics.step_metrics(t, y, initial_deg=1.0, setpoint_deg=6.0)
    # Final value over the last 10 % of a 15-tau record: 1 - e^-13.5 of the step, i.e. exact to 1e-5.
    assert m.final_deg == pytest.approx(6.0, abs=1e-4)
    assert m.rise_time_s == pytest.approx(TAU * math.log(9.0), abs=2e-5)      # 43.94 ms
    assert m.settling_time_s == pytest.approx(TAU * math.log(50.0), abs=2e-5)  # 78.24 ms
    assert m.overshoot_percent == pytest.approx(0.0, abs=1e-3)   # the tail mean sits a hair below the last sample
    assert m.steady_state_error_deg == pytest.approx(0.0, abs=1e-4)


def test_negative_step_mirrors_the_positive_one():
    t, y = _first_order(amplitude=-5.0)
    m = metrics.step_metrics(t, y, initial_deg=1.0, setpoint_deg=-4.0)
    assert m.rise_time_s == pytest.approx(TAU * math.log(9.0), abs=2e-5)
    assert m.settling_time_s == pytest.approx(TAU * math.log(50.0), abs=2e-5)
    assert m.overshoot_percent == pytest.approx(0.0, abs=1e-3)   # the tail mean sits a hair below the last sample


def test_underdamped_second_order_overshoot_and_peak_time():
    zeta, wn = 0.3, 60.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.arange(0.0, 1.0, 1e-5)
    phi = math.acos(zeta)
    y = 1.0 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta ** 2)
    m = metrics.step_metrics(t, 2.0 * y, initial_deg=0.0, setpoint_deg=2.0)
    assert m.overshoot_percent == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), abs=1e-3)
    assert m.peak_time_s == pytest.approx(math.pi / wd, abs=2e-5)
    # The 2 % band is left for the last time before the envelope bound and after the last peak
    # that exceeds it (envelope e^{-zeta wn t}/sqrt(1-zeta^2) = 0.02).
    bound = -math.log(0.02 * math.sqrt(1 - zeta ** 2)) / (zeta * wn)
    assert bound - math.pi / wd < m.settling_time_s <= bound


def test_steady_state_error_is_setpoint_minus_final_and_settling_is_about_the_final_value():
    t, y = _first_order(amplitude=4.5)           # stops 0.5 short of a 5 deg step
    m = metrics.step_metrics(t, y, initial_deg=1.0, setpoint_deg=6.0)
    assert m.steady_state_error_deg == pytest.approx(0.5, abs=1e-4)
    assert m.settling_time_s == pytest.approx(TAU * math.log(50.0), abs=2e-5)


def test_no_motion_gives_no_rise_overshoot_or_settling():
    t = np.arange(0.0, 0.1, 1e-3)
    m = metrics.step_metrics(t, np.full_like(t, 2.0), initial_deg=2.0, setpoint_deg=7.0)
    assert (m.rise_time_s, m.overshoot_percent, m.settling_time_s) == (None, None, None)
    assert m.steady_state_error_deg == pytest.approx(5.0)


def test_never_settling_is_none():
    t = np.arange(0.0, 0.5, 1e-3)
    y = 1.0 + 0.5 * np.sin(2 * math.pi * 10 * t)       # keeps oscillating around its final value
    m = metrics.step_metrics(t, y, initial_deg=0.0, setpoint_deg=1.0, final_window_s=0.5)
    assert m.settling_time_s is None


def test_smoothing_ignores_single_quantised_noise_samples():
    t, y = _first_order(amplitude=5.0, dt=1e-3, t_end=0.4)
    yq = np.round(y / 0.05) * 0.05                     # JointState resolution
    yq[300] -= 0.15                                    # one noisy sample long after settling
    raw = metrics.step_metrics(t, yq, initial_deg=1.0, setpoint_deg=6.0)
    smooth = metrics.step_metrics(t, yq, initial_deg=1.0, setpoint_deg=6.0, smooth_s=0.005)
    assert raw.settling_time_s == pytest.approx(0.3, abs=1.5e-3)
    assert smooth.settling_time_s == pytest.approx(TAU * math.log(50.0), abs=3e-3)


def test_moving_average_is_centred_and_exact_on_a_line():
    t = np.arange(0.0, 0.1, 1e-3)
    y = 3.0 * t
    avg = metrics.moving_average(t, y, 0.0045)          # +/- 2 samples
    assert np.allclose(avg[2:-2], y[2:-2])


def test_fit_sine_recovers_amplitude_phase_offset_and_ignores_drift():
    t = np.arange(0.3, 1.3, 1e-3)
    y = 4.0 + 0.5 * t + 1.5 * np.cos(2 * math.pi * 3.0 * t + math.radians(-40.0))
    fit = metrics.fit_sine(t, y, 3.0)
    assert fit.amplitude == pytest.approx(1.5, abs=1e-9)
    assert fit.phase_deg == pytest.approx(-40.0, abs=1e-7)
    assert fit.residual_rms < 1e-9


def test_response_point_of_a_delayed_attenuated_sine():
    f, delay, gain = 5.0, 0.012, 0.5
    t_ref = np.arange(0.0, 1.0, 1e-3)
    t_out = t_ref + 0.0004                              # sampled on another grid
    ref = 2.0 * np.sin(2 * math.pi * f * t_ref)
    out = 7.0 + gain * 2.0 * np.sin(2 * math.pi * f * (t_out - delay))
    p = metrics.response_point(t_ref, ref, t_out, out, f)
    assert p["gain_db"] == pytest.approx(20 * math.log10(gain), abs=1e-6)
    assert p["phase_deg"] == pytest.approx(-360.0 * f * delay, abs=1e-6)   # -21.6 deg


def test_unwrap_and_wrap():
    assert metrics.wrap_deg(190.0) == pytest.approx(-170.0)
    assert metrics.wrap_deg(-180.0) == pytest.approx(180.0)
    assert metrics.unwrap_phases_deg([-150.0, -175.0, 170.0, 120.0]) == pytest.approx([-150.0, -175.0, -190.0, -240.0])


def test_log_frequencies():
    assert metrics.log_frequencies(1.0, 100.0, 3) == pytest.approx([1.0, 10.0, 100.0])
    assert metrics.log_frequencies(2.0, 2.0, 5) == [2.0]
    with pytest.raises(ValueError, match="f-min"):
        metrics.log_frequencies(0.0, 1.0, 3)
