"""A force-only reference controller: Kalman filter on the four corner forces + the LQR gain.

The question it answers: is the information in the four corner forces (the paper's only input,
§3.1) enough to balance the posture plant? It is the standard optimal (LQG) linear output-feedback
design for the linearised plant (``controllers.lqr.linearise``): if the forces leave a mode
unobservable, no linear controller of the forces can stabilise it, and a CTRNN near its linear
range will not either.

Model (discrete, matching the plant's integrator): the linearisation ``dx/dt = A dx + B (du + eps)``
about the 10 degree rest posture, with the perturbation torques ``eps`` (eq. 4-6) appended as two
random-walk states, discretised as semi-implicit Euler at the plant's 1 ms step (velocities first,
then positions, as ``sim.posture.dynamics.step_numpy``), so the filter's model is the plant's
linearised step exactly. Measurement: ``dF = C dx`` (eq. 3 with all four springs loaded).

The leg roll ``a`` (and its rate) is unobservable from the forces to first order
(``lqr.mode_observability``: PBH 6e-15): the forces see the total ankle torques (foot roll and
pitch moments) and the vertical reaction, and a sideways lean from upright changes the vertical
reaction only at second order. So the filter runs on the other 8 states + the 2 perturbations
(an observable system) and ``a`` is *predicted* open loop from the linear model, driven by the
controller's own torque plus the estimated perturbation ``eps_x``. ``roll="true"`` instead hands
the controller the plant's real ``a``, ``da`` (a diagnostic: "forces + a roll sensor").

``delay_steps`` (controller sees forces that many plant steps late) and ``quantum_n`` (forces
rounded to that step, e.g. 0.02 N) model the HIL sensor path.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from controllers import lqr
from sim.posture import PostureParams, PosturePlant, dynamics

ROLL = (3, 8)                      # a, da: not seen by the forces (first order)
SEEN = (0, 1, 2, 4, 5, 6, 7, 9)    # z, phi, theta, b and their rates


def semi_implicit_euler(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete ``(Ad, Bd)`` of one semi-implicit Euler step of ``dx/dt = A x + B u`` for a state
    ``[positions (k); velocities (k)]`` whose position rows are ``dp/dt = v``."""
    n = a.shape[0]
    k = n // 2
    acc_x, acc_u = a[k:], b[k:]             # v' = acc_x x + acc_u u
    v_next_x = np.hstack([np.zeros((k, k)), np.eye(k)]) + h * acc_x
    v_next_u = h * acc_u
    p_next_x = np.hstack([np.eye(k), np.zeros((k, k))]) + h * v_next_x
    p_next_u = h * v_next_u
    return np.vstack([p_next_x, v_next_x]), np.vstack([p_next_u, v_next_u])


class ForceLqg:
    """Batched LQG posture controller reading the corner forces (see the module doc).

    ``step(corner_forces_n (n, 4), dt_s, plant_state=None) -> torques (n, 2)``; ``plant_state`` is
    used only with ``roll="true"``.
    """

    def __init__(self, params: PostureParams, *, roll: str = "model", eps_walk_nm: float = 0.05,
                 force_noise_n: float = 0.01, delay_steps: int = 0, quantum_n: float = 0.0) -> None:
        if roll not in ("model", "true"):
            raise ValueError(f"roll: expected 'model' or 'true', got {roll!r}")
        if not isinstance(delay_steps, int) or delay_steps < 0:
            raise ValueError(f"delay_steps: must be a non-negative integer, got {delay_steps!r}")
        self.roll = roll
        h = params.dt_s
        a, b, c = lqr.linearise(params)
        self._x0, self._u0 = lqr.operating_point(params)
        self._y0 = dynamics.corner_forces(self._x0[None], params.kernel_params)[0]
        self._k = lqr.lqr_gain(params)
        ad, bd = semi_implicit_euler(a, b, h)
        self._seen = list(SEEN)
        # Filtered part: the seen states + eps (random walk); eps enters like the torque.
        s = self._seen
        a_s, b_s, c_s = ad[np.ix_(s, s)], bd[s], c[:, s]
        n_s = len(s)
        a_aug = np.block([[a_s, b_s], [np.zeros((2, n_s)), np.eye(2)]])
        self._a_aug = a_aug
        self._b_aug = np.vstack([b_s, np.zeros((2, 2))])
        self._c_aug = np.hstack([c_s, np.zeros((4, 2))])
        q = np.diag([1e-12] * n_s + [eps_walk_nm ** 2] * 2)
        r = np.eye(4) * force_noise_n ** 2
        p = scipy.linalg.solve_discrete_are(a_aug.T, self._c_aug.T, q, r)
        self._gain = p @ self._c_aug.T @ np.linalg.inv(self._c_aug @ p @ self._c_aug.T + r)
        # Roll prediction: the (a, da) rows of the discrete step, driven by du_x + eps_x.
        rl = list(ROLL)
        self._a_roll = ad[np.ix_(rl, rl)]
        self._b_roll = bd[rl, 0]
        self.delay_steps = int(delay_steps)
        self.quantum_n = float(quantum_n)
        self.reset(1)

    def reset(self, n: int) -> None:
        self._n = n
        self._xs = np.zeros((n, self._a_aug.shape[0]))   # filtered deviations + eps, at t - delay
        self._xr = np.zeros((n, 2))                       # a, da deviations (predicted, at t - delay)
        self._u_hist = [np.zeros((n, 2)) for _ in range(self.delay_steps + 1)]  # oldest first
        self._y_hist = []

    def step(self, corner_forces_n: np.ndarray, dt_s: float, plant_state: np.ndarray | None = None):
        forces = np.array(corner_forces_n, dtype=float)  # a copy: the plant's view changes in place
        if self.quantum_n > 0:
            forces = np.round(forces / self.quantum_n) * self.quantum_n
        # The filter estimates the state at the time of the (delayed) measurement y, then the
        # model predicts forward over the delay with the torques sent since.
        self._y_hist.append(forces)
        if len(self._y_hist) > self.delay_steps:
            y = self._y_hist.pop(0)
        else:   # before the first reading arrives: the rest forces
            y = np.broadcast_to(self._y0, forces.shape)
        u_then = self._u_hist[0]
        pred = self._xs @ self._a_aug.T + u_then @ self._b_aug.T
        innov = (y - self._y0) - pred @ self._c_aug.T
        self._xs = pred + innov @ self._gain.T
        self._xr = self._xr @ self._a_roll.T + np.outer(u_then[:, 0] + self._xs[:, -2], self._b_roll)
        xs, xr = self._xs, self._xr
        for u in self._u_hist[1:]:
            xs = xs @ self._a_aug.T + u @ self._b_aug.T
            xr = xr @ self._a_roll.T + np.outer(u[:, 0] + xs[:, -2], self._b_roll)
        full = np.zeros((self._n, 10))
        full[:, self._seen] = xs[:, :len(self._seen)]
        if self.roll == "true":
            full[:, list(ROLL)] = np.asarray(plant_state)[:, list(ROLL)] - self._x0[list(ROLL)]
        else:
            full[:, list(ROLL)] = xr
        eps = xs[:, -2:]
        u = -full @ self._k.T - eps          # LQR on the estimate, cancel the estimated perturbation
        self._u_hist = self._u_hist[1:] + [u]
        return self._u0 + u


def run_lqg(perturbations: np.ndarray, params: PostureParams, episode_s: float, **kwargs) -> dict:
    """The LQG on each perturbation set (one robot each) through the public ``PosturePlant``:
    success rate (never fell), mean time up, and the mean |deviation| while up."""
    n = perturbations.shape[0]
    plant = PosturePlant(params, n=n, perturbation=perturbations, backend="numba")
    ctl = ForceLqg(params, **kwargs)
    ctl.reset(n)
    steps = int(round(episode_s / params.dt_s))
    fall = np.full(n, np.inf)
    dev_sum = np.zeros(n)
    up_steps = np.zeros(n)
    target = params.target_leg_angles_rad
    for s in range(steps):
        with np.errstate(over="ignore", invalid="ignore"):
            u = ctl.step(plant.corner_forces_n, params.dt_s, plant.state)
        plant.step(np.nan_to_num(np.clip(u, -50.0, 50.0)))  # fallen robots' estimates may blow up
        new = plant.fallen & np.isinf(fall)
        fall[new] = (s + 1) * params.dt_s
        up = ~plant.fallen
        dev_sum[up] += np.degrees(dynamics_deviation(plant.leg_angles_rad[up], target))
        up_steps[up] += 1
    return {"success_rate": float(np.isinf(fall).mean()),
            "mean_time_up_s": float(np.where(np.isinf(fall), episode_s, fall).mean()),
            "mean_abs_deviation_deg": float(dev_sum.sum() / max(up_steps.sum(), 1)),
            "fall_times_s": [None if np.isinf(f) else float(f) for f in fall]}


def dynamics_deviation(leg: np.ndarray, target) -> np.ndarray:
    return np.hypot(leg[:, 0] - target[0], leg[:, 1] - target[1])


def leg_trace_lqg(perturbation: np.ndarray, params: PostureParams, seconds: float, **kwargs):
    """(t_s, leg angles (steps, 2) in degrees, fall time or None) of one robot under the LQG."""
    plant = PosturePlant(params, n=1, perturbation=perturbation[None, :])
    ctl = ForceLqg(params, **kwargs)
    ctl.reset(1)
    steps = int(round(seconds / params.dt_s))
    legs = np.full((steps, 2), np.nan)
    fall = None
    for s in range(steps):
        with np.errstate(over="ignore", invalid="ignore"):
            u = ctl.step(plant.corner_forces_n, params.dt_s, plant.state)
        plant.step(np.nan_to_num(np.clip(u, -50.0, 50.0)))
        legs[s] = np.degrees(plant.leg_angles_rad[0])
        if plant.fallen[0]:
            fall = (s + 1) * params.dt_s
            break
    return np.arange(1, steps + 1) * params.dt_s, legs, fall
