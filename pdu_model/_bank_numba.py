"""Optional compiled kernels for `ActuatorBank(backend="numba")`.

The same equations as the numpy path in bank.py (and the scalar reference in lmd18200.py /
actuator.py), written as loops over actuators and compiled by numba. Imported only when that
backend is asked for; the common case is computed here, the rare path (all-off phases, lockout,
shutdown, overcurrent events) still goes to the scalar `bridge_step`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# rows of the packed parameter matrix P (shape (len(PARAM_ROWS), n)), built by bank.py
PARAM_ROWS = ('phi0', 'd', 'r', 'pol', 'g', 'kt', 'r_m', 'l', 'r_b', 'i_lim', 'k_sense', 'f_pwm', 'lap', 'uv_lo', 'uv_rel', 't_sd', 't_rel', 'i_q', 't_amb', 'c_j', 'c_c', 'r_jc', 'r_ca', 'eta_f', 'eta_b', 'fc', 'fs', 'vstr', 'k_st', 'c_st', 'visc')


@numba.njit(cache=True)
def electrical(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P,
               out, outb):
    n = duty.shape[0]
    (phi0, d, r, pol, g, kt, r_m, l, r_b, i_lim, k_sense, f_pwm, lap, uv_lo, uv_rel, t_sd, t_rel,
     i_q, t_amb, c_j, c_c, r_jc, r_ca) = (P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8],
                                          P[9], P[10], P[11], P[12], P[13], P[14], P[15], P[16],
                                          P[17], P[18], P[19], P[20], P[21], P[22])
    x_out, jac_out, v_out, ms_out, emf_out = out[0], out[1], out[2], out[3], out[4]
    i_end, i_mean, sense, supply_e, tj, tc = out[5], out[6], out[7], out[8], out[9], out[10]
    tsd, uvlo, fast = outb[0], outb[1], outb[2]
    for k in range(n):
        phi = theta[k] + phi0[k]
        dd, rr = d[k], r[k]
        x = math.sqrt(dd * dd + rr * rr - 2.0 * dd * rr * math.cos(phi))
        jac = dd * rr * math.sin(phi) / x
        v = jac * omega[k]
        ms = pol[k] * g[k] * v
        emf = kt[k] * ms
        x_out[k] = x
        jac_out[k] = jac
        v_out[k] = v
        ms_out[k] = ms
        emf_out[k] = emf
        u = uvlo0[k]
        if vs[k] < uv_lo[k]:
            u = True
        elif vs[k] >= uv_rel[k]:
            u = False
        uvlo[k] = u
        enabled = not (u or tsd0[k])
        du = duty[k]
        if lap[k] != 0.0:
            s_on = 0.0 if brake[k] else 1.0
            s_off = 0.0 if brake[k] else -1.0
            linear = True
        else:
            s_on = 0.0 if brake[k] else (1.0 if dir_b[k] else -1.0)
            s_off = 0.0
            linear = (not brake[k]) or du >= 1.0
        v_eff = vs[k] * (du * s_on + (1.0 - du) * s_off)
        ripple_pp = vs[k] * abs(s_on - s_off) * du * (1.0 - du) / (f_pwm[k] * l[k])
        ripple2 = ripple_pp * ripple_pp / 12.0
        r_tot = r_m[k] + r_b[k]
        tau = l[k] / r_tot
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
        ok = (enabled and ocoff[k] == 0.0 and linear and abs(i0[k]) < i_lim[k]
              and abs(ie) <= i_lim[k])
        fast[k] = ok
        i_end[k] = ie
        i_mean[k] = q / dt
        rq2 = ripple2 * dt
        qe = i_q[k] * vs[k] * dt
        supply_e[k] = v_eff * q + r_tot * rq2 + qe
        loss = r_b[k] * (q2 + rq2) + qe
        sense[k] = k_sense[k] * (du * max(s_on * q, 0.0) + (1.0 - du) * max(s_off * q, 0.0)) / dt
        power = loss / dt
        a = dt / (c_j[k] * r_jc[k])
        b = dt / (c_c[k] * r_jc[k])
        c = dt / (c_c[k] * r_ca[k])
        rhs_j = tj0[k] + dt * power / c_j[k]
        rhs_c = tc0[k] + c * t_amb[k]
        det = (1.0 + a) * (1.0 + b + c) - a * b
        t_j = ((1.0 + b + c) * rhs_j + a * rhs_c) / det
        tj[k] = t_j
        tc[k] = (b * rhs_j + (1.0 + a) * rhs_c) / det
        sd = tsd0[k]
        if t_j >= t_sd[k]:
            sd = True
        elif sd and t_j <= t_rel[k]:
            sd = False
        tsd[k] = sd


@numba.njit(cache=True)
def mechanics(anchor0, P, out, outb):
    pol, kt, g = P[3], P[5], P[4]
    eta_f, eta_b, fc, fs, vstr, k_st, c_st, visc = (P[23], P[24], P[25], P[26], P[27], P[28],
                                                    P[29], P[30])
    x, jac, v, i_mean = out[0], out[1], out[2], out[6]
    torque, force, fm_out, dry_out, anchor = out[11], out[12], out[13], out[14], out[15]
    holding = outb[3]
    n = i_mean.shape[0]
    for k in range(n):
        fm = pol[k] * kt[k] * i_mean[k] * g[k]
        xs = abs(v[k]) / vstr[k]
        dry = fc[k] + (fs[k] - fc[k]) * math.exp(-xs * xs)
        a0 = anchor0[k]
        if a0 != a0:
            a0 = x[k]
        want = -k_st[k] * (x[k] - a0) - c_st[k] * v[k]
        f = want
        hold = True
        if eta_b[k] > 0.0:
            aa = eta_f[k] * fm
            bb = fm / eta_b[k]
            lo = min(aa, bb) - dry
            hi = max(aa, bb) + dry
            if want < lo:
                f, hold = lo, False
            elif want > hi:
                f, hold = hi, False
        elif fm != 0.0:
            drive = eta_f[k] * fm
            if eta_b[k] < 0.0:
                lock = fm / eta_b[k]
            else:
                lock = -math.copysign(math.inf, fm)
            if fm > 0.0:
                if lock + dry < want < drive - dry:
                    f, hold = drive - dry, False
            else:
                if drive + dry < want < lock - dry:
                    f, hold = drive + dry, False
        if not hold:
            a0 = x[k] + (f + c_st[k] * v[k]) / k_st[k]
        anchor[k] = a0
        holding[k] = hold
        ft = f - visc[k] * v[k]
        force[k] = ft
        torque[k] = ft * jac[k]
        fm_out[k] = fm
        dry_out[k] = dry


@numba.njit(cache=True)
def step_inplace(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff,
                 anchor0, P, out, outb):
    """electrical + mechanics with the new state written back into the state arrays.

    Returns False (nothing committed, ``out`` holds the electrical results) when an actuator
    needs the scalar reference path (``outb[2]`` false somewhere); the caller finishes that step.
    """
    electrical(duty, dir_b, brake, vs, theta, omega, dt, i0, tj0, tc0, tsd0, uvlo0, ocoff, P,
               out, outb)
    fast = outb[2]
    for k in range(fast.shape[0]):
        if not fast[k]:
            return False
    mechanics(anchor0, P, out, outb)
    i0[:] = out[5]
    tj0[:] = out[9]
    tc0[:] = out[10]
    tsd0[:] = outb[0]
    uvlo0[:] = outb[1]
    anchor0[:] = out[15]
    return True
