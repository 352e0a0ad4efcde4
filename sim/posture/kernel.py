"""The posture step as a numba kernel, callable from other @njit code.

    posture_step_inplace(state, torques_nm, perturbation, kernel_params, t_s, fallen, forces_out)

    state         (n, 10) float64, C-contiguous, updated in place. Columns (sim.posture.dynamics):
                  0 z, 1 phi, 2 theta, 3 a, 4 b, 5 dz, 6 dphi, 7 dtheta, 8 da, 9 db
                  (z foot height above spring rest, m; phi/theta foot roll/pitch, rad; a/b leg
                  angles about x/y from vertical, absolute, rad; then rates).
    torques_nm    (n, 2) float64 controller ankle torques (tau_x, tau_y), Nm, at the start of the step.
    perturbation  (n, 8) float64 (alpha, beta, gamma, delta) for x then y, eq. 4-5 (Nm, rad/s).
    kernel_params (14,) float64, PostureParams.kernel_params (positions KP_* in sim.posture.params).
    t_s           float, simulated time at the start of the step (perturbations are evaluated here).
    fallen        (n,) bool, in/out: fallen robots are skipped (frozen); newly fallen ones are set.
    forces_out    (n, 4) float64, out: corner forces after the step (also for frozen robots).

The caller advances its own clock by kernel_params[KP_DT] after each call. The equations and the
order of operations are those of sim.posture.dynamics.step_numpy (agreement ~1e-15, tested 1e-9).
`posture_step_inplace.py_func` is the same code run as plain Python (tested against numpy).
Signs: positive tau_y drives b (leg leans toward +x), positive tau_x drives a (leg toward -y); the
foot gets the reaction -tau. Corners 0..3: (+l,+w), (-l,+w), (-l,-w), (+l,-w), l, w half-sizes.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sim.posture.params import (
    KP_DAMPER,
    KP_DT,
    KP_FOOT_FALL,
    KP_FOOT_FIXED,
    KP_FOOT_INERTIA_X,
    KP_FOOT_INERTIA_Y,
    KP_FOOT_MASS,
    KP_GRAVITY,
    KP_HALF_LENGTH,
    KP_HALF_WIDTH,
    KP_LEG_FALL,
    KP_LEG_LENGTH,
    KP_LEG_MASS,
    KP_SPRING,
)

SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def _corner_forces_one(state, i, kp, out, row):
    """Eq. 3 for robot i into out[row, :]; corners counter-clockwise from (+x, +y)."""
    k = kp[KP_SPRING]
    c = kp[KP_DAMPER]
    hl = kp[KP_HALF_LENGTH]
    hw = kp[KP_HALF_WIDTH]
    z = state[i, 0]
    phi = state[i, 1]
    th = state[i, 2]
    dz = state[i, 5]
    dphi = state[i, 6]
    dth = state[i, 7]
    for j in range(4):
        sx = 1.0 if (j == 0 or j == 3) else -1.0
        sy = 1.0 if j < 2 else -1.0
        xj = sx * hl
        yj = sy * hw
        zc = z + yj * phi - xj * th
        vc = dz + yj * dphi - xj * dth
        f = -k * zc - c * vc
        out[row, j] = f if f > 0.0 else 0.0


@numba.njit(cache=True)
def posture_step_inplace(state, torques_nm, perturbation, kernel_params, t_s, fallen, forces_out):
    """One semi-implicit Euler step of params.dt_s for every robot not fallen (see module doc)."""
    kp = kernel_params
    m_f = kp[KP_FOOT_MASS]
    m = kp[KP_LEG_MASS]
    L = kp[KP_LEG_LENGTH]
    g = kp[KP_GRAVITY]
    hl = kp[KP_HALF_LENGTH]
    hw = kp[KP_HALF_WIDTH]
    ix = kp[KP_FOOT_INERTIA_X]
    iy = kp[KP_FOOT_INERTIA_Y]
    h = kp[KP_DT]
    leg_fall = kp[KP_LEG_FALL]
    foot_fall = kp[KP_FOOT_FALL]
    foot_fixed = kp[KP_FOOT_FIXED] != 0.0
    root2_t = SQRT2 * t_s
    f = np.empty((1, 4))
    for i in range(state.shape[0]):
        if not fallen[i]:
            p = perturbation
            # eq. 4-6: total torque = controller + perturbation
            tx = torques_nm[i, 0] + (p[i, 0] * math.cos(p[i, 1] * t_s) + p[i, 2] * math.sin(p[i, 3] * root2_t))
            ty = torques_nm[i, 1] + (p[i, 4] * math.cos(p[i, 5] * t_s) + p[i, 6] * math.sin(p[i, 7] * root2_t))
            _corner_forces_one(state, i, kp, f, 0)
            a = state[i, 3]
            b = state[i, 4]
            da = state[i, 8]
            db = state[i, 9]
            sa = math.sin(a)
            ca = math.cos(a)
            sb = math.sin(b)
            cb = math.cos(b)
            if foot_fixed:
                zdd = 0.0
                phidd = 0.0
                thdd = 0.0
            else:
                fsum = ((f[0, 0] + f[0, 1]) + f[0, 2]) + f[0, 3]
                r_z = fsum - (m_f + m) * g + m * L * (ca * cb * (da * da + db * db) - 2.0 * sa * sb * da * db)
                r_a = tx / cb + m * g * L * sa + 2.0 * m * L * L * sb * da * db
                r_b = ty + m * g * L * ca * sb - m * L * L * sb * cb * da * da
                zdd = (r_z + (sa * r_a + ca * sb * r_b) / L) / (m_f + m * (ca * cb) ** 2)
                # sum y_i F_i and sum x_i F_i in the numpy summation order (corners 0..3)
                fy = (((f[0, 0] * hw) + f[0, 1] * hw) + f[0, 2] * (-hw)) + f[0, 3] * (-hw)
                fx = (((f[0, 0] * hl) + f[0, 1] * (-hl)) + f[0, 2] * (-hl)) + f[0, 3] * hl
                phidd = (fy - tx) / ix
                thdd = (-fx - ty) / iy
            g_eff = g + zdd
            add = (tx / cb + m * L * g_eff * sa + 2.0 * m * L * L * sb * da * db) / (m * L * L * cb)
            bdd = (ty + m * L * g_eff * ca * sb - m * L * L * sb * cb * da * da) / (m * L * L)
            # semi-implicit Euler: velocities first, then positions with the new velocities
            state[i, 5] += h * zdd
            state[i, 6] += h * phidd
            state[i, 7] += h * thdd
            state[i, 8] += h * add
            state[i, 9] += h * bdd
            for j in range(5):
                state[i, j] += h * state[i, 5 + j]
            ok = abs(state[i, 3]) <= leg_fall and abs(state[i, 4]) <= leg_fall
            ok = ok and abs(state[i, 1]) <= foot_fall and abs(state[i, 2]) <= foot_fall
            for j in range(10):
                ok = ok and math.isfinite(state[i, j])
            if not ok:
                fallen[i] = True
        _corner_forces_one(state, i, kp, forces_out, i)
