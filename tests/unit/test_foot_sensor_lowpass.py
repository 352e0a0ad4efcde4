"""The Butterworth low-pass: unity DC gain, -3 dB at the cut-off, no start-up transient."""
import numpy as np
import pytest

from sim.foot_sensor import LowPassParams, lowpass, lowpass_initial_state, lowpass_step


def test_constant_passes_unchanged_from_the_first_sample():
    x = np.full((200, 3), 7.5)
    np.testing.assert_allclose(lowpass(x, LowPassParams()), x, rtol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_gain_at_cutoff_is_minus_3_db(order):
    p = LowPassParams(cutoff_hz=20.0, sample_rate_hz=1000.0, order=order)
    t = np.arange(20000) / 1000.0
    y = lowpass(np.sin(2 * np.pi * 20.0 * t), p, initial=0.0)
    amplitude = np.abs(y[10000:]).max()
    assert amplitude == pytest.approx(1 / np.sqrt(2), rel=0.01)


def test_white_noise_power_drops_with_the_bandwidth():
    rng = np.random.default_rng(0)
    x = rng.normal(size=100000)
    y = lowpass(x, LowPassParams(cutoff_hz=20.0, sample_rate_hz=1000.0, order=2), initial=0.0)
    # Noise-equivalent bandwidth of a 2nd-order Butterworth: (pi/2)/(2 sin(pi/4)) * fc = 1.11 fc;
    # white noise of unit variance over 500 Hz keeps 22.2/500 of its power.
    assert y.var() == pytest.approx(1.11 * 20.0 / 500.0, rel=0.05)


def test_axis_and_initial_are_honoured():
    x = np.zeros((3, 50))
    y = lowpass(x, LowPassParams(), axis=1, initial=[1.0, 0.0, 0.0])
    assert y[0, 0] > 0.9 and y[0, -1] < 0.05 and np.all(y[1:] == 0)


@pytest.mark.parametrize("kwargs, name", [({"cutoff_hz": 600.0}, "cutoff_hz"), ({"order": 0}, "order"),
                                          ({"sample_rate_hz": -1.0}, "sample_rate_hz")])
def test_bad_params(kwargs, name):
    with pytest.raises(ValueError, match=name):
        LowPassParams(**kwargs)


def test_sample_by_sample_equals_the_block_filter():
    p = LowPassParams(cutoff_hz=15.0, order=3)
    x = np.random.default_rng(1).normal(size=(300, 3))
    state = lowpass_initial_state(p, x[0])
    out = []
    for row in x:
        y, state = lowpass_step(p, state, row)
        out.append(y)
    np.testing.assert_allclose(np.array(out), lowpass(x, p), rtol=1e-12, atol=1e-12)
