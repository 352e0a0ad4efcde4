"""Compiled helpers for the robot's hardware tick (numba): ADC conversions of many channels.

Same equation as ``pdu_model.sensors.adc_codes`` (clip to [0, V_ref], INL bow, Gaussian noise in
LSB, floor, clip to the code range), with the noise samples passed in so the caller controls the
random stream; tests/unit/test_robot_wiring.py checks the two agree.
"""
from __future__ import annotations

import math

import numba


@numba.njit(cache=True)
def adc_codes_into(volts, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale, out):
    for k in range(volts.shape[0]):
        v = volts[k]
        if v > reference_v:
            v = reference_v
        elif v < 0.0:
            v = 0.0
        x = math.floor(v / lsb_v + inl_lsb * math.sin(math.pi * v / reference_v) + noise_lsb[k])
        if x > full_scale:
            x = full_scale
        elif x < 0.0:
            x = 0.0
        out[k] = int(x)


@numba.njit(cache=True)
def pot_volts_into(angles_rad, angle_at_mid_rad, travel_rad, linearity, reference_v, out):
    """``pdu_model.sensors.PotentiometerParams.wiper_voltage_v`` for many channels."""
    for k in range(angles_rad.shape[0]):
        u = 0.5 + (angles_rad[k] - angle_at_mid_rad) / travel_rad
        if u < 0.0:
            u = 0.0
        elif u > 1.0:
            u = 1.0
        out[k] = reference_v * (u + linearity * math.sin(2.0 * math.pi * u))
