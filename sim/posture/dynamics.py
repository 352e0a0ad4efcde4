"""Equations of motion of the posture model, batched over N robots in numpy.

The derivation is in docs/posture_model.md. State of one robot (one row of an (n, 10) array):

    0 z      foot centre height above the spring rest position, m (negative = springs compressed)
    1 phi    foot roll, rotation about x, rad (small-angle)
    2 theta  foot pitch, rotation about y, rad (small-angle)
    3 a      leg angle about x, absolute (from world vertical), rad
    4 b      leg angle about y, absolute (from world vertical), rad
    5..9     their time derivatives, in the same order

Leg direction u = Rx(a) Ry(b) e_z = (sin b, -sin a cos b, cos a cos b): positive b leans the leg
toward +x, positive a toward -y (right-hand rotations). Ankle torque tau_x drives a, tau_y drives b
(generalized forces of a roll-then-pitch gimbal); the reaction -tau_x, -tau_y acts on the foot's
roll and pitch, so the ankle joint angles are exactly (a - phi, b - theta) in this small-foot-angle
model and the joint power is tau . d/dt(a - phi, b - theta).
"""

from __future__ import annotations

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
    PostureParams,
)

# State columns.
Z, PHI, THETA, A, B = 0, 1, 2, 3, 4
DZ, DPHI, DTHETA, DA, DB = 5, 6, 7, 8, 9
STATE_SIZE = 10
# Perturbation constants per robot, eq. 4-5: (alpha, beta, gamma, delta) for x, then for y.
PERTURBATION_SIZE = 8
# Corner signs (x_i, y_i) / (half length, half width), counter-clockwise from (+x, +y).
CORNER_SIGN_X = np.array([1.0, -1.0, -1.0, 1.0])
CORNER_SIGN_Y = np.array([1.0, 1.0, -1.0, -1.0])


def perturbation_torques(perturbation: np.ndarray, t_s: float) -> np.ndarray:
    """Eq. 4-5: eps = alpha cos(beta t) + gamma sin(delta sqrt(2) t), (n, 2) for (x, y)."""
    p = perturbation
    root2_t = np.sqrt(2.0) * t_s
    eps = np.empty((p.shape[0], 2))
    eps[:, 0] = p[:, 0] * np.cos(p[:, 1] * t_s) + p[:, 2] * np.sin(p[:, 3] * root2_t)
    eps[:, 1] = p[:, 4] * np.cos(p[:, 5] * t_s) + p[:, 6] * np.sin(p[:, 7] * root2_t)
    return eps


def corner_forces(state: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """Eq. 3, unilateral: F_i = max(0, -k z_i - c dz_i), corner height z_i = z + y_i phi - x_i theta."""
    xs = CORNER_SIGN_X * kp[KP_HALF_LENGTH]
    ys = CORNER_SIGN_Y * kp[KP_HALF_WIDTH]
    zc = state[:, Z, None] + ys * state[:, PHI, None] - xs * state[:, THETA, None]
    vc = state[:, DZ, None] + ys * state[:, DPHI, None] - xs * state[:, DTHETA, None]
    return np.maximum(0.0, -kp[KP_SPRING] * zc - kp[KP_DAMPER] * vc)


def accelerations(state: np.ndarray, torques_nm: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """Second derivatives (n, 5) of (z, phi, theta, a, b) for total ankle torques (n, 2)."""
    m_f, m, L, g = kp[KP_FOOT_MASS], kp[KP_LEG_MASS], kp[KP_LEG_LENGTH], kp[KP_GRAVITY]
    forces = corner_forces(state, kp)
    xs = CORNER_SIGN_X * kp[KP_HALF_LENGTH]
    ys = CORNER_SIGN_Y * kp[KP_HALF_WIDTH]
    a, b = state[:, A], state[:, B]
    da, db = state[:, DA], state[:, DB]
    tx, ty = torques_nm[:, 0], torques_nm[:, 1]
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    out = np.empty((state.shape[0], 5))
    if kp[KP_FOOT_FIXED] != 0.0:
        out[:, 0:3] = 0.0
        zdd = 0.0
    else:
        # Heave with the pendulum's vertical reaction eliminated (Lagrange, 3x3 block solved in
        # closed form): (m_f + m u_z^2) zdd = sum F - M g + centripetal + torque/gravity coupling.
        r_z = forces.sum(axis=1) - (m_f + m) * g + m * L * (ca * cb * (da * da + db * db)
                                                           - 2.0 * sa * sb * da * db)
        r_a = tx / cb + m * g * L * sa + 2.0 * m * L * L * sb * da * db
        r_b = ty + m * g * L * ca * sb - m * L * L * sb * cb * da * da
        zdd = (r_z + (sa * r_a + ca * sb * r_b) / L) / (m_f + m * (ca * cb) ** 2)
        out[:, 0] = zdd
        # Eq. 2 with small foot angles: I phidd = sum y_i F_i - tau_x; I thetadd = -sum x_i F_i -
        # tau_y (the ankle torques' reaction on the foot).
        out[:, 1] = ((forces * ys).sum(axis=1) - tx) / kp[KP_FOOT_INERTIA_X]
        out[:, 2] = (-(forces * xs).sum(axis=1) - ty) / kp[KP_FOOT_INERTIA_Y]
    # Inverted spherical pendulum on a vertically accelerating pivot (effective gravity g + zdd).
    g_eff = g + zdd
    out[:, 3] = (tx / cb + m * L * g_eff * sa + 2.0 * m * L * L * sb * da * db) / (m * L * L * cb)
    out[:, 4] = (ty + m * L * g_eff * ca * sb - m * L * L * sb * cb * da * da) / (m * L * L)
    return out


def fall_mask(state: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """True where a leg angle or a foot angle is beyond its threshold, or the state is not finite."""
    leg_ok = (np.abs(state[:, A]) <= kp[KP_LEG_FALL]) & (np.abs(state[:, B]) <= kp[KP_LEG_FALL])
    foot_ok = (np.abs(state[:, PHI]) <= kp[KP_FOOT_FALL]) & (np.abs(state[:, THETA]) <= kp[KP_FOOT_FALL])
    return ~(leg_ok & foot_ok & np.isfinite(state).all(axis=1))


def step_numpy(
    state: np.ndarray,
    torques_nm: np.ndarray,
    perturbation: np.ndarray,
    kp: np.ndarray,
    t_s: float,
    fallen: np.ndarray,
    forces_out: np.ndarray,
) -> None:
    """One semi-implicit Euler step in place; same contract as kernel.posture_step_inplace."""
    total = torques_nm + perturbation_torques(perturbation, t_s)  # eq. 6
    h = kp[KP_DT]
    live = ~fallen
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # frozen rows may be non-finite
        acc = accelerations(state, total, kp)
    new = state.copy()
    new[:, 5:10] += h * acc  # velocities first ...
    new[:, 0:5] += h * new[:, 5:10]  # ... then positions with the new velocities
    state[live] = new[live]
    fallen |= live & fall_mask(state, kp)
    forces_out[:] = corner_forces(state, kp)


def mechanical_energy_j(state: np.ndarray, params: PostureParams) -> np.ndarray:
    """Kinetic + gravitational + spring energy (n,), J; potential zero at z = 0 with the leg level."""
    kp = params.kernel_params
    m_f, m, L, g = kp[KP_FOOT_MASS], kp[KP_LEG_MASS], kp[KP_LEG_LENGTH], kp[KP_GRAVITY]
    a, b = state[:, A], state[:, B]
    dz, da, db = state[:, DZ], state[:, DA], state[:, DB]
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    duz = -sa * cb * da - ca * sb * db
    kinetic = (0.5 * m_f * dz**2 + 0.5 * kp[KP_FOOT_INERTIA_X] * state[:, DPHI] ** 2
               + 0.5 * kp[KP_FOOT_INERTIA_Y] * state[:, DTHETA] ** 2
               + 0.5 * m * (dz**2 + 2.0 * L * dz * duz + L * L * (cb * cb * da * da + db * db)))
    xs = CORNER_SIGN_X * kp[KP_HALF_LENGTH]
    ys = CORNER_SIGN_Y * kp[KP_HALF_WIDTH]
    zc = state[:, Z, None] + ys * state[:, PHI, None] - xs * state[:, THETA, None]
    spring = 0.5 * kp[KP_SPRING] * (np.minimum(zc, 0.0) ** 2).sum(axis=1)
    potential = (m_f + m) * g * state[:, Z] + m * g * L * ca * cb + spring
    return kinetic + potential


def static_state(leg_angles_rad: np.ndarray, params: PostureParams) -> np.ndarray:
    """(n, 10) rest state: leg held still at the given absolute angles by the static ankle torque,
    foot at its equilibrium (all four springs loaded: linear solve of eq. 1-3 at rest)."""
    leg = np.asarray(leg_angles_rad, dtype=float)
    n = leg.shape[0]
    m, L, g, k = params.leg_mass_kg, params.leg_length_m, params.gravity_m_s2, params.spring_stiffness_n_per_m
    hl, hw = params.foot_length_m / 2.0, params.foot_width_m / 2.0
    sa, ca, sb, cb = np.sin(leg[:, 0]), np.cos(leg[:, 0]), np.sin(leg[:, 1]), np.cos(leg[:, 1])
    tau_x = -m * g * L * sa * cb  # holds the leg: tau_x + m g L sin a cos b = 0
    tau_y = -m * g * L * ca * sb  # tau_y + m g L cos a sin b = 0
    state = np.zeros((n, STATE_SIZE))
    state[:, A] = leg[:, 0]
    state[:, B] = leg[:, 1]
    if params.foot_fixed:
        return state
    state[:, Z] = -params.static_compression_m
    state[:, PHI] = -tau_x / (4.0 * k * hw * hw)  # 4 k w^2 phi = -tau_x
    state[:, THETA] = -tau_y / (4.0 * k * hl * hl)  # 4 k l^2 theta = -tau_y
    return state


def static_torques_nm(leg_angles_rad: np.ndarray, params: PostureParams) -> np.ndarray:
    """(n, 2) ankle torques that hold the leg still at the given absolute angles."""
    leg = np.asarray(leg_angles_rad, dtype=float)
    mgl = params.leg_mass_kg * params.gravity_m_s2 * params.leg_length_m
    return np.stack([-mgl * np.sin(leg[:, 0]) * np.cos(leg[:, 1]),
                     -mgl * np.cos(leg[:, 0]) * np.sin(leg[:, 1])], axis=1)


def linearize(params: PostureParams, leg_angles_rad=None, eps: float = 1e-7):
    """Continuous-time linearization about a held rest posture (default: params' target).

    Returns (state0 (10,), torque0 (2,), A (10, 10), B (10, 2)) with
    d/dt (x - state0) ~= A (x - state0) + B (tau - torque0), by central differences of the
    equations of motion (no perturbation). For LQR reference controllers and pole analysis."""
    if leg_angles_rad is None:
        leg_angles_rad = params.target_leg_angles_rad
    leg = np.array(leg_angles_rad, dtype=float).reshape(1, 2)
    state0 = static_state(leg, params)
    torque0 = static_torques_nm(leg, params)
    kp = params.kernel_params

    def rate(x, u):
        s = x.reshape(1, STATE_SIZE)
        return np.concatenate([s[0, 5:], accelerations(s, u.reshape(1, 2), kp)[0]])

    a_matrix = np.zeros((STATE_SIZE, STATE_SIZE))
    b_matrix = np.zeros((STATE_SIZE, 2))
    for j in range(STATE_SIZE):
        e = np.zeros(STATE_SIZE)
        e[j] = eps
        a_matrix[:, j] = (rate(state0[0] + e, torque0[0]) - rate(state0[0] - e, torque0[0])) / (2 * eps)
    for j in range(2):
        e = np.zeros(2)
        e[j] = eps
        b_matrix[:, j] = (rate(state0[0], torque0[0] + e) - rate(state0[0], torque0[0] - e)) / (2 * eps)
    return state0[0], torque0[0], a_matrix, b_matrix
