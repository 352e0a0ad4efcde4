"""The linearised posture plant: a full-state LQR reference and what the corner forces can see.

The plant (``sim.posture.dynamics``) is linearised numerically (central differences) about the
10 degree rest posture of ``dynamics.static_state`` with its static torque, all four springs
loaded: ``dx/dt = A dx + B du`` over the 10 states (z, phi, theta, a, b and rates), ``dF = C dx``
for the four corner forces (eq. 3 is linear while every spring is loaded). Then:

- ``lqr_gain``: ``u = u0 - K (x - x0)`` with ``K`` from ``scipy.linalg.solve_continuous_are``;
  the reference line "what a controller that sees the whole state can do";
- ``mode_observability``: the PBH test per open-loop mode, the smallest singular value of
  ``[A - lambda I; C]`` (0 = the four forces cannot see that mode at all, to first order).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from sim.posture import PostureParams, dynamics

STATE_NAMES = ("z", "phi", "theta", "a", "b", "dz", "dphi", "dtheta", "da", "db")


def operating_point(params: PostureParams) -> tuple[np.ndarray, np.ndarray]:
    """``(x0 (10,), u0 (2,))``: rest at the target posture and the torque that holds it."""
    target = np.asarray(params.target_leg_angles_rad, dtype=float)[None, :]
    return dynamics.static_state(target, params)[0], dynamics.static_torques_nm(target, params)[0]


def _derivative(x: np.ndarray, u: np.ndarray, kp: np.ndarray) -> np.ndarray:
    acc = dynamics.accelerations(x[None, :], u[None, :], kp)[0]
    return np.concatenate([x[5:], acc])


def linearise(params: PostureParams, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A (10, 10), B (10, 2), C (4, 10))`` about the operating point (central differences)."""
    kp = params.kernel_params
    x0, u0 = operating_point(params)
    a = np.zeros((10, 10))
    b = np.zeros((10, 2))
    c = np.zeros((4, 10))
    for j in range(10):
        dx = np.zeros(10)
        dx[j] = eps
        a[:, j] = (_derivative(x0 + dx, u0, kp) - _derivative(x0 - dx, u0, kp)) / (2 * eps)
        c[:, j] = (dynamics.corner_forces((x0 + dx)[None], kp)[0]
                   - dynamics.corner_forces((x0 - dx)[None], kp)[0]) / (2 * eps)
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        b[:, j] = (_derivative(x0, u0 + du, kp) - _derivative(x0, u0 - du, kp)) / (2 * eps)
    return a, b, c


def default_weights() -> tuple[np.ndarray, np.ndarray]:
    """Q penalises the leg angles (1 / (1 deg)^2) and lightly the rest; R = 1 / (1 Nm)^2."""
    q = np.diag([1.0, 1.0, 1.0, 1.0 / np.radians(1.0) ** 2, 1.0 / np.radians(1.0) ** 2,
                 0.1, 0.1, 0.1, 1.0, 1.0])
    return q, np.eye(2)


def lqr_gain(params: PostureParams, q: np.ndarray | None = None, r: np.ndarray | None = None) -> np.ndarray:
    a, b, _c = linearise(params)
    if q is None or r is None:
        q, r = default_weights()
    p = scipy.linalg.solve_continuous_are(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)


def mode_observability(params: PostureParams) -> list[dict]:
    """PBH test per open-loop mode: eigenvalue, the state it lives in most, and the smallest
    singular value of [A - lambda I; C] (0: unobservable from the forces)."""
    a, _b, c = linearise(params)
    values, vectors = np.linalg.eig(a)
    out = []
    for lam, vec in zip(values, vectors.T):
        sv = np.linalg.svd(np.vstack([a - lam * np.eye(10), c]), compute_uv=False)
        out.append({"eigenvalue": complex(lam), "dominant_state": STATE_NAMES[int(np.argmax(np.abs(vec[:5])))],
                    "pbh_min_sv": float(sv[-1])})
    return sorted(out, key=lambda m: m["eigenvalue"].real)


def run_full_state(gain: np.ndarray, perturbations: np.ndarray, params: PostureParams,
                   episode_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Leg-angle trajectories (steps, n, 2) and fall flags (n,) of the full-state LQR through the
    public ``PosturePlant`` (one robot per perturbation set)."""
    from sim.posture import PosturePlant
    x0, u0 = operating_point(params)
    plant = PosturePlant(params, n=perturbations.shape[0], perturbation=perturbations)
    steps = int(round(episode_s / params.dt_s))
    legs = np.empty((steps, plant.n, 2))
    for s in range(steps):
        plant.step(u0 - (plant.state - x0) @ gain.T)
        legs[s] = plant.leg_angles_rad
    return legs, plant.fallen.copy()
