"""Fitness of the seed paper (§3.1) and the perturbation sets it is averaged over.

"The fitness measure was taken essentially as the integrated inverse of the deviation from the
desired posture, ... a 10 degree rotation around the y-axis." We integrate, until the leg falls,

    f = (1 / T) * integral_0^{min(T, t_fall)} d_ref / (d_ref + d(t)) dt,
    d(t) = sqrt(a(t)^2 + (b(t) - 10 deg)^2)   (leg angles about x and y from the vertical)

so the integrand is the inverse deviation, regularised by ``d_ref`` (1 degree) to stay finite at
``d = 0`` and scaled to 1 there: a perfect hold for the whole episode scores 1, a fall at time t
scores at most t / T, and holding the posture within 1 degree scores at least 0.5.

A perturbation set is the 8 constants of eq. 4-5, (alpha, beta, gamma, delta) for x then y, drawn
per set as alpha, gamma ~ U[-A, A], beta, delta ~ U[w_min, w_max] from ``PostureParams``
(A = 1 Nm: the paper's "torques of order 1 Nm").
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sim.posture import PostureParams, dynamics

from controllers.options import (  # noqa: F401  (defined there, numpy-free, for the CLI)
    DEFAULT_EPISODE_S, DEFAULT_HELDOUT_SETS, DEFAULT_ROBOT, DEFAULT_TRAIN_SETS, ENGINES, PLANTS,
)

DEFAULT_DEVIATION_REF_DEG = 1.0


@dataclass(frozen=True)
class EpisodeConfig:
    """How one individual is scored: ``n_train_sets`` episodes of ``episode_s`` simulated seconds."""

    episode_s: float = DEFAULT_EPISODE_S
    n_train_sets: int = DEFAULT_TRAIN_SETS
    n_heldout_sets: int = DEFAULT_HELDOUT_SETS
    deviation_ref_deg: float = DEFAULT_DEVIATION_REF_DEG
    engine: str = "fused"
    chunk_size: int = 25   # individuals per executor task (fixed, so results never depend on workers)
    # The sensor path (controllers.sensor; all 0 = the plain model): the controller reads the corner
    # forces input_delay_steps plant steps late, with Gaussian noise (std, N) and quantization (N).
    input_delay_steps: int = 0
    force_noise_n: float = 0.0
    force_quantum_n: float = 0.0
    # Ankle-angle inputs (controllers with sensors "forces+ankle" only): noise std and quantization
    # step in degrees (the bus: 0.05 deg, DBC LeftLeg_JointState0). Left out of to_dict() at 0.
    angle_noise_deg: float = 0.0
    angle_quantum_deg: float = 0.0
    plant: str = "ideal"   # left out of to_dict() when "ideal"
    # The driven plant's robot file (a name under hil/robots or a path); left out of to_dict()
    # when it is the default.
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        if not (math.isfinite(self.episode_s) and self.episode_s > 0):
            raise ValueError(f"episode_s: must be a positive number of seconds, got {self.episode_s!r}")
        for name in ("n_train_sets", "n_heldout_sets", "chunk_size"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}: must be a positive integer, got {value!r}")
        if not isinstance(self.input_delay_steps, int) or not 0 <= self.input_delay_steps <= 1000:
            raise ValueError(f"input_delay_steps: must be an integer in [0, 1000], got {self.input_delay_steps!r}")
        for name in ("force_noise_n", "force_quantum_n"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be a non-negative number of newtons, got {value!r}")
        for name in ("angle_noise_deg", "angle_quantum_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: must be a non-negative number of degrees, got {value!r}")
        if not (math.isfinite(self.deviation_ref_deg) and self.deviation_ref_deg > 0):
            raise ValueError(f"deviation_ref_deg: must be positive, got {self.deviation_ref_deg!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.plant not in PLANTS:
            raise ValueError(f"plant: expected one of {', '.join(PLANTS)}, got {self.plant!r}")
        if not isinstance(self.robot, str) or not self.robot:
            raise ValueError(f"robot: expected a robot name or file, got {self.robot!r}")
        if self.plant != "driven" and self.robot != DEFAULT_ROBOT:
            raise ValueError(f"robot: {self.robot} needs the driven plant (--plant driven); the ideal "
                             "plant is the paper's posture leg")
        if self.plant == "driven" and self.sensor_model:
            raise ValueError("plant: the driven plant has its own sensor path (the HIL's); leave the "
                             "delay, noise and quantum options at 0")

    def steps(self, params: PostureParams) -> int:
        return int(round(self.episode_s / params.dt_s))

    def to_dict(self) -> dict:
        """The fields as a dict; the ankle-angle ones only when set (so documents of force-only
        runs are what they were before those fields existed)."""
        out = asdict(self)
        for name in ("angle_noise_deg", "angle_quantum_deg"):
            if not out[name]:
                del out[name]
        if out["plant"] == "ideal":
            del out["plant"]
        if out["robot"] == DEFAULT_ROBOT:
            del out["robot"]
        return out

    @property
    def sensor_model(self) -> bool:
        return bool(self.input_delay_steps or self.force_noise_n or self.force_quantum_n
                    or self.angle_noise_deg or self.angle_quantum_deg)

    @property
    def angle_noise_rad(self) -> float:
        return math.radians(self.angle_noise_deg)

    @property
    def angle_quantum_rad(self) -> float:
        return math.radians(self.angle_quantum_deg)


def draw_perturbations(rng: np.random.Generator, count: int, params: PostureParams) -> np.ndarray:
    """``count`` perturbation sets (count, 8) of eq. 4-5 (layout: see the module doc)."""
    amp = params.perturbation_amplitude_max_nm
    w_lo, w_hi = params.perturbation_frequency_min_rad_s, params.perturbation_frequency_max_rad_s
    sets = np.empty((count, 8))
    sets[:, 0::2] = rng.uniform(-amp, amp, (count, 4))     # alpha_x, gamma_x, alpha_y, gamma_y
    sets[:, 1::2] = rng.uniform(w_lo, w_hi, (count, 4))    # beta_x, delta_x, beta_y, delta_y
    return sets


def deviation_rad(leg_angles_rad: np.ndarray, target_rad: tuple[float, float]) -> np.ndarray:
    """Angular distance (n,) of the leg from the target posture."""
    return np.hypot(leg_angles_rad[:, 0] - target_rad[0], leg_angles_rad[:, 1] - target_rad[1])


def upright_increment(deviation_rad: np.ndarray, d_ref_rad: float, dt_s: float) -> np.ndarray:
    """One step's share of the score of robots still up: ``dt d_ref / (d_ref + d)``, the module
    doc's integrand for a deviation ``d`` (the driven biped's: its trunk tilt)."""
    return dt_s * d_ref_rad / (d_ref_rad + deviation_rad)


COMPACT_FRACTION = 0.25      # the driven plant cuts its batch down once this share of it has fallen


def record_falls(up: np.ndarray, fallen: np.ndarray, ids: np.ndarray, fall_time_s: np.ndarray,
                 t_s: float) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """After a step of a driven batch: rows ``up`` that have ``fallen`` get their robot's (``ids``)
    fall time ``t_s``. Returns ``(rows still up, rows to keep when the batch is to be cut down to
    them (COMPACT_FRACTION of it fallen) else None, whether every robot is down)``."""
    new = up & fallen
    if not new.any():
        return up, None, False
    fall_time_s[ids[new]] = t_s
    up = up & ~fallen
    if not up.any():
        return up, None, True
    if (~up).sum() >= COMPACT_FRACTION * up.size:
        return up, np.flatnonzero(up), False
    return up, None, False


@dataclass
class EpisodeResult:
    """Per individual and perturbation set: ``score`` (P, K) in [0, 1], ``fall_time_s`` (P, K)
    (``inf`` if it never fell), and ``robot_steps`` simulated."""

    score: np.ndarray
    fall_time_s: np.ndarray
    robot_steps: int

    @property
    def fitness(self) -> np.ndarray:
        """Mean score over the perturbation sets, (P,)."""
        return self.score.mean(axis=1)

    @property
    def survived(self) -> np.ndarray:
        return np.isinf(self.fall_time_s)


def initial_state(n: int, params: PostureParams) -> np.ndarray:
    """The plant's state (n, 10) at rest on the target posture, where every episode starts."""
    target = np.broadcast_to(np.asarray(params.target_leg_angles_rad, dtype=float), (n, 2))
    return np.ascontiguousarray(dynamics.static_state(target, params))
