"""Optional compiled kernels for `ActuatorBank(backend="numba")`.

The same equations as the numpy path in bank.py (and the scalar reference in lmd18200.py /
actuator.py), written as loops over actuators and compiled by numba. Imported only when that
backend is asked for; the common case is computed here, the rare path (all-off phases, lockout,
shutdown, overcurrent events) still goes to the scalar `bridge_step`.

A step is split by what its terms depend on, each computed as seldom as it can be with the very
same floating-point operations (so the split changes no result bit):

- ``substep_constants``: per actuator and sub-step length dt (the RL time constant and its decay
  factors, the thermal network's implicit-Euler coefficients), recomputed only when dt changes;
- ``kinematics``: per joint angle and rate (the linkage, the motor speed and back-EMF, the screw's
  dry friction), once per control period when the joints are held over its sub-steps;
- ``substep_inplace``: the bridge, the winding, the heat and the transmission of one sub-step.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# rows of the packed parameter matrix P (shape (len(PARAM_ROWS), m)), built by bank.py: one column
# per distinct parameter set (a batch of identical robots has a few), PI[k] the column of actuator k
# (the parameters' share of the kernels' working set does not grow with the batch)
PARAM_ROWS = ('phi0', 'd', 'r', 'pol', 'g', 'kt', 'r_m', 'l', 'r_b', 'i_lim', 'k_sense', 'f_pwm', 'lap', 'uv_lo', 'uv_rel', 't_sd', 't_rel', 'i_q', 't_amb', 'c_j', 'c_c', 'r_jc', 'r_ca', 'eta_f', 'eta_b', 'fc', 'fs', 'vstr', 'k_st', 'c_st', 'visc')
(PHI0, D, R, POL, G, KT, R_M, L, R_B, I_LIM, K_SENSE, F_PWM, LAP, UV_LO, UV_REL, T_SD, T_REL, I_Q, T_AMB,
 C_J, C_C, R_JC, R_CA, ETA_F, ETA_B, FC, FS, VSTR, K_ST, C_ST, VISC) = range(len(PARAM_ROWS))
# rows of the sub-step constants S (shape (S_ROWS, m), P's columns); row S_DT holds their dt
(S_DT, S_R_TOT, S_TAU, S_OM1, S_OM2, S_DECAY, S_RIPPLE_DEN, S_A, S_B, S_C, S_1BC, S_1A, S_C_AMB,
 S_DET) = range(14)
S_ROWS = 14
# rows of the work arrays out (floats) and outb (bools): bank.BANK_ROWS, bank.BANK_FLAG_ROWS
(X, JAC, V, MS, EMF, I_END, I_MEAN, SENSE, SUPPLY_E, TJ, TC, TORQUE, FORCE, FM, DRY, ANCHOR) = range(16)
TSD, UVLO, FAST, HOLDING = range(4)
# Rows are indexed as P[ROW, p] rather than unpacked into row views: each view costs numba a
# reference-count round trip, ~0.5 us per call of ``electrical``, more than two actuators' maths.


def new_substep_constants(m: int) -> np.ndarray:
    """An (S_ROWS, m) array for ``substep_constants``, made for no dt yet (S_DT row NaN)."""
    return np.full((S_ROWS, m), np.nan)


@numba.njit(cache=True)
def substep_constants(P, dt, S):
    """The terms of a sub-step that depend only on the parameters and dt, into S (unless S already
    holds them for this dt): r_tot = R_m + R_b, tau = L / r_tot, 1 - e^(-dt/tau), 1 - e^(-2 dt/tau),
    the ripple's f_pwm L, and the thermal network's a, b, c (dt / (C R)) and determinant."""
    if S[S_DT, 0] == dt:
        return
    for k in range(S.shape[1]):
        r_tot = P[R_M, k] + P[R_B, k]
        tau = P[L, k] / r_tot
        xx = dt / tau
        om1 = -math.expm1(-xx)
        a = dt / (P[C_J, k] * P[R_JC, k])
        b = dt / (P[C_C, k] * P[R_JC, k])
        c = dt / (P[C_C, k] * P[R_CA, k])
        S[S_DT, k] = dt
        S[S_R_TOT, k] = r_tot
        S[S_TAU, k] = tau
        S[S_OM1, k] = om1
        S[S_OM2, k] = -math.expm1(-2.0 * xx)
        S[S_DECAY, k] = 1.0 - om1
        S[S_RIPPLE_DEN, k] = P[F_PWM, k] * P[L, k]
        S[S_A, k] = a
        S[S_B, k] = b
        S[S_C, k] = c
        S[S_1BC, k] = 1.0 + b + c
        S[S_1A, k] = 1.0 + a
        S[S_C_AMB, k] = c * P[T_AMB, k]
        S[S_DET, k] = (1.0 + a) * (1.0 + b + c) - a * b


@numba.njit(cache=True)
def kinematics(theta, omega, P, PI, out):
    """The linkage at the joint angle and rate (screw length, dx/dtheta, screw speed), the motor
    speed and back-EMF, and the screw's Stribeck dry friction at that speed, into ``out``."""
    for k in range(theta.shape[0]):
        p = PI[k]
        phi = theta[k] + P[PHI0, p]
        dd, rr = P[D, p], P[R, p]
        x = math.sqrt(dd * dd + rr * rr - 2.0 * dd * rr * math.cos(phi))
        jac = dd * rr * math.sin(phi) / x
        v = jac * omega[k]
        ms = P[POL, p] * P[G, p] * v
        out[X, k] = x
        out[JAC, k] = jac
        out[V, k] = v
        out[MS, k] = ms
        out[EMF, k] = P[KT, p] * ms
        xs = abs(v) / P[VSTR, p]
        out[DRY, k] = P[FC, p] + (P[FS, p] - P[FC, p]) * math.exp(-xs * xs)


@numba.njit(cache=True)
def electrical_substep(duty, dir_b, brake, vs, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P, PI, S, out,
                       outb):
    """The bridge, winding and heat of every actuator over one sub-step (``kinematics`` and
    ``substep_constants`` done; nothing committed); returns whether all are on the fast path.
    (A loop body of its own: written as an inlined per-actuator function it ran ~3x slower.)"""
    all_fast = True
    for k in range(duty.shape[0]):
        p = PI[k]
        emf = out[EMF, k]
        u = uvlo0[k]
        if vs[k] < P[UV_LO, p]:
            u = True
        elif vs[k] >= P[UV_REL, p]:
            u = False
        outb[UVLO, k] = u
        enabled = not (u or tsd0[k])
        du = duty[k]
        if P[LAP, p] != 0.0:
            s_on = 0.0 if brake[k] else 1.0
            s_off = 0.0 if brake[k] else -1.0
            linear = True
        else:
            s_on = 0.0 if brake[k] else (1.0 if dir_b[k] else -1.0)
            s_off = 0.0
            linear = (not brake[k]) or du >= 1.0
        v_eff = vs[k] * (du * s_on + (1.0 - du) * s_off)
        ripple_pp = vs[k] * abs(s_on - s_off) * du * (1.0 - du) / S[S_RIPPLE_DEN, p]
        ripple2 = ripple_pp * ripple_pp / 12.0
        r_tot = S[S_R_TOT, p]
        tau = S[S_TAU, p]
        i_inf = (v_eff - emf) / r_tot
        dl = i0[k] - i_inf
        om1 = S[S_OM1, p]
        ie = i_inf + dl * S[S_DECAY, p]
        q = i_inf * dt + dl * tau * om1
        q2 = i_inf * i_inf * dt + 2.0 * i_inf * dl * tau * om1 + dl * dl * 0.5 * tau * S[S_OM2, p]
        if q2 < 0.0:
            q2 = 0.0
        ok = (enabled and ocoff[k] == 0.0 and linear and abs(i0[k]) < P[I_LIM, p]
              and abs(ie) <= P[I_LIM, p])
        outb[FAST, k] = ok
        out[I_END, k] = ie
        out[I_MEAN, k] = q / dt
        rq2 = ripple2 * dt
        qe = P[I_Q, p] * vs[k] * dt
        out[SUPPLY_E, k] = v_eff * q + r_tot * rq2 + qe
        loss = P[R_B, p] * (q2 + rq2) + qe
        out[SENSE, k] = P[K_SENSE, p] * (du * max(s_on * q, 0.0) + (1.0 - du) * max(s_off * q, 0.0)) / dt
        power = loss / dt
        # the junction / case network by implicit Euler (lmd18200.py)
        rhs_j = tj0[k] + dt * power / P[C_J, p]
        rhs_c = tc0[k] + S[S_C_AMB, p]
        det = S[S_DET, p]
        t_j = (S[S_1BC, p] * rhs_j + S[S_A, p] * rhs_c) / det
        out[TJ, k] = t_j
        out[TC, k] = (S[S_B, p] * rhs_j + S[S_1A, p] * rhs_c) / det
        sd = tsd0[k]
        if t_j >= P[T_SD, p]:
            sd = True
        elif sd and t_j <= P[T_REL, p]:
            sd = False
        outb[TSD, k] = sd
        if not ok:
            all_fast = False
    return all_fast


@numba.njit(cache=True)
def mechanics(anchor0, P, PI, out, outb):
    """The transmission of every actuator on ``out``'s electrical results (nothing committed):
    motor force, the hold cone, the stick spring (actuator.py)."""
    for k in range(out.shape[1]):
        p = PI[k]
        fm = P[POL, p] * P[KT, p] * out[I_MEAN, k] * P[G, p]
        dry = out[DRY, k]
        a0 = anchor0[k]
        if a0 != a0:
            a0 = out[X, k]
        want = -P[K_ST, p] * (out[X, k] - a0) - P[C_ST, p] * out[V, k]
        f = want
        hold = True
        if P[ETA_B, p] > 0.0:
            aa = P[ETA_F, p] * fm
            bb = fm / P[ETA_B, p]
            lo = min(aa, bb) - dry
            hi = max(aa, bb) + dry
            if want < lo:
                f, hold = lo, False
            elif want > hi:
                f, hold = hi, False
        elif fm != 0.0:
            drive = P[ETA_F, p] * fm
            if P[ETA_B, p] < 0.0:
                lock = fm / P[ETA_B, p]
            else:
                lock = -math.copysign(math.inf, fm)
            if fm > 0.0:
                if lock + dry < want < drive - dry:
                    f, hold = drive - dry, False
            else:
                if drive + dry < want < lock - dry:
                    f, hold = drive + dry, False
        if not hold:
            a0 = out[X, k] + (f + P[C_ST, p] * out[V, k]) / P[K_ST, p]
        out[ANCHOR, k] = a0
        outb[HOLDING, k] = hold
        ft = f - P[VISC, p] * out[V, k]
        out[FORCE, k] = ft
        out[TORQUE, k] = ft * out[JAC, k]
        out[FM, k] = fm


@numba.njit(cache=True)
def electrical(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P, PI,
               S, out, outb):
    """``kinematics`` and the bridge, winding and heat of every actuator (nothing committed)."""
    substep_constants(P, dt, S)
    kinematics(theta, omega, P, PI, out)
    electrical_substep(duty, dir_b, brake, vs, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P, PI, S, out, outb)


@numba.njit(cache=True)
def substep_inplace(duty, dir_b, brake, vs, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, anchor0, P, PI,
                    S, out, outb):
    """One sub-step on the joints ``kinematics`` last put in ``out``, the new state written back
    into the state arrays. Returns False (nothing committed, ``out`` holds the electrical
    results) when an actuator needs the scalar reference path (``outb[FAST]`` false somewhere);
    the caller finishes that step."""
    substep_constants(P, dt, S)
    if not electrical_substep(duty, dir_b, brake, vs, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P, PI, S,
                              out, outb):
        return False
    mechanics(anchor0, P, PI, out, outb)
    n = duty.shape[0]
    for k in range(n):
        i0[k] = out[I_END, k]
        tj0[k] = out[TJ, k]
        tc0[k] = out[TC, k]
        tsd0[k] = outb[TSD, k]
        uvlo0[k] = outb[UVLO, k]
        anchor0[k] = out[ANCHOR, k]
    return True


@numba.njit(cache=True)
def step_inplace(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff,
                 anchor0, P, PI, S, out, outb):
    """``kinematics`` + ``substep_inplace``: a whole step at joint angles ``theta``, rates ``omega``."""
    kinematics(theta, omega, P, PI, out)
    return substep_inplace(duty, dir_b, brake, vs, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, anchor0, P,
                           PI, S, out, outb)
