"""Compiled helpers for the robot's hardware tick (numba): ADC conversions of many channels, the
pots and thermal flags into the firmware's registers, and the electrical sub-steps of a control
period (actuator bank + current-sense ADC + the firmware's current ISR, mcu_emulator.core).

Bank slot k is channel ``slot_ch[k]`` of firmware row ``slot_row[k]`` (mcu_emulator.core arrays).

Same equation as ``pdu_model.sensors.adc_codes`` (clip to [0, V_ref], INL bow, Gaussian noise in
LSB, floor, clip to the code range), with the noise samples passed in so the caller controls the
random stream; tests/unit/test_robot_wiring.py checks the two agree.
"""
from __future__ import annotations

import math

import numba

import dbc
import mcu_emulator.config
import mcu_emulator.core
import pdu_model._bank_numba
from sim.numba_cache import compiled_in, data_file, flush_if_sources_changed
from mcu_emulator.config import PWM_MAX_COUNTS
from mcu_emulator.core import (BRAKE, CURRENT_COUNTS, DIR, POT_COUNTS, PWM, THERMAL_FLAG, control_isr_rows,
                               current_isr_rows)
from pdu_model._bank_numba import SENSE, TJ, TORQUE   # rows of the bank's work array
from pdu_model._bank_numba import kinematics as _bank_kinematics       # the bank's compiled step:
from pdu_model._bank_numba import substep_inplace as _bank_substep      # joints, then sub-steps


@numba.njit(cache=True, inline="always")
def _adc_code(v, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale):
    if v > reference_v:
        v = reference_v
    elif v < 0.0:
        v = 0.0
    x = math.floor(v / lsb_v + inl_lsb * math.sin(math.pi * v / reference_v) + noise_lsb)
    if x > full_scale:
        x = full_scale
    elif x < 0.0:
        x = 0.0
    return int(x)


@numba.njit(cache=True)
def adc_codes_into(volts, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale, out):
    for k in range(volts.shape[0]):
        out[k] = _adc_code(volts[k], noise_lsb[k], lsb_v, reference_v, inl_lsb, full_scale)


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
def drive_substep(duty, dir_b, brake, vs, dt, i0, tj, tc, tsd, uvlo, ocoff, anchor, P, PI, S, buf,
                  bbuf, tau_acc, r_sense_ohm, noise_lsb, lsb_v, reference_v, inl_lsb, full_scale, codes):
    """One electrical sub-step of the whole actuator bank (pdu_model's compiled sub-step on the
    joints its ``kinematics`` last put in ``buf``, state updated in place), the joint torques
    accumulated into ``tau_acc`` and the current-sense voltages (sense current x R_sense)
    converted by the ADC into ``codes``.

    Returns False, with nothing committed, when an actuator needs pdu_model's scalar reference
    path; the caller then does this sub-step the long way (ActuatorBank.step_inplace)."""
    if not _bank_substep(duty, dir_b, brake, vs, dt, i0, tj, tc, tsd, uvlo, ocoff, anchor, P, PI, S,
                         buf, bbuf):
        return False
    for k in range(tau_acc.shape[0]):
        tau_acc[k] += buf[TORQUE, k]
        codes[k] = _adc_code(buf[SENSE, k] * r_sense_ohm, noise_lsb[k], lsb_v, reference_v, inl_lsb,
                             full_scale)
    return True


@numba.njit(cache=True)
def sample_registers(angles_rad, angle_at_mid_rad, travel_rad, linearity, reference_v, volts,
                     noise_lsb, lsb_v, adc_reference_v, inl_lsb, full_scale, pot_codes, thermal_on,
                     junction_c, thermal_flag_c, slot_row, slot_ch, I, pot_fault_counts):
    """The pots through the 12-bit ADC (``pot_volts_into``, ``adc_codes_into``) into the
    firmware's ``POT_COUNTS`` registers and, when ``thermal_on``, the LMD18200 thermal flags
    (junction at or above its ``thermal_flag_c``) into ``THERMAL_FLAG``.

    ``pot_fault_counts``: an injected pot fault per slot, the reading the firmware gets in place of
    the conversion (a broken wiper wire: the rail; a stuck reading: a frozen code); < 0: healthy."""
    pot_volts_into(angles_rad, angle_at_mid_rad, travel_rad, linearity, reference_v, volts)
    adc_codes_into(volts, noise_lsb, lsb_v, adc_reference_v, inl_lsb, full_scale, pot_codes)
    for k in range(slot_row.shape[0]):
        forced = pot_fault_counts[k]
        I[POT_COUNTS, slot_row[k], slot_ch[k]] = pot_codes[k] if forced < 0.0 else int(forced)
        if thermal_on:
            I[THERMAL_FLAG, slot_row[k], slot_ch[k]] = 1 if junction_c[k] >= thermal_flag_c[k] else 0


@numba.njit(cache=True)
def read_registers(slot_row, slot_ch, I, duty, dir_b, brake):
    """The firmware's PWM/DIR/BRAKE registers as the bank's inputs (duty 0..1)."""
    inv = 1.0 / PWM_MAX_COUNTS    # 10-bit PWM register -> duty
    for k in range(slot_row.shape[0]):
        r, c = slot_row[k], slot_ch[k]
        duty[k] = I[PWM, r, c] * inv
        dir_b[k] = I[DIR, r, c] != 0
        brake[k] = I[BRAKE, r, c] != 0


@numba.njit(cache=True)
def current_isrs(codes, slot_row, slot_ch, F, I, RF, RI):
    """The current-sense codes into the firmware's registers, then every row's current ISR."""
    for k in range(slot_row.shape[0]):
        I[CURRENT_COUNTS, slot_row[k], slot_ch[k]] = codes[k]
    current_isr_rows(0, RI.shape[1], F, I, RF, RI)


# The period's arrays, packed so that a call unboxes a few arrays instead of ~50 arguments
# (numba's dispatch checks and unboxes each one; 49 arguments cost ~7x a 3-argument call here).
# K: constants of the sensors and the sub-step
(K_POT_MID_RAD, K_POT_TRAVEL_RAD, K_POT_LINEARITY, K_POT_REFERENCE_V, K_POT_LSB_V, K_POT_ADC_REF_V,
 K_POT_INL_LSB, K_POT_FULL_SCALE, K_POT_NOISE_LSB, K_SENSE_LSB_V, K_SENSE_REF_V, K_SENSE_INL_LSB,
 K_SENSE_FULL_SCALE, K_SENSE_NOISE_LSB, K_R_SENSE_OHM, K_SUB_S) = range(16)
K_ROWS = 16
# W: per bank slot reals; WI: integers; WB: booleans
W_ANGLE, W_VOLTS, W_SUPPLY_V, W_Q, W_QD, W_DUTY, W_TAU, W_THERMAL_FLAG_C, W_POT_FAULT_COUNTS = range(9)
W_ROWS = 9
WI_POT_CODES, WI_CODES, WI_SLOT_ROW, WI_SLOT_CH, WI_PARAM_COL = range(5)   # PARAM_COL: bank.param_columns
WI_ROWS = 5
WB_DIR, WB_BRAKE = range(2)
WB_ROWS = 2
# the actuator bank's state (pdu_model.bank.BankState's float and bool fields as views of these)
BF_CURRENT, BF_JUNCTION, BF_CASE, BF_OC_OFF, BF_ANCHOR = range(5)
BF_ROWS = 5
BB_SHUTDOWN, BB_UVLO = range(2)
BB_ROWS = 2


@numba.njit(cache=True)
def drive_period(j0, n_sub, K, W, WI, WB, BF, BB, P, S, buf, bbuf, sense_noise_lsb, F, I, RF, RI):
    """Sub-steps ``j0 .. n_sub - 1`` of a control period: the firmware's registers into the bank,
    ``drive_substep`` (noise row j, in LSB), the current-sense codes into the firmware and its
    current ISR. The joints hold still over the period (their angles and rates ``W_Q``, ``W_QD``
    are the period's), so the bank's kinematics are done once. Returns the first sub-step that
    needs the bank's scalar path (``n_sub`` when none did); that one is left for the caller."""
    slot_row, slot_ch = WI[WI_SLOT_ROW], WI[WI_SLOT_CH]
    duty, dir_b, brake, codes = W[W_DUTY], WB[WB_DIR], WB[WB_BRAKE], WI[WI_CODES]
    PI = WI[WI_PARAM_COL]
    _bank_kinematics(W[W_Q], W[W_QD], P, PI, buf)
    for j in range(j0, n_sub):
        read_registers(slot_row, slot_ch, I, duty, dir_b, brake)
        if not drive_substep(duty, dir_b, brake, W[W_SUPPLY_V], K[K_SUB_S], BF[BF_CURRENT],
                             BF[BF_JUNCTION], BF[BF_CASE], BB[BB_SHUTDOWN], BB[BB_UVLO], BF[BF_OC_OFF],
                             BF[BF_ANCHOR], P, PI, S, buf, bbuf, W[W_TAU], K[K_R_SENSE_OHM],
                             sense_noise_lsb[j], K[K_SENSE_LSB_V], K[K_SENSE_REF_V], K[K_SENSE_INL_LSB],
                             K[K_SENSE_FULL_SCALE], codes):
            return j
        current_isrs(codes, slot_row, slot_ch, F, I, RF, RI)
    return n_sub


@numba.njit(cache=True)
def hardware_period(t_ns, thermal_on, n_sub, K, W, WI, WB, BF, BB, P, S, buf, bbuf, pot_noise,
                    sense_noise, F, I, RF, RI, KX, KY, FOOT, FSM):
    """A control period in one call: ``sample_registers`` (``pot_noise`` standard normal, one per
    slot), the control ISR of every firmware row, then ``drive_period`` from sub-step 0
    (``sense_noise`` standard normal, one row per sub-step). Returns -1 right after the control
    ISRs when a row reported a fault (the firmware faces make their transitions, then the caller
    runs ``drive_period`` from 0), else what ``drive_period`` returns."""
    sample_registers(W[W_ANGLE], K[K_POT_MID_RAD], K[K_POT_TRAVEL_RAD], K[K_POT_LINEARITY],
                     K[K_POT_REFERENCE_V], W[W_VOLTS], pot_noise * K[K_POT_NOISE_LSB], K[K_POT_LSB_V],
                     K[K_POT_ADC_REF_V], K[K_POT_INL_LSB], K[K_POT_FULL_SCALE], WI[WI_POT_CODES],
                     thermal_on, buf[TJ], W[W_THERMAL_FLAG_C], WI[WI_SLOT_ROW], WI[WI_SLOT_CH], I,
                     W[W_POT_FAULT_COUNTS])
    if control_isr_rows(0, RI.shape[1], t_ns, F, I, RF, RI, KX, KY, FOOT, FSM):
        return -1
    return drive_period(0, n_sub, K, W, WI, WB, BF, BB, P, S, buf, bbuf,
                        sense_noise * K[K_SENSE_NOISE_LSB], F, I, RF, RI)


@numba.njit(cache=True, inline="always")
def ankle_torques_through_drive_inertia(a, b, da, db, f0, f1, f2, f3, p, t_s, kp, drive_x, drive_y,
                                        j11, j12, j21, j22):
    """The posture plant's ankle torques (tau_x, tau_y) once the drive's reflected inertia J_r
    (joint space, 2 x 2) has taken its share of the drive torques.

    The actuators' rotors turn with the ankle angles r = (a - phi, b - theta), so the joint gets
    tau = tau_drive - J_r r''. For a given state r'' is affine in the ankle torque, r'' = r_eps +
    G tau (eq. 1-6 of sim.posture with the perturbation eps(t) of eq. 4-5 added to tau; G from the
    same equations), so tau = (I + J_r G)^-1 (tau_drive - J_r r_eps), solved within the step
    (implicit: stable however much heavier the rotors are than the light foot plate).
    a, b, da, db: leg angles and rates; f0..f3: corner forces (CCW from front-left); p: the eight
    perturbation constants; kp: PostureParams.kernel_params.
    """
    m_f, m, L, g = kp[0], kp[1], kp[2], kp[3]
    hl, hw, ix, iy = kp[6], kp[7], kp[8], kp[9]
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    fsum = f0 + f1 + f2 + f3
    my = hw * (f0 + f1 - f2 - f3)          # sum y_i F_i
    mx = hl * (f0 - f1 - f2 + f3)          # sum x_i F_i
    r2t = math.sqrt(2.0) * t_s
    ex = p[0] * math.cos(p[1] * t_s) + p[2] * math.sin(p[3] * r2t)   # eq. 4-5
    ey = p[4] * math.cos(p[5] * t_s) + p[6] * math.sin(p[7] * r2t)
    mll = m * L * L
    d = m_f + m * (ca * cb) ** 2
    r_z0 = fsum - (m_f + m) * g + m * L * (ca * cb * (da * da + db * db) - 2.0 * sa * sb * da * db)
    ra0 = m * g * L * sa + 2.0 * mll * sb * da * db
    rb0 = m * g * L * ca * sb - mll * sb * cb * da * da
    # z'' = z0 + zx tx + zy ty (the heave couples both torques into the pendulum's gravity)
    z0 = (r_z0 + (sa * ra0 + ca * sb * rb0) / L) / d
    zx, zy = (sa / cb) / (L * d), (ca * sb) / (L * d)
    # a'' and b'' (sim.posture.dynamics.accelerations, split into constant + torque parts)
    a0 = (m * L * (g + z0) * sa + 2.0 * mll * sb * da * db) / (mll * cb)
    b0 = (m * L * (g + z0) * ca * sb - mll * sb * cb * da * da) / mll
    ga_x = 1.0 / (mll * cb * cb) + sa * zx / (L * cb)
    ga_y = sa * zy / (L * cb)
    gb_x = ca * sb * zx / L
    gb_y = 1.0 / mll + ca * sb * zy / L
    if kp[13] != 0.0:   # foot held (analysis switch): no heave, no foot rotation
        a0 = (m * L * g * sa + 2.0 * mll * sb * da * db) / (mll * cb)
        b0 = (m * L * g * ca * sb - mll * sb * cb * da * da) / mll
        ga_x, ga_y, gb_x, gb_y = 1.0 / (mll * cb * cb), 0.0, 0.0, 1.0 / mll
        phi0, theta0, fx, fy = 0.0, 0.0, 0.0, 0.0
    else:
        phi0, theta0, fx, fy = my / ix, -mx / iy, -1.0 / ix, -1.0 / iy
    # relative accelerations r'' = r0 + G tau_total, tau_total = tau + eps
    g11, g12, g21, g22 = ga_x - fx, ga_y, gb_x, gb_y - fy
    r1 = a0 - phi0 + g11 * ex + g12 * ey
    r2 = b0 - theta0 + g21 * ex + g22 * ey
    m11 = 1.0 + j11 * g11 + j12 * g21
    m12 = j11 * g12 + j12 * g22
    m21 = j21 * g11 + j22 * g21
    m22 = 1.0 + j21 * g12 + j22 * g22
    v1 = drive_x - (j11 * r1 + j12 * r2)
    v2 = drive_y - (j21 * r1 + j22 * r2)
    det = m11 * m22 - m12 * m21
    return (m22 * v1 - m12 * v2) / det, (m11 * v2 - m21 * v1) / det


@numba.njit(cache=True)
def ankle_torques_rows(state, forces, pert, t_s, kp, drive, inertia, out):
    """``ankle_torques_through_drive_inertia`` for every posture robot: state (n, 10), corner
    forces (n, 4), perturbations (n, 8), drive torques (n, 2) (tau_x, tau_y), joint-space
    inertias (n, 2, 2); the ankle torques into ``out`` (n, 2)."""
    for i in range(state.shape[0]):
        out[i, 0], out[i, 1] = ankle_torques_through_drive_inertia(
            state[i, 3], state[i, 4], state[i, 8], state[i, 9], forces[i, 0], forces[i, 1],
            forces[i, 2], forces[i, 3], pert[i], t_s, kp, drive[i, 0], drive[i, 1],
            inertia[i, 0, 0], inertia[i, 0, 1], inertia[i, 1, 0], inertia[i, 1, 1])


# compiled in from other files: the actuator bank's step, the firmware's ISRs (sim.numba_cache)
# and the DBC, whose Status bits, modes and setpoint scales the firmware core compiles in as constants
_DBC = data_file(dbc.DEFAULT_DBC_PATH)
CACHE_SOURCES = (pdu_model._bank_numba, mcu_emulator.core, mcu_emulator.config, _DBC)
flush_if_sources_changed(compiled_in(globals()), CACHE_SOURCES, "hil_robot_fast.sources-sha256")
# the firmware core's own cache takes a constant from config.py (PWM_MAX_COUNTS) and the DBC's
flush_if_sources_changed(compiled_in(vars(mcu_emulator.core)), (mcu_emulator.config, _DBC),
                         "mcu_emulator_core.sources-sha256")
