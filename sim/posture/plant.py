"""`PosturePlant`: N independent one-leg posture robots advanced together (paper §3.1)."""

from __future__ import annotations

import numpy as np

from sim.posture import dynamics
from sim.posture.dynamics import PERTURBATION_SIZE, STATE_SIZE
from sim.posture.params import PostureParams

BACKENDS = ("numpy", "numba")


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


def _as_float_array(value, name: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric with shape {shape}, got {type(value).__name__}") from None
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


class PosturePlant:
    """The paper's posture model for `n` robots, each with its own perturbation and initial state.

    step(torques_nm) advances every robot that has not fallen by params.dt_s with the (n, 2)
    ankle torques (tau_x, tau_y) plus its perturbation (eq. 4-6). Fallen robots (a leg or foot
    angle beyond the thresholds) are flagged and frozen. Sensor outputs are read-only views.
    """

    def __init__(self, params: PostureParams | None = None, n: int = 1, seed=None,
                 backend: str = "numpy", **reset_kwargs) -> None:
        if params is None:
            params = PostureParams()
        if not isinstance(params, PostureParams):
            raise ValueError(f"params must be a PostureParams, got {type(params).__name__}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self._params = params
        self._n = int(n)
        self._backend = backend
        self._kp = params.kernel_params
        self._rng = np.random.default_rng(seed)
        self._state = np.zeros((self._n, STATE_SIZE))
        self._perturbation = np.zeros((self._n, PERTURBATION_SIZE))
        self._fallen = np.zeros(self._n, dtype=bool)
        self._forces = np.zeros((self._n, 4))
        self._t_s = 0.0
        self._steps = 0
        self.reset(**reset_kwargs)

    # --- setting up -------------------------------------------------------------------------
    def draw_perturbation(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """(n, 8) perturbation constants drawn from params' ranges (alpha, gamma uniform in
        [-max, max] Nm; beta, delta uniform in [min, max] rad/s), x axis then y axis."""
        rng = self._rng if rng is None else rng
        p = self._params
        amp = rng.uniform(-p.perturbation_amplitude_max_nm, p.perturbation_amplitude_max_nm, (self._n, 2, 2))
        freq = rng.uniform(p.perturbation_frequency_min_rad_s, p.perturbation_frequency_max_rad_s, (self._n, 2, 2))
        out = np.empty((self._n, 2, 4))
        out[:, :, 0] = amp[:, :, 0]  # alpha
        out[:, :, 1] = freq[:, :, 0]  # beta
        out[:, :, 2] = amp[:, :, 1]  # gamma
        out[:, :, 3] = freq[:, :, 1]  # delta
        return out.reshape(self._n, PERTURBATION_SIZE)

    def reset(self, seed=None, *, perturbation=None, state=None, leg_angles_rad=None,
              leg_angle_noise_rad: float = 0.0) -> None:
        """Start again at t = 0.

        seed: reseed the generator (as Gymnasium's reset(seed=...)); None keeps drawing from it.
        perturbation: (n, 8) constants (alpha, beta, gamma, delta for x, then y), (8,) for all
            robots, 0 for none; default: drawn from the generator (draw_perturbation).
        state: full (n, 10) initial state (columns in sim.posture.dynamics); overrides the rest.
        leg_angles_rad: (n, 2) or (2,) absolute leg angles (about x, about y) to start at rest in,
            with the foot at its static equilibrium; default params.target_leg_angles_rad.
        leg_angle_noise_rad: standard deviation of Gaussian noise added to those angles.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        n = self._n
        if perturbation is None:
            pert = self.draw_perturbation()
        elif np.isscalar(perturbation) and perturbation == 0:
            pert = np.zeros((n, PERTURBATION_SIZE))
        else:
            pert = np.array(perturbation, dtype=float)
            if pert.shape == (PERTURBATION_SIZE,):
                pert = np.broadcast_to(pert, (n, PERTURBATION_SIZE))
            pert = _as_float_array(pert, "perturbation", (n, PERTURBATION_SIZE))
        if state is not None:
            init = _as_float_array(state, "state", (n, STATE_SIZE))
        else:
            if leg_angles_rad is None:
                leg_angles_rad = self._params.target_leg_angles_rad
            leg = np.array(leg_angles_rad, dtype=float)
            if leg.shape == (2,):
                leg = np.broadcast_to(leg, (n, 2))
            leg = _as_float_array(leg, "leg_angles_rad", (n, 2))
            if not (np.isfinite(leg_angle_noise_rad) and leg_angle_noise_rad >= 0):
                raise ValueError(f"leg_angle_noise_rad must be finite and >= 0, got {leg_angle_noise_rad!r}")
            if leg_angle_noise_rad > 0:
                leg = leg + self._rng.normal(0.0, leg_angle_noise_rad, (n, 2))
            init = dynamics.static_state(leg, self._params)
        self._perturbation = np.ascontiguousarray(pert)
        self._state = np.ascontiguousarray(init)
        self._t_s = 0.0
        self._steps = 0
        self._fallen = dynamics.fall_mask(self._state, self._kp)
        self._forces = dynamics.corner_forces(self._state, self._kp)

    # --- stepping ---------------------------------------------------------------------------
    def step(self, torques_nm) -> None:
        """Advance every robot that has not fallen by params.dt_s with ankle torques (n, 2), Nm."""
        torques = _as_float_array(torques_nm, "torques_nm", (self._n, 2))
        if self._backend == "numba":
            from sim.posture.kernel import posture_step_inplace

            posture_step_inplace(self._state, torques, self._perturbation, self._kp, self._t_s,
                                 self._fallen, self._forces)
        else:
            dynamics.step_numpy(self._state, torques, self._perturbation, self._kp, self._t_s,
                                self._fallen, self._forces)
        self._steps += 1
        self._t_s = self._steps * self._params.dt_s  # no float drift from repeated addition

    # --- read-only outputs ------------------------------------------------------------------
    @property
    def backend(self) -> str:
        """Which step the plant runs: ``"numpy"`` or ``"numba"`` (BACKENDS)."""
        return self._backend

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
        """(n, 10) full state, read-only view (columns in sim.posture.dynamics)."""
        return _read_only(self._state)

    @property
    def perturbation(self) -> np.ndarray:
        """(n, 8) perturbation constants (alpha, beta, gamma, delta) for x, then y."""
        return _read_only(self._perturbation)

    @property
    def corner_forces_n(self) -> np.ndarray:
        """(n, 4) vertical corner forces, N, corners counter-clockwise from (+x, +y)."""
        return _read_only(self._forces)

    @property
    def leg_angles_rad(self) -> np.ndarray:
        """(n, 2) absolute leg angles from vertical: rotation about x (a), about y (b)."""
        return _read_only(self._state[:, 3:5])

    @property
    def leg_rates_rad_s(self) -> np.ndarray:
        return _read_only(self._state[:, 8:10])

    @property
    def foot_angles_rad(self) -> np.ndarray:
        """(n, 2) foot roll (about x) and pitch (about y)."""
        return _read_only(self._state[:, 1:3])

    @property
    def foot_z_m(self) -> np.ndarray:
        """(n,) foot centre height above the springs' rest position (negative = compressed)."""
        return _read_only(self._state[:, 0])

    @property
    def fallen(self) -> np.ndarray:
        return _read_only(self._fallen)

    @property
    def perturbation_torques_nm(self) -> np.ndarray:
        """(n, 2) perturbation torques at the current time (eq. 4-5)."""
        return dynamics.perturbation_torques(self._perturbation, self._t_s)

    @property
    def energy_j(self) -> np.ndarray:
        """(n,) mechanical energy (kinetic + gravity + springs), J."""
        return dynamics.mechanical_energy_j(self._state, self._params)

    @property
    def ankle_angles_rad(self) -> np.ndarray:
        """(n, 2) ankle joint angles, leg relative to foot: (a - phi, b - theta). The ankle torques
        do work tau . d/dt(ankle angles); these are what the ankle potentiometers would read."""
        return self._state[:, 3:5] - self._state[:, 1:3]
