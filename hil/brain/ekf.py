"""A nonlinear force-only reference: extended Kalman filter on the plant's own equations + LQR.

``hil.brain.lqg`` shows that the leg roll is unobservable from the corner forces to *first*
order. To second order it is not: the vertical reaction carries terms like a * tau'_x / L and
m g a^2. This filter runs the exact nonlinear step of ``sim.posture.dynamics`` (semi-implicit
Euler, the perturbation torques as two random-walk states), linearised afresh at every step by
central differences, so it uses whatever the second-order terms give. With the model exact and
the forces noise-free it bounds what *any* force-only estimator can do here. Measured in
docs/reproduction.md: 7.1 s mean time up noise-free, 3.4 s with 0.02 N steps, 0 % over 20 s.

Batched over robots; numpy; ~0.3 ms per step for 20 robots.
"""
from __future__ import annotations

import numpy as np

from hil.brain import lqr
from sim.posture import PostureParams, PosturePlant, dynamics

N_X = 12          # 10 plant states + 2 perturbation torques
FD_STEP = 1e-7    # central-difference step for the Jacobians


def run_ekf(perturbations: np.ndarray, params: PostureParams, episode_s: float, *,
            force_noise_n: float = 1e-6, eps_walk_nm: float = 0.05, quantum_n: float = 0.0) -> dict:
    """The EKF + LQR on each perturbation set (one robot each): success rate, mean time up.

    ``force_noise_n`` is the measurement noise the filter assumes (the forces it gets are exact
    unless ``quantum_n`` rounds them)."""
    kp = params.kernel_params
    h = params.dt_s
    x0, u0 = lqr.operating_point(params)
    gain = lqr.lqr_gain(params)
    n = perturbations.shape[0]
    plant = PosturePlant(params, n=n, perturbation=perturbations, backend="numba")
    rest = np.concatenate([x0, [0.0, 0.0]])
    xe = np.tile(rest, (n, 1))
    p = np.tile(np.eye(N_X) * 1e-14, (n, 1, 1))
    q = np.diag([1e-14] * 10 + [eps_walk_nm ** 2] * 2)
    r = np.eye(4) * force_noise_n ** 2
    u_prev = np.tile(u0, (n, 1))
    eye = np.eye(N_X)
    fall = np.full(n, np.inf)
    probe = np.zeros((2 * N_X + 1, N_X))
    probe[1:N_X + 1] = np.eye(N_X) * FD_STEP
    probe[N_X + 1:] = -np.eye(N_X) * FD_STEP

    def step_model(xs: np.ndarray, u: np.ndarray) -> np.ndarray:
        acc = dynamics.accelerations(xs[:, :10], u + xs[:, 10:], kp)
        out = xs.copy()
        out[:, 5:10] = xs[:, 5:10] + h * acc
        out[:, 0:5] = xs[:, 0:5] + h * out[:, 5:10]
        return out

    def jacobian(values: np.ndarray) -> np.ndarray:   # (n, 2N+1, k) -> (n, k, N)
        return ((values[:, 1:N_X + 1] - values[:, N_X + 1:]) / (2 * FD_STEP)).transpose(0, 2, 1)

    with np.errstate(all="ignore"):
        for s in range(int(round(episode_s / params.dt_s))):
            y = np.array(plant.corner_forces_n)
            if quantum_n > 0:
                y = quantum_n * np.floor(y / quantum_n + 0.5)
            pts = (xe[:, None, :] + probe[None]).reshape(-1, N_X)
            fx = step_model(pts, np.repeat(u_prev, 2 * N_X + 1, axis=0)).reshape(n, -1, N_X)
            xp, f_jac = fx[:, 0], jacobian(fx)
            p = f_jac @ p @ f_jac.transpose(0, 2, 1) + q
            hx = dynamics.corner_forces((xp[:, None, :] + probe[None]).reshape(-1, N_X)[:, :10], kp)
            hx = hx.reshape(n, -1, 4)
            h_jac = jacobian(hx)
            s_mat = h_jac @ p @ h_jac.transpose(0, 2, 1) + r
            k_gain = np.linalg.solve(s_mat, h_jac @ p).transpose(0, 2, 1)   # P H^T S^-1 (S, P symmetric)
            xe = xp + np.einsum("nij,nj->ni", k_gain, y - hx[:, 0])
            ikh = eye - k_gain @ h_jac
            p = ikh @ p @ ikh.transpose(0, 2, 1) + k_gain @ r @ k_gain.transpose(0, 2, 1)
            p = 0.5 * (p + p.transpose(0, 2, 1))
            u = np.nan_to_num(np.clip(u0 - (xe[:, :10] - x0) @ gain.T - xe[:, 10:], -50.0, 50.0))
            plant.step(u)
            u_prev = u
            dead = plant.fallen
            fall[dead & np.isinf(fall)] = (s + 1) * params.dt_s
            xe[dead], p[dead] = rest, np.eye(N_X) * 1e-14   # keep fallen rows finite
            if dead.all():
                break
    return {"success_rate": float(np.isinf(fall).mean()),
            "mean_time_up_s": float(np.where(np.isinf(fall), episode_s, fall).mean()),
            "fall_times_s": [None if np.isinf(v) else float(v) for v in fall]}
