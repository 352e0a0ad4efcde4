"""Optional compiled kernels for `ActuatorBank(backend="numba")`.

The same equations as the numpy path in bank.py (and the scalar reference in lmd18200.py /
actuator.py), written as loops over actuators and compiled by numba. Imported only when that
backend is asked for; the common case is computed here, the rare path (all-off phases, lockout,
shutdown, overcurrent events) still goes to the scalar `bridge_step`.
"""

from __future__ import annotations

import math

import numba

# rows of the packed parameter matrix P (shape (len(PARAM_ROWS), n)), built by bank.py
PARAM_ROWS = ('phi0', 'd', 'r', 'pol', 'g', 'kt', 'r_m', 'l', 'r_b', 'i_lim', 'k_sense', 'f_pwm', 'lap', 'uv_lo', 'uv_rel', 't_sd', 't_rel', 'i_q', 't_amb', 'c_j', 'c_c', 'r_jc', 'r_ca', 'eta_f', 'eta_b', 'fc', 'fs', 'vstr', 'k_st', 'c_st', 'visc')
(PHI0, D, R, POL, G, KT, R_M, L, R_B, I_LIM, K_SENSE, F_PWM, LAP, UV_LO, UV_REL, T_SD, T_REL, I_Q, T_AMB,
 C_J, C_C, R_JC, R_CA, ETA_F, ETA_B, FC, FS, VSTR, K_ST, C_ST, VISC) = range(len(PARAM_ROWS))
# rows of the work arrays out (floats) and outb (bools): bank.BANK_ROWS, bank.BANK_FLAG_ROWS
(X, JAC, V, MS, EMF, I_END, I_MEAN, SENSE, SUPPLY_E, TJ, TC, TORQUE, FORCE, FM, DRY, ANCHOR) = range(16)
TSD, UVLO, FAST, HOLDING = range(4)
# Rows are indexed as P[ROW, k] rather than unpacked into row views: each view costs numba a
# reference-count round trip, ~0.5 us per call of ``electrical``, more than two actuators' maths.


@numba.njit(cache=True)
def electrical(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P,
               out, outb):
    n = duty.shape[0]
    for k in range(n):
        phi = theta[k] + P[PHI0, k]
        dd, rr = P[D, k], P[R, k]
        x = math.sqrt(dd * dd + rr * rr - 2.0 * dd * rr * math.cos(phi))
        jac = dd * rr * math.sin(phi) / x
        v = jac * omega[k]
        ms = P[POL, k] * P[G, k] * v
        emf = P[KT, k] * ms
        out[X, k] = x
        out[JAC, k] = jac
        out[V, k] = v
        out[MS, k] = ms
        out[EMF, k] = emf
        u = uvlo0[k]
        if vs[k] < P[UV_LO, k]:
            u = True
        elif vs[k] >= P[UV_REL, k]:
            u = False
        outb[UVLO, k] = u
        enabled = not (u or tsd0[k])
        du = duty[k]
        if P[LAP, k] != 0.0:
            s_on = 0.0 if brake[k] else 1.0
            s_off = 0.0 if brake[k] else -1.0
            linear = True
        else:
            s_on = 0.0 if brake[k] else (1.0 if dir_b[k] else -1.0)
            s_off = 0.0
            linear = (not brake[k]) or du >= 1.0
        v_eff = vs[k] * (du * s_on + (1.0 - du) * s_off)
        ripple_pp = vs[k] * abs(s_on - s_off) * du * (1.0 - du) / (P[F_PWM, k] * P[L, k])
        ripple2 = ripple_pp * ripple_pp / 12.0
        r_tot = P[R_M, k] + P[R_B, k]
        tau = P[L, k] / r_tot
        i_inf = (v_eff - emf) / r_tot
        dl = i0[k] - i_inf
        xx = dt / tau
        om1 = -math.expm1(-xx)
        om2 = -math.expm1(-2.0 * xx)
        ie = i_inf + dl * (1.0 - om1)
        q = i_inf * dt + dl * tau * om1
        q2 = i_inf * i_inf * dt + 2.0 * i_inf * dl * tau * om1 + dl * dl * 0.5 * tau * om2
        if q2 < 0.0:
            q2 = 0.0
        ok = (enabled and ocoff[k] == 0.0 and linear and abs(i0[k]) < P[I_LIM, k]
              and abs(ie) <= P[I_LIM, k])
        outb[FAST, k] = ok
        out[I_END, k] = ie
        out[I_MEAN, k] = q / dt
        rq2 = ripple2 * dt
        qe = P[I_Q, k] * vs[k] * dt
        out[SUPPLY_E, k] = v_eff * q + r_tot * rq2 + qe
        loss = P[R_B, k] * (q2 + rq2) + qe
        out[SENSE, k] = P[K_SENSE, k] * (du * max(s_on * q, 0.0) + (1.0 - du) * max(s_off * q, 0.0)) / dt
        power = loss / dt
        a = dt / (P[C_J, k] * P[R_JC, k])
        b = dt / (P[C_C, k] * P[R_JC, k])
        c = dt / (P[C_C, k] * P[R_CA, k])
        rhs_j = tj0[k] + dt * power / P[C_J, k]
        rhs_c = tc0[k] + c * P[T_AMB, k]
        det = (1.0 + a) * (1.0 + b + c) - a * b
        t_j = ((1.0 + b + c) * rhs_j + a * rhs_c) / det
        out[TJ, k] = t_j
        out[TC, k] = (b * rhs_j + (1.0 + a) * rhs_c) / det
        sd = tsd0[k]
        if t_j >= P[T_SD, k]:
            sd = True
        elif sd and t_j <= P[T_REL, k]:
            sd = False
        outb[TSD, k] = sd


@numba.njit(cache=True)
def mechanics(anchor0, P, out, outb):
    n = out.shape[1]
    for k in range(n):
        fm = P[POL, k] * P[KT, k] * out[I_MEAN, k] * P[G, k]
        xs = abs(out[V, k]) / P[VSTR, k]
        dry = P[FC, k] + (P[FS, k] - P[FC, k]) * math.exp(-xs * xs)
        a0 = anchor0[k]
        if a0 != a0:
            a0 = out[X, k]
        want = -P[K_ST, k] * (out[X, k] - a0) - P[C_ST, k] * out[V, k]
        f = want
        hold = True
        if P[ETA_B, k] > 0.0:
            aa = P[ETA_F, k] * fm
            bb = fm / P[ETA_B, k]
            lo = min(aa, bb) - dry
            hi = max(aa, bb) + dry
            if want < lo:
                f, hold = lo, False
            elif want > hi:
                f, hold = hi, False
        elif fm != 0.0:
            drive = P[ETA_F, k] * fm
            if P[ETA_B, k] < 0.0:
                lock = fm / P[ETA_B, k]
            else:
                lock = -math.copysign(math.inf, fm)
            if fm > 0.0:
                if lock + dry < want < drive - dry:
                    f, hold = drive - dry, False
            else:
                if drive + dry < want < lock - dry:
                    f, hold = drive + dry, False
        if not hold:
            a0 = out[X, k] + (f + P[C_ST, k] * out[V, k]) / P[K_ST, k]
        out[ANCHOR, k] = a0
        outb[HOLDING, k] = hold
        ft = f - P[VISC, k] * out[V, k]
        out[FORCE, k] = ft
        out[TORQUE, k] = ft * out[JAC, k]
        out[FM, k] = fm
        out[DRY, k] = dry


@numba.njit(cache=True)
def step_inplace(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff,
                 anchor0, P, out, outb):
    """electrical + mechanics with the new state written back into the state arrays.

    Returns False (nothing committed, ``out`` holds the electrical results) when an actuator
    needs the scalar reference path (``outb[FAST]`` false somewhere); the caller finishes that step.
    """
    electrical(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P,
               out, outb)
    n = duty.shape[0]
    for k in range(n):
        if not outb[FAST, k]:
            return False
    mechanics(anchor0, P, out, outb)
    for k in range(n):
        i0[k] = out[I_END, k]
        tj0[k] = out[TJ, k]
        tc0[k] = out[TC, k]
        tsd0[k] = outb[TSD, k]
        uvlo0[k] = outb[UVLO, k]
        anchor0[k] = out[ANCHOR, k]
    return True
