"""A nonlinear force-only controller: extended Kalman filter on the plant's own equations + LQR.

``controllers.lqg`` shows that the leg roll is unobservable from the corner forces to *first*
order at the unperturbed rest posture. Under roll torque it is not: the vertical reaction carries
a * tau'_x / L, linear in the roll a whenever tau'_x is not zero. This filter runs the exact
nonlinear step of ``sim.posture.dynamics`` (semi-implicit Euler, the perturbation torques as two
random-walk states), linearised afresh at every step by central differences, so it uses whatever
that coupling gives. On its own the perturbations' roll torque is the only excitation; with a
roll-torque dither (``EkfLqrParams.dither_nm``) the controller makes its own (active sensing).
Measured in docs/reproduction.md.

``EkfLqr`` is a controller (``reset``/``step`` on the corner forces, what ``hil run`` drives);
``run_ekf`` runs it on the ideal plant for a batch of perturbation sets; ``python -m
hil.experiments.ekf_champion`` measures it on held-out sets and writes it as a controller file.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from controllers import lqr
from sim.posture import PostureParams, PosturePlant, dynamics

N_X = 12          # 10 plant states + 2 perturbation torques
FD_STEP = 1e-7    # central-difference step for the Jacobians
TORQUE_LIMIT_NM = 50.0


@dataclass(frozen=True)
class EkfLqrParams:
    """The filter's assumptions and the active-sensing dither.

    ``force_noise_n``: the measurement noise the filter assumes (std, N). ``eps_walk_nm``: the
    random-walk step (std per ms) of the two perturbation-torque states. ``roll_walk``: the
    process-noise variance per step on the roll and roll rate (how much the filter trusts its
    open-loop roll prediction). ``dither_nm``/``dither_hz``: a roll-torque dither
    ``dither_nm * sin(2 pi dither_hz t)`` added to the LQR's command. The filter knows it (it is
    part of the torque it predicts with), so the a * tau'_x / L coupling keeps the roll
    observable when the perturbation's own roll torque passes through zero."""
    force_noise_n: float = 1e-6
    eps_walk_nm: float = 0.05
    roll_walk: float = 1e-14
    dither_nm: float = 0.0
    dither_hz: float = 10.0

    def __post_init__(self) -> None:
        for name in ("force_noise_n", "eps_walk_nm", "roll_walk"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (np.isfinite(self.dither_nm) and 0.0 <= self.dither_nm <= TORQUE_LIMIT_NM):
            raise ValueError(f"dither_nm must be in [0, {TORQUE_LIMIT_NM}], got {self.dither_nm!r}")
        if not (np.isfinite(self.dither_hz) and self.dither_hz > 0.0):
            raise ValueError(f"dither_hz must be a positive number, got {self.dither_hz!r}")


class EkfLqr:
    """The EKF + LQR as a controller: ``reset(n)``, ``step(forces (n, 4) N, dt_s) -> (n, 2) Nm``.

    The interface of ``controllers.networks`` (what ``hil run`` and the Brain runtime drive): it
    reads only the four corner forces, one call per plant step of ``params.dt_s``."""
    n_inputs = 4
    input_names = ("corner_forces_n",)

    def __init__(self, params: PostureParams, filter_params: EkfLqrParams = EkfLqrParams()):
        self.params, self.filter_params = params, filter_params
        self._kp = params.kernel_params
        self._x0, self._u0 = lqr.operating_point(params)
        self._gain = lqr.lqr_gain(params)
        self._rest = np.concatenate([self._x0, [0.0, 0.0]])
        q = np.diag([1e-14] * 10 + [filter_params.eps_walk_nm ** 2] * 2)
        q[dynamics.A, dynamics.A] = q[dynamics.DA, dynamics.DA] = filter_params.roll_walk
        self._q, self._r = q, np.eye(4) * filter_params.force_noise_n ** 2
        self._probe = np.zeros((2 * N_X + 1, N_X))
        self._probe[1:N_X + 1] = np.eye(N_X) * FD_STEP
        self._probe[N_X + 1:] = -np.eye(N_X) * FD_STEP
        self.reset(1)

    def reset(self, n: int) -> None:
        self.n = n
        self.estimate = np.tile(self._rest, (n, 1))
        self.covariance = np.tile(np.eye(N_X) * 1e-14, (n, 1, 1))
        self._u_prev = np.tile(self._u0, (n, 1))
        self._steps = 0

    def restart_rows(self, rows: np.ndarray) -> None:
        """Put the filter of the given rows back at rest (keeps a fallen robot's row finite)."""
        self.estimate[rows], self.covariance[rows] = self._rest, np.eye(N_X) * 1e-14

    def _model_step(self, xs: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The plant's own semi-implicit Euler step (sim.posture.dynamics), perturbation as state."""
        h = self.params.dt_s
        acc = dynamics.accelerations(xs[:, :10], u + xs[:, 10:], self._kp)
        out = xs.copy()
        out[:, 5:10] = xs[:, 5:10] + h * acc
        out[:, 0:5] = xs[:, 0:5] + h * out[:, 5:10]
        return out

    @staticmethod
    def _jacobian(values: np.ndarray) -> np.ndarray:   # (n, 2N+1, k) -> (n, k, N)
        return ((values[:, 1:N_X + 1] - values[:, N_X + 1:]) / (2 * FD_STEP)).transpose(0, 2, 1)

    def step(self, forces_n, dt_s: float) -> np.ndarray:
        if abs(dt_s - self.params.dt_s) > 1e-12:
            raise ValueError(f"dt_s: the filter steps the plant model at {self.params.dt_s} s, got {dt_s}")
        y = np.asarray(forces_n, dtype=float).reshape(self.n, 4)
        n, probe, xe, p = self.n, self._probe, self.estimate, self.covariance
        with np.errstate(all="ignore"):
            pts = (xe[:, None, :] + probe[None]).reshape(-1, N_X)
            fx = self._model_step(pts, np.repeat(self._u_prev, 2 * N_X + 1, axis=0)).reshape(n, -1, N_X)
            xp, f_jac = fx[:, 0], self._jacobian(fx)
            p = f_jac @ p @ f_jac.transpose(0, 2, 1) + self._q
            hx = dynamics.corner_forces((xp[:, None, :] + probe[None]).reshape(-1, N_X)[:, :10], self._kp)
            hx = hx.reshape(n, -1, 4)
            h_jac = self._jacobian(hx)
            s_mat = h_jac @ p @ h_jac.transpose(0, 2, 1) + self._r
            try:
                k_gain = np.linalg.solve(s_mat, h_jac @ p).transpose(0, 2, 1)   # P H^T S^-1 (S, P symmetric)
            except np.linalg.LinAlgError:   # a diverged row (e.g. a fallen leg, the foot unloaded)
                bad = ~(np.isfinite(s_mat).all(axis=(1, 2)) & np.isfinite(p).all(axis=(1, 2)))
                s_mat[bad], p[bad] = np.eye(4), np.eye(N_X) * 1e-14
                k_gain = (np.linalg.pinv(s_mat) @ h_jac @ p).transpose(0, 2, 1)
            xe = xp + np.einsum("nij,nj->ni", k_gain, y - hx[:, 0])
            ikh = np.eye(N_X) - k_gain @ h_jac
            p = ikh @ p @ ikh.transpose(0, 2, 1) + k_gain @ self._r @ k_gain.transpose(0, 2, 1)
            self.covariance = 0.5 * (p + p.transpose(0, 2, 1))
            self.estimate = xe
            u = self._u0 - (xe[:, :10] - self._x0) @ self._gain.T - xe[:, 10:]
            fp = self.filter_params
            if fp.dither_nm:
                u[:, 0] += fp.dither_nm * np.sin(2.0 * np.pi * fp.dither_hz * self._steps * self.params.dt_s)
            u = np.nan_to_num(np.clip(u, -TORQUE_LIMIT_NM, TORQUE_LIMIT_NM))
        self._u_prev = u
        self._steps += 1
        return u.copy()


def run_ekf(perturbations: np.ndarray, params: PostureParams, episode_s: float, *,
            quantum_n: float = 0.0, delay_steps: int = 0, noise_n: float = 0.0, seed: int = 0,
            **filter_kw) -> dict:
    """The EKF + LQR on each perturbation set (one robot each): success rate, mean time up.

    The forces the filter gets are exact unless the sensor path changes them: ``delay_steps``
    plant steps late (the filter does not model the delay), Gaussian noise of std ``noise_n``
    (seeded by ``seed``), then rounded to steps of ``quantum_n``. ``filter_kw`` are
    ``EkfLqrParams`` fields."""
    if delay_steps < 0 or noise_n < 0 or quantum_n < 0:
        raise ValueError("delay_steps, noise_n and quantum_n must be >= 0")
    n = perturbations.shape[0]
    plant = PosturePlant(params, n=n, perturbation=perturbations, backend="numba")
    controller = EkfLqr(params, EkfLqrParams(**filter_kw))
    controller.reset(n)
    rng = np.random.default_rng(seed)
    late = [np.array(plant.corner_forces_n)] * (delay_steps + 1)   # oldest first
    fall = np.full(n, np.inf)
    for s in range(int(round(episode_s / params.dt_s))):
        late = late[1:] + [np.array(plant.corner_forces_n)]
        y = late[0].copy()
        if noise_n > 0:
            y += rng.normal(0.0, noise_n, y.shape)
        if quantum_n > 0:
            y = quantum_n * np.floor(y / quantum_n + 0.5)
        plant.step(controller.step(y, params.dt_s))
        dead = plant.fallen
        fall[dead & np.isinf(fall)] = (s + 1) * params.dt_s
        controller.restart_rows(dead)
        if dead.all():
            break
    return {"success_rate": float(np.isinf(fall).mean()),
            "mean_time_up_s": float(np.where(np.isinf(fall), episode_s, fall).mean()),
            "fall_times_s": [None if np.isinf(v) else float(v) for v in fall]}


ARCH = "ekf-lqr"


def controller_document(filter_params: EkfLqrParams, *, heldout: dict | None, command: str | None) -> dict:
    """The controller file of an ``EkfLqr`` (schema ``hil.controller`` version 2, arch
    ``ekf-lqr``; see ``controllers.champion``): its filter parameters, no weights or genome."""
    return {"schema": "hil.controller", "schema_version": 2, "inputs": ["corner_forces_n"],
            "arch": ARCH, "parameters": asdict(filter_params),
            "model": "sim.posture.PostureParams() (the paper's posture model, exact)",
            "fitness": {"train": None, "heldout": heldout}, "command": command}


def controller_from_parameters(parameters: dict) -> EkfLqr:
    """An ``EkfLqr`` from a controller file's ``parameters`` (one-line ``ValueError`` if bad)."""
    names = {f.name for f in fields(EkfLqrParams)}
    unknown = sorted(set(parameters) - names)
    if unknown:
        raise ValueError(f"unknown ekf-lqr parameter {unknown[0]!r} (known: {', '.join(sorted(names))})")
    try:
        values = {k: float(v) for k, v in parameters.items()}
    except (TypeError, ValueError):
        raise ValueError("ekf-lqr parameters must be numbers") from None
    return EkfLqr(PostureParams(), EkfLqrParams(**values))
