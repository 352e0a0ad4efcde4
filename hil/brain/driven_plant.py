"""The posture plant as the HIL bench drives it, batched: evolution with the drive and sensors inside.

``DrivenPosturePlant`` has the interface of ``sim.posture.PosturePlant`` (``step(torques_nm (n, 2))``,
``corner_forces_n``, ``leg_angles_rad``, ``fallen``, ``t_s``, ``state``, ``perturbation``) but each
1 ms step reproduces what ``hil run`` does to a controller's torque command (hil/robot/wiring.py,
mcu_emulator/core.py, robot file hil/robots/posture_leg.toml), for n robots at once:

1. the CAN round trip: the command computed from the forces of tick k acts from tick k + 1 (the
   Corners frame leaves after the tick's plant step, the Setpoint arrives before the next ISR);
   the very first period the MCU is still booting (bridges braked), and it stays braked until a
   setpoint has arrived (``step(None)``: no setpoint this tick). Commands are packed as the
   DBC's 0.002 Nm raw values (clamped to +/- 60 Nm) and clamped by the firmware to its
   ``torque_limit_nm``;
2. the firmware's TORQUE mode (``mcu_emulator.core._control_law``): soft joint limits, the differential
   split (T_q1,2 = tau_pitch / 2 +- tau_roll / (2 k)), motor amps from the torque-per-amp table at
   the present q (read from the 12-bit pots: linearity bow, INL, 0.5 LSB noise), the current limit;
   overcurrent derating and its leaky-bucket fault, the thermal flag, the stuck-pot check;
3. ten 100 us sub-steps of the 10 kHz PI current loop (gains and anti-windup of
   ``ChannelTunables``, duty limit, sign-magnitude PWM in 10-bit counts) on the current-sense ADC
   (LMD18200 377 uA/A into 2 kOhm, 12-bit, INL, noise), with the LMD18200 + motor + gearbox +
   lead screw + lever of ``pdu_model`` (2n actuators in one ``ActuatorBank``'s parameter set);
4. the sub-step mean of the actuator torques mapped to the joints (tau = q_map^T tau_q), the
   drive's reflected inertia solved into the ankle torque implicitly
   (``PosturePlantAdapter._through_drive_inertia``, vectorised; inertia from the last tick's
   Jacobian, as the wiring does), one step of ``sim.posture``;
5. what the controller reads next: the corner forces through the 12-bit load cells
   (``sim.foot_sensor.LoadCellParams``: 0.061 N/count, input noise), the firmware's calibration
   and the DBC's 0.02 N packing. After ``reset`` it reads the boot Corners frame: the forces at
   t = 0, which the MCU samples at its boot tick as at every tick. A Brain whose controller also
   reads the ankle skips that frame (no JointState yet); ``run_episodes_driven`` does the same
   for such a controller (``step(None)``).

Two engines compute the same thing: ``"fused"`` (default) is one numba-compiled call per 1 ms for
all robots, with the equations of ``pdu_model._bank_numba.electrical``/``mechanics`` for the
actuators' common, linear path inlined (sub-step-invariant terms hoisted, divisions by constants
as products with reciprocals, the bridge's thermal model stepped once per tick on the tick's
losses); ``"bank"`` runs the same firmware kernels around
``ActuatorBank.step_inplace`` (2n actuators in one bank), which also takes the rare non-linear
path (bridge overcurrent trip at 10 A, thermal shutdown, lockout) through the scalar reference.
``fast_path_misses`` counts actuator sub-steps that needed that path (the fused engine uses the
linear formulas there). Not modelled: the pot rail fault (|angle| > 169 deg), bus errors, lost
frames, the watchdog (the Brain feeds it every tick).

Noise is counter-based: splitmix64 of a per-robot key, the step and the channel gives four 16-bit
uniforms whose centred, scaled sum is the (near-Gaussian, Irwin-Hall) unit noise of one ADC
sample. Each robot's key is a hash of ``seed`` and its perturbation row, so a robot gets the same
noise whatever batch it is in (n batched robots = n single runs, bit for bit) and every
individual meets the same noise on the same perturbation set (common random numbers).

Agreement with the full HIL (tests/integration/test_driven_plant_vs_hil.py): the same scripted
torque commands over 1.2 s give leg angles within 0.0005 deg (0.002 deg without sensor noise;
the leg swings 12 deg; the ideal plant with the same commands ends 47 deg away; measured
2026-12-16).
"""
from __future__ import annotations

import math

import numba
import numpy as np

import hil.brain.sensor
import hil.robot._fast
import sim.posture.params
from hil.brain.sensor import noise_keys, splitmix64   # the GA sensor path's hash and keys
from hil.numba_cache import compiled_in, flush_if_sources_changed
from hil.robot._fast import ankle_torques_through_drive_inertia
from mcu_emulator.protocol import JS_POS_DEG as JOINT_STATE_POSITION_DEG   # the DBC's JointState scale
from pdu_model import _bank_numba
from sim.posture import PostureParams, PosturePlant
import sim.posture.kernel
from sim.posture.kernel import posture_step_inplace

ENGINES = ("fused", "bank")

# rows of the per-actuator firmware float state
FW_INTEGRAL, FW_DUTY, FW_SCALE, FW_THETA, FW_CURRENT, FW_TARGET, FW_APPLIED = range(7)
FW_FLOAT_ROWS = 7
# rows of the per-actuator firmware int state
FI_PWM, FI_DIR, FI_BRAKE, FI_OC_SEEN, FI_OC_COUNT, FI_THERMAL, FI_STUCK, FI_LAST_POT, FI_POT, FI_SENSE = range(10)
FW_INT_ROWS = 10
# per-robot firmware state
# BRAKED: booting, or operational before the first setpoint (the firmware's MODE_OFF); bridges braked
MODE_BRAKED, MODE_TORQUE, MODE_FAULT = 0, 1, 2
# rows of the constant vector C (see DrivenPosturePlant._constants)
(C_K, C_PWM_PER_PCT, C_INV_PWM, C_APC, C_DT_I, C_OC_DERATE, C_THERMAL_DERATE, C_OC_TICKS,
 C_THERMAL_TICKS, C_STUCK_TICKS, C_STUCK_DUTY, C_THERMAL_FLAG_C, C_SUPPLY_V, C_SUB_S, C_DIVIDER,
 C_POT_MID, C_POT_TRAVEL, C_POT_LIN, C_POT_REF, C_ADC_LSB, C_ADC_REF, C_ADC_INL, C_ADC_NOISE,
 C_ADC_FS, C_R_SENSE, C_SENSE_LSB, C_SENSE_REF, C_SENSE_INL, C_SENSE_NOISE, C_SENSE_FS,
 C_LC_V_PER_N, C_LC_NOISE_V, C_LC_ZERO, C_LC_GAIN, C_LC_FULL, C_CAL_M, C_CAL_OFF, C_FOOT_Q,
 C_CMD_Q, C_CMD_DBC_MAX, C_NOISE_ON) = range(41)
# rows of the per-slot tunables T (2 slots: 0 = ankle pitch channel, 1 = ankle roll channel)
(T_TORQUE_LIMIT, T_POS_MIN, T_POS_MAX, T_CURRENT_LIMIT, T_KP, T_KI, T_DUTY_LIMIT, T_POT_ZERO,
 T_POT_DPC) = range(9)


# ----------------------------------------------------------------------------- compiled pieces
@numba.njit(cache=True, inline="always")
def _gauss(key, step, sid):
    """Unit-variance noise for (robot key, step, channel id): the sum of the four 16-bit uniforms
    of one splitmix64 hash, centred and scaled (Irwin-Hall, n = 4: near-Gaussian, |x| < 3.47)."""
    h = splitmix64(key + np.uint64(step * 64 + sid) * np.uint64(0xD1B54A32D192ED03))
    m = np.uint64(0xFFFF)
    total = (h & m) + ((h >> np.uint64(16)) & m) + ((h >> np.uint64(32)) & m) + (h >> np.uint64(48))
    return (float(total) + 2.0) * (1.0 / 65536.0) * 1.7320508075688772 - 2.0 * 1.7320508075688772


@numba.njit(cache=True, inline="always")
def _sin_pi(u):
    """sin(pi u) for u in [0, 1]: cos of pi (u - 1/2), Taylor to x^10 (error < 5e-7; it only
    bends the ADCs' 1-LSB INL bow, so < 1e-6 LSB)."""
    x = math.pi * (u - 0.5)
    x2 = x * x
    c = 1.0 / 3628800.0                   # 1/10!
    c = 1.0 / 40320.0 - x2 * c            # 1/8!
    c = 1.0 / 720.0 - x2 * c              # 1/6!
    c = 1.0 / 24.0 - x2 * c               # 1/4!
    c = 0.5 - x2 * c                      # 1/2!
    return 1.0 - x2 * c


@numba.njit(cache=True, inline="always")
def _adc(v, noise_lsb, lsb, ref, inl, fs):
    """pdu_model.sensors ADC (hil.robot._fast.adc_codes_into): clip, INL bow, noise, floor, clip."""
    if v > ref:
        v = ref
    elif v < 0.0:
        v = 0.0
    x = math.floor(v / lsb + inl * _sin_pi(v / ref) + noise_lsb)
    if x > fs:
        x = fs
    elif x < 0.0:
        x = 0.0
    return int(x)


@numba.njit(cache=True, inline="always")
def _kt_at(grid, values, slot, q):
    """TorquePerAmp.at on a uniform grid: linear interpolation, clamped ends (bisect_right)."""
    m = grid.shape[0]
    if q <= grid[0]:
        return values[slot, 0]
    if q >= grid[m - 1]:
        return values[slot, m - 1]
    # bisect_right on the uniform grid: a first guess from the spacing, then exact
    i = int((q - grid[0]) / (grid[1] - grid[0])) + 1
    if i < 1:
        i = 1
    elif i > m - 1:
        i = m - 1
    while i > 1 and q < grid[i - 1]:
        i -= 1
    while i < m - 1 and q >= grid[i]:
        i += 1
    x0, x1 = grid[i - 1], grid[i]
    return values[slot, i - 1] + (values[slot, i] - values[slot, i - 1]) * (q - x0) / (x1 - x0)


@numba.njit(cache=True, inline="always")
def _write_pwm(fw, fi, a, d, ppp):
    """mcu_emulator.core._write_channel: sign-magnitude, 10-bit counts."""
    fw[FW_APPLIED, a] = d
    if d >= 0.0:
        fi[FI_PWM, a] = int(d * ppp + 0.5)
        fi[FI_DIR, a] = 1
    else:
        fi[FI_PWM, a] = int(-d * ppp + 0.5)
        fi[FI_DIR, a] = 0
    fi[FI_BRAKE, a] = 0


@numba.njit(cache=True, inline="always")
def _brake(fw, fi, a):
    fi[FI_PWM, a] = 1023
    fi[FI_DIR, a] = 1
    fi[FI_BRAKE, a] = 1
    fw[FW_APPLIED, a] = 0.0


@numba.njit(cache=True, inline="always")
def _control_robot(i, state, pending, mode, fw, fi, tj, q, qd, keys, step, C, T, grid, kt_values):
    """Sampling at tick ``step`` and the 1 kHz control ISR of robot i's MCU (PWM registers in fi)."""
    k = C[C_K]
    ppp = C[C_PWM_PER_PCT]
    noise_on = C[C_NOISE_ON] != 0.0
    roll = state[i, 3] - state[i, 1]        # ankle angles: leg - foot (what the pots read)
    pitch = state[i, 4] - state[i, 2]
    q[2 * i] = k * roll + pitch             # actuator coordinates (rad), the wiring's q_map
    q[2 * i + 1] = -k * roll + pitch
    droll = state[i, 8] - state[i, 6]
    dpitch = state[i, 9] - state[i, 7]
    qd[2 * i] = k * droll + dpitch
    qd[2 * i + 1] = -k * droll + dpitch
    m = mode[i]
    for s in range(2):
        a = 2 * i + s
        ang = pitch if s == 0 else roll
        u = 0.5 + (ang - C[C_POT_MID]) / C[C_POT_TRAVEL]
        if u < 0.0:
            u = 0.0
        elif u > 1.0:
            u = 1.0
        w = 2.0 * u                     # sin(2 pi u) from sin(pi w), w in [0, 2]
        s2 = _sin_pi(w) if w <= 1.0 else -_sin_pi(w - 1.0)
        v = C[C_POT_REF] * (u + C[C_POT_LIN] * s2)
        nz = C[C_ADC_NOISE] * _gauss(keys[i], step, 4 + s) if noise_on else 0.0
        fi[FI_POT, a] = _adc(v, nz, C[C_ADC_LSB], C[C_ADC_REF], C[C_ADC_INL], C[C_ADC_FS])
    fault = False                     # the ISR samples in every mode, the boot tick included
    for s in range(2):
        a = 2 * i + s
        counts = fi[FI_POT, a]
        fw[FW_THETA, a] = (counts - T[T_POT_ZERO, s]) * T[T_POT_DPC, s]
        applied = fw[FW_APPLIED, a]
        if counts == fi[FI_LAST_POT, a] and (applied >= C[C_STUCK_DUTY] or applied <= -C[C_STUCK_DUTY]):
            fi[FI_STUCK, a] += 1
            if fi[FI_STUCK, a] >= C[C_STUCK_TICKS]:
                fault = True
        else:
            fi[FI_STUCK, a] = 0
        fi[FI_LAST_POT, a] = counts
        if step > 0 and tj[a] >= C[C_THERMAL_FLAG_C]:
            fi[FI_THERMAL, a] += 1
            if fi[FI_THERMAL, a] >= C[C_THERMAL_TICKS]:
                fault = True
        else:
            fi[FI_THERMAL, a] = 0
        if fi[FI_OC_SEEN, a]:
            fi[FI_OC_SEEN, a] = 0
            fi[FI_OC_COUNT, a] += 2
            if fi[FI_OC_COUNT, a] >= 2 * C[C_OC_TICKS]:
                fault = True
        elif fi[FI_OC_COUNT, a]:
            fi[FI_OC_COUNT, a] -= 1
            if fi[FI_OC_COUNT, a] == 0:
                fw[FW_SCALE, a] = 1.0
    if fault:
        mode[i] = MODE_FAULT
        m = MODE_FAULT
    if m != MODE_TORQUE:
        for s in range(2):
            _brake(fw, fi, 2 * i + s)
        return
    theta_p, theta_r = fw[FW_THETA, 2 * i], fw[FW_THETA, 2 * i + 1]
    # soft limits (mcu_emulator.core._limited_torque): no torque pushing further out
    tp = pending[i, 0]
    if (tp > 0.0 and theta_p >= T[T_POS_MAX, 0]) or (tp < 0.0 and theta_p <= T[T_POS_MIN, 0]):
        tp = 0.0
    tr = pending[i, 1]
    if (tr > 0.0 and theta_r >= T[T_POS_MAX, 1]) or (tr < 0.0 and theta_r <= T[T_POS_MIN, 1]):
        tr = 0.0
    for s in range(2):
        a = 2 * i + s
        limit = T[T_DUTY_LIMIT, s]
        if fi[FI_THERMAL, a]:
            limit *= C[C_THERMAL_DERATE]
        if s == 0:
            torque = 0.5 * tp + (0.5 / k) * tr
            qdeg = 1.0 * theta_p + k * theta_r
        else:
            torque = 0.5 * tp + (-0.5 / k) * tr
            qdeg = 1.0 * theta_p + -k * theta_r
        amps = torque / _kt_at(grid, kt_values, s, qdeg)
        cl = T[T_CURRENT_LIMIT, s]
        fw[FW_TARGET, a] = cl if amps > cl else -cl if amps < -cl else amps
        d = fw[FW_DUTY, a]
        d = limit if d > limit else -limit if d < -limit else d
        fw[FW_DUTY, a] = d
        _write_pwm(fw, fi, a, d * fw[FW_SCALE, a], ppp)


@numba.njit(cache=True)
def control_tick(state, pending, mode, fw, fi, tj, q, qd, keys, step, C, T, grid, kt_values,
                 duty, dir_b, brake):
    """``_control_robot`` for every robot, then the PWM registers as the first sub-step sees
    them (``duty`` 0..1, ``dir_b``, ``brake``)."""
    for i in range(state.shape[0]):
        _control_robot(i, state, pending, mode, fw, fi, tj, q, qd, keys, step, C, T, grid,
                       kt_values)
    inv = C[C_INV_PWM]
    for a in range(duty.shape[0]):
        duty[a] = fi[FI_PWM, a] * inv
        dir_b[a] = fi[FI_DIR, a] != 0
        brake[a] = fi[FI_BRAKE, a] != 0


@numba.njit(cache=True, inline="always")
def _current_actuator(i, s, sense_a, torque_mode, fw, fi, keys, step, sub, C, T):
    """Current-sense ADC and the 10 kHz current ISR of actuator s of robot i after sub-step ``sub``."""
    a = 2 * i + s
    nz = C[C_SENSE_NOISE] * _gauss(keys[i], step, 6 + 2 * sub + s) if C[C_NOISE_ON] != 0.0 else 0.0
    counts = _adc(sense_a * C[C_R_SENSE], nz, C[C_SENSE_LSB], C[C_SENSE_REF], C[C_SENSE_INL],
                  C[C_SENSE_FS])
    fi[FI_SENSE, a] = counts
    amps = counts * C[C_APC]
    cur = amps if fi[FI_DIR, a] else -amps
    fw[FW_CURRENT, a] = cur
    if amps > T[T_CURRENT_LIMIT, s]:
        fi[FI_OC_SEEN, a] = 1
        fw[FW_SCALE, a] = C[C_OC_DERATE]
    if not torque_mode:
        return
    _current_pi(fw, fi, a, s, cur, T, C[C_THERMAL_DERATE], C[C_DT_I], C[C_PWM_PER_PCT])


@numba.njit(cache=True, inline="always")
def _current_pi(fw, fi, a, s, cur, T, thermal_derate, dt_i, pwm_per_pct):
    """The firmware's torque-mode PI on the sensed current (mcu_emulator.core._current_loop_channel):
    anti-windup, duty limit (derated while the thermal flag is up), PWM registers."""
    limit = T[T_DUTY_LIMIT, s]
    if fi[FI_THERMAL, a] > 0:
        limit *= thermal_derate
    error = fw[FW_TARGET, a] - cur
    proportional = T[T_KP, s] * error
    integral = fw[FW_INTEGRAL, a]
    candidate = integral + T[T_KI, s] * error * dt_i
    if candidate > limit:
        candidate = limit
    elif candidate < -limit:
        candidate = -limit
    u = proportional + candidate
    if (u > limit and error > 0.0) or (u < -limit and error < 0.0):
        candidate = integral if -limit <= integral <= limit else (limit if integral > 0 else -limit)
        u = proportional + candidate
    if u > limit:
        u = limit
    elif u < -limit:
        u = -limit
    fw[FW_INTEGRAL, a] = candidate
    fw[FW_DUTY, a] = u
    _write_pwm(fw, fi, a, u * fw[FW_SCALE, a], pwm_per_pct)


@numba.njit(cache=True)
def current_tick(sense_a, mode, fw, fi, keys, step, sub, C, T, duty, dir_b, brake):
    """``_current_actuator`` for every actuator; the next sub-step's PWM registers."""
    for i in range(mode.shape[0]):
        torque_mode = mode[i] == MODE_TORQUE
        for s in range(2):
            _current_actuator(i, s, sense_a[2 * i + s], torque_mode, fw, fi, keys, step, sub, C, T)
    inv = C[C_INV_PWM]
    for a in range(duty.shape[0]):
        duty[a] = fi[FI_PWM, a] * inv
        dir_b[a] = fi[FI_DIR, a] != 0
        brake[a] = fi[FI_BRAKE, a] != 0


@numba.njit(cache=True, inline="always")
def _ankle_torques_robot(i, state, pert, kp, t_s, forces, tau_q, jac_prev, m_eq, torques, C):
    """Robot i's ankle torques: the sub-step mean of the actuator torques mapped to the joints,
    with the drive's reflected inertia solved in (as the wiring's PosturePlantAdapter does)."""
    k = C[C_K]
    inv_div = 1.0 / C[C_DIVIDER]
    t0 = tau_q[2 * i] * inv_div
    t1 = tau_q[2 * i + 1] * inv_div
    drive_x = k * t0 + (-k) * t1        # tau_roll  = k (tau_q1 - tau_q2)
    drive_y = 1.0 * t0 + 1.0 * t1       # tau_pitch = tau_q1 + tau_q2
    # reflected inertia sum_i J_i m_i m_i^T (rows (k, 1) and (-k, 1)), J_i = m_eq (dx/dq)^2
    j0 = m_eq[2 * i] * jac_prev[2 * i] * jac_prev[2 * i]
    j1 = m_eq[2 * i + 1] * jac_prev[2 * i + 1] * jac_prev[2 * i + 1]
    j11 = k * k * j0 + k * k * j1
    j12 = k * j0 - k * j1
    j22 = j0 + j1
    torques[i, 0], torques[i, 1] = ankle_torques_through_drive_inertia(
        state[i, 3], state[i, 4], state[i, 8], state[i, 9], forces[i, 0], forces[i, 1],
        forces[i, 2], forces[i, 3], pert[i], t_s, kp, drive_x, drive_y, j11, j12, j12, j22)


@numba.njit(cache=True)
def finish_tick(state, pert, kp, t_s, fallen, forces, tau_q, jac_prev, m_eq, torques, keys, step,
                C, readings):
    """Ankle torques of every robot, the plant step, and the load-cell path of the next reading
    (sampled at the end of the step = the next tick)."""
    for i in range(state.shape[0]):
        _ankle_torques_robot(i, state, pert, kp, t_s, forces, tau_q, jac_prev, m_eq, torques, C)
    posture_step_inplace(state, torques, pert, kp, t_s, fallen, forces)
    _readings(forces, keys, step, C, readings)


@numba.njit(cache=True)
def _readings(forces, keys, step, C, readings):
    n = forces.shape[0]
    noise_on = C[C_NOISE_ON] != 0.0
    fq = C[C_FOOT_Q]
    for i in range(n):
        for c in range(4):
            v = forces[i, c] * C[C_LC_V_PER_N]
            if noise_on:
                v += C[C_LC_NOISE_V] * _gauss(keys[i], step + 1, c)
            counts = np.rint(C[C_LC_ZERO] + v * C[C_LC_GAIN])
            counts = 0.0 if counts < 0.0 else C[C_LC_FULL] if counts > C[C_LC_FULL] else counts
            f_cal = counts * C[C_CAL_M] + C[C_CAL_OFF]
            raw = np.rint(f_cal / fq)
            raw = -32768.0 if raw < -32768.0 else 32767.0 if raw > 32767.0 else raw
            readings[i, c] = raw * fq


@numba.njit(cache=True)
def quantize_commands(torques, C, T, pending):
    """Brain -> DBC -> firmware: (tau_x, tau_y) -> setpoints (pitch, roll) in 0.002 Nm, clamped."""
    q = C[C_CMD_Q]
    hi = C[C_CMD_DBC_MAX]
    for i in range(torques.shape[0]):
        for s in range(2):
            v = torques[i, 1 - s]          # slot 0 pitch <- tau_y, slot 1 roll <- tau_x
            v = hi if v > hi else -hi if v < -hi else v
            v = np.rint(v / q) * q
            lim = min(hi, T[T_TORQUE_LIMIT, s])
            pending[i, s] = lim if v > lim else -lim if v < -lim else v


# rows of the per-slot actuator constants S (2 columns; from the bank's packed parameters)
(S_PHI0, S_D, S_R, S_POL, S_G, S_KT, S_INV_RTOT, S_TAU, S_OM1, S_OM2, S_RB, S_ILIM, S_KSENSE,
 S_INV_FPWM_L, S_UV_LO, S_UV_REL, S_TSD, S_TREL, S_IQ, S_TAMB, S_INV_CJ, S_TA, S_TB, S_TC,
 S_INV_TDET, S_ETAF, S_ETAB, S_INV_ETAB, S_FC, S_FS, S_VSTR, S_KST, S_CST, S_VISC,
 S_TA_TICK, S_TB_TICK, S_TC_TICK, S_INV_TDET_TICK) = range(38)
S_ROWS = 38


def slot_constants(P: np.ndarray, dt_s: float, tick_s: float) -> np.ndarray:
    """(S_ROWS, 2) per-slot constants for the fused kernel from ``ActuatorBank._P`` columns 0, 1
    (the sub-step-invariant parts of ``_bank_numba.electrical``, computed the same way)."""
    rows = dict(zip(_bank_numba.PARAM_ROWS, P[:, :2]))
    S = np.zeros((S_ROWS, 2))
    for s in range(2):
        g = {k: float(v[s]) for k, v in rows.items()}
        r_tot = g["r_m"] + g["r_b"]
        tau = g["l"] / r_tot
        xx = dt_s / tau
        a = dt_s / (g["c_j"] * g["r_jc"])
        b = dt_s / (g["c_c"] * g["r_jc"])
        c = dt_s / (g["c_c"] * g["r_ca"])
        ta = tick_s / (g["c_j"] * g["r_jc"])
        tb = tick_s / (g["c_c"] * g["r_jc"])
        tc = tick_s / (g["c_c"] * g["r_ca"])
        S[:, s] = [g["phi0"], g["d"], g["r"], g["pol"], g["g"], g["kt"], 1.0 / r_tot, tau,
                   -math.expm1(-xx), -math.expm1(-2.0 * xx), g["r_b"], g["i_lim"], g["k_sense"],
                   1.0 / (g["f_pwm"] * g["l"]), g["uv_lo"], g["uv_rel"], g["t_sd"], g["t_rel"],
                   g["i_q"], g["t_amb"], 1.0 / g["c_j"], a, b, c,
                   1.0 / ((1.0 + a) * (1.0 + b + c) - a * b), g["eta_f"], g["eta_b"],
                   1.0 / g["eta_b"] if g["eta_b"] != 0.0 else 0.0, g["fc"], g["fs"], g["vstr"],
                   g["k_st"], g["c_st"], g["visc"], ta, tb, tc, 1.0 / ((1.0 + ta) * (1.0 + tb + tc) - ta * tb)]
    return S


@numba.njit(cache=True)
def fused_tick(state, pert, kp, t_s, fallen, forces, pending, mode, fw, fi, keys, step, C, T,
               grid, kt_values, S, i0, tj, tc, tsd, uvlo, anchor, q, qd, tau_q, jac_prev,
               m_eq, torques, readings, G):
    """One 1 ms tick of every robot: control ISRs; ``divider`` sub-steps of every actuator's
    LMD18200/motor/screw (``_bank_numba.electrical`` + ``mechanics`` for sign-magnitude PWM, the
    sub-step-invariant terms hoisted into ``S`` and the per-tick geometry into ``G`` (6, 2n),
    divisions by constants as products with reciprocals) each followed by its current ISR; the
    ankle torques, the plant step and the readings. Sub-step-major over all actuators, so the
    independent actuators overlap in the CPU. Returns the actuator sub-steps outside the bank's
    linear (fast) path (computed with the linear formulas here; the "bank" engine takes them
    through the scalar reference)."""
    n = state.shape[0]
    na = 2 * n
    divider = int(C[C_DIVIDER])
    dt = C[C_SUB_S]
    inv_dt = 1.0 / dt
    inv = C[C_INV_PWM]
    vs = C[C_SUPPLY_V]
    noise_on = C[C_NOISE_ON] != 0.0
    noise_sense, r_sense, s_lsb, s_ref = C[C_SENSE_NOISE], C[C_R_SENSE], C[C_SENSE_LSB], C[C_SENSE_REF]
    s_inl, s_fs, apc, oc_derate = C[C_SENSE_INL], C[C_SENSE_FS], C[C_APC], C[C_OC_DERATE]
    inv_lsb, inv_ref = 1.0 / s_lsb, 1.0 / s_ref
    dt_i, ppp, th_derate = C[C_DT_I], C[C_PWM_PER_PCT], C[C_THERMAL_DERATE]
    for i in range(n):
        _control_robot(i, state, pending, mode, fw, fi, tj, q, qd, keys, step, C, T, grid,
                       kt_values)
        for s in range(2):
            a = 2 * i + s
            phi = q[a] + S[S_PHI0, s]
            dd, rr = S[S_D, s], S[S_R, s]
            x = math.sqrt(dd * dd + rr * rr - 2.0 * dd * rr * math.cos(phi))
            jac = dd * rr * math.sin(phi) / x
            v = jac * qd[a]
            xs = abs(v) / S[S_VSTR, s]
            G[0, a] = x
            G[1, a] = jac
            G[2, a] = v
            G[3, a] = S[S_KT, s] * (S[S_POL, s] * S[S_G, s] * v)       # back-EMF
            G[4, a] = S[S_FC, s] + (S[S_FS, s] - S[S_FC, s]) * math.exp(-xs * xs)   # dry friction
            tau_q[a] = 0.0
            G[5, a] = 0.0
    misses = 0
    for j in range(divider):
        for a in range(na):
            s = a & 1
            i = a >> 1
            x, jac, v, emf, dry = G[0, a], G[1, a], G[2, a], G[3, a], G[4, a]
            # --- electrical (LMD18200 sign-magnitude; _bank_numba.electrical)
            u = uvlo[a]
            if vs < S[S_UV_LO, s]:
                u = True
            elif vs >= S[S_UV_REL, s]:
                u = False
            uvlo[a] = u
            enabled = not (u or tsd[a])
            du = fi[FI_PWM, a] * inv
            brk = fi[FI_BRAKE, a] != 0
            s_on = 0.0 if brk else (1.0 if fi[FI_DIR, a] != 0 else -1.0)
            linear = (not brk) or du >= 1.0
            v_eff = vs * (du * s_on)
            ripple_pp = vs * abs(s_on) * du * (1.0 - du) * S[S_INV_FPWM_L, s]
            ripple2 = ripple_pp * ripple_pp * (1.0 / 12.0)
            tau = S[S_TAU, s]
            om1 = S[S_OM1, s]
            i_a = i0[a]
            i_inf = (v_eff - emf) * S[S_INV_RTOT, s]
            dl = i_a - i_inf
            ie = i_inf + dl * (1.0 - om1)
            qq = i_inf * dt + dl * tau * om1
            q2 = i_inf * i_inf * dt + 2.0 * i_inf * dl * tau * om1 + dl * dl * 0.5 * tau * S[S_OM2, s]
            if q2 < 0.0:
                q2 = 0.0
            i_lim = S[S_ILIM, s]
            if not (enabled and linear and abs(i_a) < i_lim and abs(ie) <= i_lim):
                misses += 1
            i_mean = qq * inv_dt
            loss = S[S_RB, s] * (q2 + ripple2 * dt) + S[S_IQ, s] * vs * dt
            sense = S[S_KSENSE, s] * (du * max(s_on * qq, 0.0)) * inv_dt
            G[5, a] += loss                 # the bridge's thermal step is once per tick
            i0[a] = ie
            # --- mechanics (hold set of the motor force, stick spring; _bank_numba.mechanics)
            fm = S[S_POL, s] * S[S_KT, s] * i_mean * S[S_G, s]
            a0 = anchor[a]
            if a0 != a0:
                a0 = x
            k_st, c_st = S[S_KST, s], S[S_CST, s]
            want = -k_st * (x - a0) - c_st * v
            f = want
            hold = True
            eta_f, eta_b = S[S_ETAF, s], S[S_ETAB, s]
            if eta_b > 0.0:
                aa = eta_f * fm
                bb = fm * S[S_INV_ETAB, s]
                lo = min(aa, bb) - dry
                hi = max(aa, bb) + dry
                if want < lo:
                    f, hold = lo, False
                elif want > hi:
                    f, hold = hi, False
            elif fm != 0.0:
                drive = eta_f * fm
                if eta_b < 0.0:
                    lock = fm / eta_b
                else:
                    lock = -math.copysign(math.inf, fm)
                if fm > 0.0:
                    if lock + dry < want < drive - dry:
                        f, hold = drive - dry, False
                else:
                    if drive + dry < want < lock - dry:
                        f, hold = drive + dry, False
            if not hold:
                a0 = x + (f + c_st * v) / k_st
            anchor[a] = a0
            tau_q[a] += (f - S[S_VISC, s] * v) * jac
            # --- current-sense ADC and the current ISR (_current_actuator)
            nz = noise_sense * _gauss(keys[i], step, 6 + 2 * j + s) if noise_on else 0.0
            vv = sense * r_sense
            if vv > s_ref:
                vv = s_ref
            elif vv < 0.0:
                vv = 0.0
            cf = math.floor(vv * inv_lsb + s_inl * _sin_pi(vv * inv_ref) + nz)
            cf = s_fs if cf > s_fs else 0.0 if cf < 0.0 else cf
            counts = int(cf)
            fi[FI_SENSE, a] = counts
            amps = counts * apc
            cur = amps if fi[FI_DIR, a] else -amps
            fw[FW_CURRENT, a] = cur
            if amps > T[T_CURRENT_LIMIT, s]:
                fi[FI_OC_SEEN, a] = 1
                fw[FW_SCALE, a] = oc_derate
            if mode[i] != MODE_TORQUE:
                continue
            _current_pi(fw, fi, a, s, cur, T, th_derate, dt_i, ppp)
    for a in range(na):
        # LMD18200 junction/case: the implicit step of _bank_numba.electrical over the whole tick
        # with the tick's mean loss (time constants 0.3 s and 64 s >> 1 ms)
        s = a & 1
        ta, tb, tcc = S[S_TA_TICK, s], S[S_TB_TICK, s], S[S_TC_TICK, s]
        rhs_j = tj[a] + G[5, a] * S[S_INV_CJ, s]
        rhs_c = tc[a] + tcc * S[S_TAMB, s]
        inv_det = S[S_INV_TDET_TICK, s]
        t_j = ((1.0 + tb + tcc) * rhs_j + ta * rhs_c) * inv_det
        tj[a] = t_j
        tc[a] = (tb * rhs_j + (1.0 + ta) * rhs_c) * inv_det
        sd = tsd[a]
        if t_j >= S[S_TSD, s]:
            sd = True
        elif sd and t_j <= S[S_TREL, s]:
            sd = False
        tsd[a] = sd
    for i in range(n):
        _ankle_torques_robot(i, state, pert, kp, t_s, forces, tau_q, jac_prev, m_eq, torques, C)
        jac_prev[2 * i] = G[1, 2 * i]
        jac_prev[2 * i + 1] = G[1, 2 * i + 1]
    posture_step_inplace(state, torques, pert, kp, t_s, fallen, forces)
    _readings(forces, keys, step, C, readings)
    return misses


# ----------------------------------------------------------------------------- the plant
def _f32(x: float) -> float:
    return float(np.float32(x))


class DrivenPosturePlant:
    """``n`` posture robots as the HIL drives them (see the module doc).

    DrivenPosturePlant(params=None, n=1, seed=0, *, perturbation=None, robot="posture_leg",
                       engine="fused", sensor_noise=True, leg_angles_rad=None)

    ``perturbation``: (n, 8) or (8,) eq. 4-5 constants, 0 for none, None: drawn from ``seed`` as
    ``PosturePlant`` draws them. ``seed`` also keys the sensor noise. ``robot``: robot file (or a
    ``RobotSpec``) with the posture plant and one MCU driving a differential ankle.
    ``step(torques_nm)`` takes the controller's (n, 2) (tau_x, tau_y) for the reading it was given
    (``corner_forces_n``); they act one tick later, through the firmware and the drive.
    """

    def __init__(self, params: PostureParams | None = None, n: int = 1, seed: int = 0, *,
                 perturbation=None, robot="posture_leg", engine: str = "fused",
                 sensor_noise: bool = True, leg_angles_rad=None) -> None:
        if params is None:
            params = PostureParams()
        if not isinstance(params, PostureParams):
            raise ValueError(f"params must be a PostureParams, got {type(params).__name__}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if not isinstance(sensor_noise, (bool, np.bool_)):
            raise ValueError(f"sensor_noise must be True or False, got {sensor_noise!r}")
        self._params = params
        self._n = int(n)
        self._seed = int(seed)
        self._engine = engine
        self._build_drive(robot, params, bool(sensor_noise))
        kwargs = {"perturbation": perturbation} if perturbation is not None else {}
        if leg_angles_rad is not None:
            kwargs["leg_angles_rad"] = leg_angles_rad
        # the ideal plant does validation, the perturbation draw and the static start state
        self._ideal = PosturePlant(params, n=self._n, seed=self._seed, **kwargs)
        self.reset_drive()

    # --- construction --------------------------------------------------------------------
    def _build_drive(self, robot, params: PostureParams, noise: bool) -> None:
        from mcu_emulator.config import ChannelTunables, FirmwareConfig
        from pdu_model import ActuatorBank, AdcParams, CurrentSenseParams, PotentiometerParams
        from sim.foot_sensor import LoadCellParams
        from hil.robot import load_robot_spec
        from hil.robot.spec import RobotSpec
        from mcu_emulator.protocol import FOOT_N, SETPOINT_RANGE, SETPOINT_SCALE

        try:
            spec = robot if isinstance(robot, RobotSpec) else load_robot_spec(robot)
        except (OSError, KeyError) as exc:
            raise ValueError(f"robot: {exc}") from None
        if spec.plant.kind != "posture" or len(spec.mcus) != 1:
            raise ValueError(f"robot {spec.name}: needs a posture plant and one MCU")
        mcu = spec.mcus[0]
        if len(mcu.channels) != 2 or len(mcu.differential) != 1:
            raise ValueError(f"robot {spec.name}: needs one MCU with a differential ankle pair (2 channels)")
        if abs(spec.plant.step_us * 1e-6 - params.dt_s) > 1e-12 or mcu.control_period_us != spec.plant.step_us:
            raise ValueError(f"params: dt_s {params.dt_s} differs from robot {spec.name}'s "
                             f"{spec.plant.step_us} us plant step / control period")
        pair = mcu.differential[0]
        names = [c.joint for c in mcu.channels]
        if names.index(pair.pitch) != 0 or names.index(pair.roll) != 1:
            raise ValueError(f"robot {spec.name}: channel 0 must be the pitch joint, 1 the roll joint")
        if [c.plant_joint for c in mcu.channels] != ["ankle_pitch", "ankle_roll"]:
            raise ValueError(f"robot {spec.name}: channels must drive ankle_pitch, ankle_roll")
        acts = [spec.actuators[c.actuator] for c in mcu.channels]
        self._act_params = acts
        self.spec = spec
        k = float(pair.roll_ratio)
        config = FirmwareConfig(n_channels=2, control_period_ns=mcu.control_period_us * 1000,
                                current_loop_divider=mcu.current_loop_divider)
        tun = [ChannelTunables(**c.tunables) for c in mcu.channels]
        T = np.zeros((9, 2))
        for s, t in enumerate(tun):
            T[:, s] = [_f32(t.torque_limit_nm), _f32(t.position_min_deg), _f32(t.position_max_deg),
                       _f32(t.current_limit_a), _f32(t.current_kp), _f32(t.current_ki),
                       _f32(t.duty_limit_pct), _f32(t.pot_zero_counts), _f32(t.pot_deg_per_count)]
        self._T = T
        grid = np.linspace(-60.0, 60.0, 25)     # the wiring's TorquePerAmp table (hil/robot/wiring.py)
        self._grid = grid
        self._kt_values = np.array([[abs(a.joint_torque_from_current_nm(1.0, math.radians(qd))) for qd in grid]
                                    for a in acts])
        pot, pot_adc, sense, lc = PotentiometerParams(), AdcParams(), CurrentSenseParams(), LoadCellParams()
        period = config.control_period_ns
        ticks = lambda ms: max(1, math.ceil(ms * 1_000_000 / period))  # noqa: E731  (firmware's rule)
        chain = lc.chain
        cpn, off = lc.counts_per_newton, lc.offset_counts
        if lc.sensitivity_ratio != (1.0,) * 4 or lc.zero_offset_v != (0.0,) * 4:
            raise ValueError("load cells: only the nominal cells are modelled")
        C = np.zeros(41)
        C[C_K] = k
        C[C_PWM_PER_PCT] = 1023 / 100.0
        C[C_INV_PWM] = 1.0 / 1023.0
        C[C_APC] = config.amps_per_current_count
        C[C_DT_I] = config.current_period_ns * 1e-9
        C[C_OC_DERATE] = config.overcurrent_derate
        C[C_THERMAL_DERATE] = config.thermal_derate
        C[C_OC_TICKS] = ticks(config.overcurrent_fault_ms)
        C[C_THERMAL_TICKS] = ticks(config.thermal_fault_ms)
        C[C_STUCK_TICKS] = ticks(config.pot_stuck_ms) if config.pot_stuck_ms > 0 else 1e18
        C[C_STUCK_DUTY] = config.pot_stuck_duty_pct
        C[C_THERMAL_FLAG_C] = acts[0].bridge.thermal_flag_c
        C[C_SUPPLY_V] = mcu.supply_v
        C[C_SUB_S] = (period // mcu.current_loop_divider) * 1e-9
        C[C_DIVIDER] = mcu.current_loop_divider
        C[C_POT_MID], C[C_POT_TRAVEL] = pot.angle_at_mid_rad, pot.electrical_travel_rad
        C[C_POT_LIN], C[C_POT_REF] = pot.linearity_error_fraction, pot.reference_v
        C[C_ADC_LSB], C[C_ADC_REF], C[C_ADC_INL] = pot_adc.lsb_v, pot_adc.reference_v, pot_adc.inl_lsb
        C[C_ADC_NOISE], C[C_ADC_FS] = pot_adc.noise_lsb_rms, float(pot_adc.full_scale_code)
        sa = sense.adc
        C[C_R_SENSE] = sense.sense_resistor_ohm
        C[C_SENSE_LSB], C[C_SENSE_REF], C[C_SENSE_INL] = sa.lsb_v, sa.reference_v, sa.inl_lsb
        C[C_SENSE_NOISE], C[C_SENSE_FS] = sa.noise_lsb_rms, float(sa.full_scale_code)
        C[C_LC_V_PER_N] = lc.bridge_v_per_newton
        C[C_LC_NOISE_V] = chain.input_noise_v_rms
        C[C_LC_ZERO], C[C_LC_GAIN] = chain.zero_counts, chain.counts_per_bridge_volt
        C[C_LC_FULL] = float(chain.adc_full_scale_counts)
        C[C_CAL_M], C[C_CAL_OFF] = 1.0 / cpn, -off / cpn      # the wiring's FootSensorConfig
        C[C_FOOT_Q] = FOOT_N                                   # DBC Corners: 0.02 N per raw
        C[C_CMD_Q] = SETPOINT_SCALE[3]                         # DBC Setpoint torque: 0.002 Nm
        C[C_CMD_DBC_MAX] = SETPOINT_RANGE[3]
        C[C_NOISE_ON] = 1.0 if noise else 0.0
        self._C = C
        na = 2 * self._n
        self._bank = ActuatorBank([acts[s % 2] for s in range(na)], backend="numba")
        if any(a.bridge.pwm_scheme.name != "SIGN_MAGNITUDE" for a in acts):
            raise ValueError(f"robot {spec.name}: the firmware drives sign-magnitude PWM")
        self._S = slot_constants(self._bank._P, C[C_SUB_S], C[C_SUB_S] * C[C_DIVIDER])
        self._m_eq = np.array([acts[s % 2].screw_equivalent_mass_kg for s in range(na)])
        self._jac0 = np.array([acts[s % 2].linkage.jacobian_m_per_rad(0.0) for s in range(na)])
        self._vs = np.full(na, float(mcu.supply_v))

    def reset_drive(self) -> None:
        """Back to t = 0 with the ideal plant's present start state: MCUs booting, drive at rest."""
        n, na = self._n, 2 * self._n
        ideal = self._ideal
        self._state = np.array(ideal.state)
        self._pert = np.ascontiguousarray(ideal.perturbation)
        self._fallen = np.array(ideal.fallen)
        self._forces = np.array(ideal.corner_forces_n)
        self._keys = noise_keys(self._pert, self._seed)   # per robot: seed and perturbation row
        self._readings = np.empty((n, 4))
        _readings(self._forces, self._keys, -1, self._C, self._readings)   # the boot tick's sample
        self._pending = np.zeros((n, 2))
        self._mode = np.zeros(n, np.int64)
        self._fw = np.zeros((FW_FLOAT_ROWS, na))
        self._fw[FW_SCALE] = 1.0
        self._fi = np.zeros((FW_INT_ROWS, na), np.int64)
        self._fi[FI_PWM] = 1023
        self._fi[FI_DIR] = 1
        self._fi[FI_BRAKE] = 1
        self._fi[FI_LAST_POT] = -1
        bs = self._bank.initial_state()
        self._bank_state = bs
        self._buf, self._bbuf = self._bank.new_buffers()
        self._q, self._qd = np.zeros(na), np.zeros(na)
        self._duty, self._dir, self._brake = np.zeros(na), np.zeros(na, bool), np.zeros(na, bool)
        self._tau_q = np.zeros(na)
        self._G = np.zeros((6, na))
        self._jac_prev = self._jac0.copy()
        self._torques = np.zeros((n, 2))
        # the Brain waits for the first JointState0 before its first step (hil.brain.runtime), so
        # the first reading is the pots at rest
        self._ankle_readings = self._pot_readings(self._state[:, 3:5] - self._state[:, 1:3])
        self._steps = 0
        self._t_s = 0.0
        self.fast_path_misses = 0

    def reset(self, seed=None, **kwargs) -> None:
        """As ``PosturePlant.reset`` (``perturbation``, ``leg_angles_rad``, ``state``, ...);
        ``seed`` also rekeys the sensor noise. Not after ``select`` (build a new plant)."""
        if self._ideal.n != self._n:
            raise ValueError("reset: this plant was cut down by select(); build a new one")
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
            self._seed = int(seed)
        self._ideal.reset(seed=seed, **kwargs)
        self.reset_drive()

    # --- stepping ------------------------------------------------------------------------
    def step(self, torques_nm) -> None:
        """Hand over the controller's (n, 2) ankle torques (tau_x, tau_y) for the present reading
        and advance every robot one tick (the previous command acts now, this one next tick).
        ``None``: the Brain sends no setpoint this tick (it waits for its first JointState);
        robots that have had no setpoint yet stay braked."""
        if torques_nm is None:
            self._advance(None)
            return
        try:
            cmd = np.array(torques_nm, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"torques_nm must be numeric with shape ({self._n}, 2)") from None
        if cmd.shape != (self._n, 2):
            raise ValueError(f"torques_nm must have shape ({self._n}, 2), got {cmd.shape}")
        if not np.isfinite(cmd).all():
            raise ValueError("torques_nm must be finite")
        new_pending = np.empty((self._n, 2))
        quantize_commands(cmd, self._C, self._T, new_pending)
        self._advance(new_pending)

    def _advance(self, new_pending) -> None:
        # the JointState frame of this tick carries the pots sampled now; it reaches the Brain
        # after the Corners frame it steps on, so the controller gets it one tick later
        self._ankle_readings = self._pot_readings(self._state[:, 3:5] - self._state[:, 1:3])
        bs = self._bank_state
        kp = self._params.kernel_params
        if self._engine == "fused":
            self.fast_path_misses += fused_tick(
                self._state, self._pert, kp, self._t_s, self._fallen, self._forces, self._pending,
                self._mode, self._fw, self._fi, self._keys, self._steps, self._C, self._T,
                self._grid, self._kt_values, self._S, bs.motor_current_a,
                bs.junction_temperature_c, bs.case_temperature_c, bs.thermal_shutdown,
                bs.undervoltage_lockout, bs.stick_anchor_m, self._q, self._qd, self._tau_q,
                self._jac_prev, self._m_eq, self._torques, self._readings, self._G)
        else:
            control_tick(self._state, self._pending, self._mode, self._fw, self._fi,
                         bs.junction_temperature_c, self._q, self._qd, self._keys, self._steps,
                         self._C, self._T, self._grid, self._kt_values, self._duty,
                         self._dir, self._brake)
            self._tau_q[:] = 0.0
            sub_s = self._C[C_SUB_S]
            for j in range(int(self._C[C_DIVIDER])):
                self._bank.step_inplace(bs, self._duty, self._dir, self._brake, self._vs, self._q,
                                        self._qd, sub_s, self._buf, self._bbuf)
                self.fast_path_misses += int((~self._bbuf[2]).sum())
                self._tau_q += self._buf[11]
                current_tick(self._buf[7], self._mode, self._fw, self._fi, self._keys, self._steps, j,
                             self._C, self._T, self._duty, self._dir, self._brake)
            finish_tick(self._state, self._pert, kp, self._t_s, self._fallen, self._forces,
                        self._tau_q, self._jac_prev, self._m_eq, self._torques, self._keys,
                        self._steps, self._C, self._readings)
            self._jac_prev[:] = self._buf[1]
        if new_pending is not None:
            self._pending = new_pending
            self._mode[self._mode == MODE_BRAKED] = MODE_TORQUE   # the setpoint sets the pair's mode
        self._steps += 1
        self._t_s = self._steps * self._params.dt_s

    def select(self, index) -> None:
        """Keep only robots ``index`` (e.g. those still up), in that order."""
        idx = np.asarray(index, dtype=np.int64)
        if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= self._n)):
            raise ValueError(f"index must be a 1-d array of robot indices in [0, {self._n})")
        slots = np.stack([2 * idx, 2 * idx + 1], axis=1).ravel()
        for name in ("_state", "_pert", "_fallen", "_forces", "_keys", "_readings", "_pending",
                     "_mode", "_torques", "_ankle_readings"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[idx]))
        for name in ("_fw", "_fi", "_buf", "_bbuf", "_G"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[:, slots]))
        for name in ("_q", "_qd", "_duty", "_dir", "_brake", "_tau_q", "_jac_prev", "_m_eq", "_vs"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[slots]))
        bs = self._bank_state
        from pdu_model.bank import BankState
        self._bank_state = BankState(**{f: np.ascontiguousarray(getattr(bs, f)[slots])
                                        for f in BankState.__dataclass_fields__})
        if self._engine == "bank":
            from pdu_model import ActuatorBank
            self._bank = ActuatorBank([self._act_params[s % 2] for s in range(slots.size)], backend="numba")
        self._n = int(idx.size)

    def _pot_readings(self, ankle_rad: np.ndarray) -> np.ndarray:
        """Ankle angles as the Brain reads them from JointState0: the pot's S-shaped linearity
        error (pdu_model.sensors.PotentiometerParams), the 12-bit ADC with its INL bow (no noise),
        the firmware's linear conversion and the DBC's 0.05 deg packing; rad."""
        from pdu_model import AdcParams, PotentiometerParams
        from mcu_emulator.config import ChannelTunables
        pot, adc, tun = PotentiometerParams(), AdcParams(), ChannelTunables()
        u = np.clip(0.5 + (ankle_rad - pot.angle_at_mid_rad) / pot.electrical_travel_rad, 0.0, 1.0)
        volts = pot.reference_v * (u + pot.linearity_error_fraction * np.sin(2.0 * np.pi * u))
        v = np.clip(volts, 0.0, adc.reference_v)
        counts = np.clip(np.floor(v / adc.lsb_v + adc.inl_lsb * np.sin(np.pi * v / adc.reference_v)),
                         0, adc.full_scale_code)
        deg = (counts - tun.pot_zero_counts) * tun.pot_deg_per_count
        return np.radians(np.round(deg / JOINT_STATE_POSITION_DEG) * JOINT_STATE_POSITION_DEG)

    # --- read-only outputs ---------------------------------------------------------------
    @property
    def ankle_readings_rad(self) -> np.ndarray:
        """(n, 2) ankle angles (about x, about y) as the Brain has them from the pots: the
        previous tick's JointState0 (at t = 0: the pots at rest)."""
        return _read_only(self._ankle_readings)

    @property
    def params(self) -> PostureParams:
        return self._params

    @property
    def n(self) -> int:
        return self._n

    @property
    def t_s(self) -> float:
        return self._t_s

    @property
    def state(self) -> np.ndarray:
        return _read_only(self._state)

    @property
    def perturbation(self) -> np.ndarray:
        return _read_only(self._pert)

    @property
    def corner_forces_n(self) -> np.ndarray:
        """(n, 4) what the controller reads: load-cell counts -> firmware calibration -> 0.02 N."""
        return _read_only(self._readings)

    @property
    def true_corner_forces_n(self) -> np.ndarray:
        """(n, 4) the model's corner forces now (no sensor path)."""
        return _read_only(self._forces)

    @property
    def leg_angles_rad(self) -> np.ndarray:
        return _read_only(self._state[:, 3:5])

    @property
    def fallen(self) -> np.ndarray:
        return _read_only(self._fallen)

    @property
    def joint_torques_nm(self) -> np.ndarray:
        """(n, 2) ankle torques (tau_x, tau_y) the last step applied (after the inertia solve)."""
        return _read_only(self._torques)

    @property
    def motor_currents_a(self) -> np.ndarray:
        """(n, 2) motor currents of the (pitch-channel, roll-channel) actuators, end of the step."""
        return _read_only(self._bank_state.motor_current_a.reshape(self._n, 2))

    @property
    def mcu_faulted(self) -> np.ndarray:
        """(n,) True where the firmware latched a fault (overcurrent, thermal, stuck pot): braked."""
        return _read_only(self._mode == MODE_FAULT)


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


def run_episodes_driven(controller, perturbations: np.ndarray, params: PostureParams, episode,
                        seed: int = 0, engine: str = "fused") -> tuple[np.ndarray, np.ndarray, int]:
    """``hil.brain.evaluate.run_episodes_numpy`` on the driven plant: one network per robot
    (``n = len(perturbations)``; robots that fall leave the batch), the same fitness integrand.
    ``seed`` keys the sensor noise. Returns ``(score (n,), fall_time_s (n,), robot_steps)``."""
    from hil.brain.fitness import deviation_rad
    if episode.sensor_model:
        raise ValueError("episode: the driven plant has its own sensor path; input_delay_steps, "
                         "force_noise_n and force_quantum_n must be 0")
    pert = np.ascontiguousarray(perturbations, dtype=float)
    if pert.ndim != 2 or pert.shape[1] != 8:
        raise ValueError(f"perturbations: expected shape (n, 8), got {pert.shape}")
    n = pert.shape[0]
    dt = params.dt_s
    d_ref = np.radians(episode.deviation_ref_deg)
    target = params.target_leg_angles_rad
    plant = DrivenPosturePlant(params, n, seed, perturbation=pert, engine=engine)
    controller.reset(n)
    ids = np.arange(n)
    score = np.zeros(n)
    fall_time = np.full(n, np.inf)
    robot_steps = 0
    ankle = getattr(controller, "n_inputs", 4) == 6     # forces + ankle pots (champion schema 2)
    for s in range(episode.steps(params)):
        if ankle and s == 0:
            # hil.brain.runtime: the boot Corners frame comes before any JointState, so a Brain
            # that reads the pots skips it and sends its first setpoint on the next tick's
            plant.step(None)
        else:
            x = np.hstack([plant.corner_forces_n, plant.ankle_readings_rad]) if ankle else plant.corner_forces_n
            plant.step(controller.step(x, dt))
        robot_steps += ids.size
        fallen = plant.fallen
        up = ~fallen
        score[ids[up]] += dt * d_ref / (d_ref + deviation_rad(plant.state[up, 3:5], target))
        if fallen.any():
            fall_time[ids[fallen]] = (s + 1) * dt
            keep = np.flatnonzero(up)
            ids = ids[keep]
            if ids.size == 0:
                break
            plant.select(keep)
            controller = controller.select(keep)
    return score / episode.episode_s, fall_time, robot_steps


def evaluate_driven(arch, genomes: np.ndarray, perturbations: np.ndarray, episode,
                    params: PostureParams | None = None, seed: int = 0):
    """Score genomes (P, L) on perturbation sets (K, 8) on the driven plant, robot ``i * K + k``
    = individual i on set k (as ``hil.brain.evaluate.evaluate_chunk``). Returns an
    ``EpisodeResult``."""
    from hil.brain.evaluate import EpisodeResult
    params = PostureParams() if params is None else params
    genomes = arch.validate(genomes)
    perturbations = np.asarray(perturbations, dtype=float)
    if perturbations.ndim != 2 or perturbations.shape[1] != 8:
        raise ValueError(f"perturbations: expected shape (K, 8), got {perturbations.shape}")
    p, k = genomes.shape[0], perturbations.shape[0]
    controller = arch.controller(np.repeat(genomes, k, axis=0))
    score, fall, steps = run_episodes_driven(controller, np.tile(perturbations, (p, 1)), params,
                                             episode, seed)
    return EpisodeResult(score.reshape(p, k), fall.reshape(p, k), steps)


# compiled in from other files: the bank, the plant kernel, the ankle solve, splitmix64 (hil.numba_cache)
CACHE_SOURCES = (_bank_numba, sim.posture.kernel, sim.posture.params, hil.robot._fast, hil.brain.sensor)
flush_if_sources_changed(compiled_in(globals()), CACHE_SOURCES, "hil_brain_driven_plant.sources-sha256")
