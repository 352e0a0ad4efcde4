"""ADC, potentiometer and the current-sense path."""

import numpy as np
import pytest

from pdu_model.sensors import AdcParams, CurrentSenseParams, PotentiometerParams, adc_code, adc_codes


def test_ideal_adc_codes():
    adc = AdcParams(bits=12, reference_v=5.0, noise_lsb_rms=0.0, inl_lsb=0.0)
    rng = np.random.default_rng(0)
    assert adc_code(adc, 2.5, rng) == 2048
    assert adc_code(adc, -1.0, rng) == 0 and adc_code(adc, 6.0, rng) == 4095
    ten = AdcParams(bits=10, reference_v=3.3, noise_lsb_rms=0.0, inl_lsb=0.0)
    assert adc_code(ten, 1.65, rng) == 512


def test_inl_bow_is_zero_at_the_ends_and_peaks_mid_scale():
    adc = AdcParams(noise_lsb_rms=0.0, inl_lsb=2.0)
    rng = np.random.default_rng(0)
    assert adc_code(adc, 2.5, rng) == 2048 + 2
    assert adc_code(adc, 0.0, rng) == 0


def test_noise_is_seeded_and_matches_rms():
    adc = AdcParams(noise_lsb_rms=2.0, inl_lsb=0.0)
    a = adc_codes(adc, np.full(20000, 2.5001), np.random.default_rng(7))
    b = adc_codes(adc, np.full(20000, 2.5001), np.random.default_rng(7))
    assert np.array_equal(a, b)
    assert a.std() == pytest.approx(2.0, rel=0.05)
    g = np.random.default_rng(7)
    assert [adc_code(adc, 2.5001, g) for _ in range(5)] == a[:5].tolist()  # same stream


def test_current_sense_default_path():
    cs = CurrentSenseParams()
    assert cs.volts_per_amp == pytest.approx(0.754)
    assert cs.full_scale_a == pytest.approx(5.0 / 0.754)
    assert cs.amps_per_lsb == pytest.approx(5.0 / 4096 / 0.754)
    quiet = CurrentSenseParams(adc=AdcParams(noise_lsb_rms=0.0, inl_lsb=0.0))
    # 1 A through a sourcing switch -> 377 uA -> 0.754 V -> code floor(0.754/5*4096) = 617
    assert quiet.code(377e-6 * 1.0, np.random.default_rng(0)) == 617


def test_potentiometer_is_monotonic_and_centred():
    pot = PotentiometerParams()
    angles = np.linspace(-2.5, 2.5, 501)
    fr = np.array([pot.wiper_fraction(a) for a in angles])
    assert np.all(np.diff(fr) > 0)
    assert pot.wiper_fraction(0.0) == pytest.approx(0.5)
    assert pot.angle_from_fraction_rad(pot.wiper_fraction(0.3)) == pytest.approx(0.3, abs=0.01 * pot.electrical_travel_rad)
    assert pot.wiper_fraction(10.0) == 1.0  # wiper at the rail beyond the track


def test_bad_sensor_params_raise():
    with pytest.raises(ValueError, match="bits"):
        AdcParams(bits=0)
    with pytest.raises(ValueError, match="sense_resistor_ohm"):
        CurrentSenseParams(sense_resistor_ohm=0.0)
