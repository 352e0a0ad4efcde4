"""Compiled helpers for the robot's hardware tick (numba): ADC conversions of many channels and
the fused electrical sub-step (actuator bank + current-sense ADC) of the 10 kHz loop.

Same equation as ``pdu_model.sensors.adc_codes`` (clip to [0, V_ref], INL bow, Gaussian noise in
LSB, floor, clip to the code range), with the noise samples passed in so the caller controls the
random stream; tests/unit/test_robot_wiring.py checks the two agree.
"""
from __future__ import annotations

import math

import numba

from pdu_model._bank_numba import step_inplace as _bank_step_inplace   # the bank's compiled step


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


@numba.njit(cache=True)
def drive_substep(duty, dir_b, brake, vs, q, qd, dt, i0, tj, tc, tsd, uvlo, ocoff, anchor, P, buf,
                  bbuf, tau_acc, r_sense_ohm, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale,
                  codes):
    """One electrical sub-step of the whole actuator bank (pdu_model's compiled step, state
    updated in place), the joint torques accumulated into ``tau_acc`` and the current-sense
    voltages (sense current x R_sense) converted by the ADC into ``codes``.

    Returns False, with nothing committed, when an actuator needs pdu_model's scalar reference
    path; the caller then does this sub-step the long way (ActuatorBank.step_inplace)."""
    if not _bank_step_inplace(duty, dir_b, brake, vs, q, qd, dt, i0, tj, tc, tsd, uvlo, ocoff,
                              anchor, P, buf, bbuf):
        return False
    torque, sense = buf[11], buf[7]
    for k in range(tau_acc.shape[0]):
        tau_acc[k] += torque[k]
    volts = sense * r_sense_ohm
    adc_codes_into(volts, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale, codes)
    return True
