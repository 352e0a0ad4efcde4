"""Two standard runs of the biped with the joint-PD baseline: stand still, and survive a push.

Both run in simulated time only and return a small frozen result. The push is a horizontal force
held on the trunk's centre of mass (MuJoCo ``xfrc_applied``) for ``push_duration_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.biped.params import BipedParams, standing_pose_rad
from sim.biped.pd import JointPDGains, pd_torques
from sim.biped.plant import BipedPlant


@dataclass(frozen=True)
class StandResult:
    stayed_up: bool
    duration_s: float
    final_pelvis_height_m: float
    max_trunk_tilt_rad: float
    #: sum of the eight corner forces over the body weight, averaged over the last second
    mean_load_ratio_last_s: float
    #: largest joint-angle error from the stance over the last second
    max_joint_error_last_s_rad: float


@dataclass(frozen=True)
class PushResult:
    survived: bool
    force_n: float
    push_duration_s: float
    impulse_n_s: float
    #: simulated time at which ``fallen`` was first set (None if it never was)
    fell_at_s: float | None
    max_trunk_tilt_rad: float


def _pd_step(plant: BipedPlant, target: np.ndarray, gains: JointPDGains) -> None:
    plant.step(pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, target, gains))


def _steps(duration_s: float, dt_s: float, name: str) -> int:
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"{name} must be a finite non-negative time in s, got {duration_s!r}")
    return int(round(duration_s / dt_s))


def stand(duration_s: float = 5.0, params: BipedParams | None = None,
          gains: JointPDGains | None = None, seed: int | None = 0) -> StandResult:
    """Hold the stance with the joint PD for ``duration_s`` and report whether it stayed up."""
    params = BipedParams() if params is None else params
    gains = JointPDGains() if gains is None else gains
    plant = BipedPlant(params, seed=seed)
    target = standing_pose_rad(params.stance_knee_rad)
    n = _steps(duration_s, params.dt_s, "duration_s")
    n_last = min(n, int(round(1.0 / params.dt_s)))
    max_tilt, load_sum, max_err = 0.0, 0.0, 0.0
    for i in range(n):
        _pd_step(plant, target, gains)
        max_tilt = max(max_tilt, plant.trunk_tilt_rad)
        if i >= n - n_last:
            load_sum += float(plant.corner_forces_n.sum()) / plant.body_weight_n
            max_err = max(max_err, float(np.abs(plant.joint_angles_rad - target).max()))
    return StandResult(
        stayed_up=not plant.fallen, duration_s=plant.t_s,
        final_pelvis_height_m=plant.pelvis_height_m, max_trunk_tilt_rad=max_tilt,
        mean_load_ratio_last_s=load_sum / n_last if n_last else float("nan"),
        max_joint_error_last_s_rad=max_err)


def push_test(force_n: float, push_duration_s: float = 0.1, direction_rad: float = 0.0,
              settle_s: float = 1.0, observe_s: float = 3.0, params: BipedParams | None = None,
              gains: JointPDGains | None = None, seed: int | None = 0) -> PushResult:
    """Stand ``settle_s``, push the trunk horizontally with ``force_n`` for ``push_duration_s``
    towards heading ``direction_rad`` (0 = +x forward, pi/2 = +y left), then watch ``observe_s``.

    ``survived`` is True when the plant's ``fallen`` flag never set.
    """
    if not (math.isfinite(force_n) and force_n >= 0.0):
        raise ValueError(f"force_n must be a finite non-negative force in N, got {force_n!r}")
    if not math.isfinite(direction_rad):
        raise ValueError(f"direction_rad must be finite, got {direction_rad!r}")
    params = BipedParams() if params is None else params
    gains = JointPDGains() if gains is None else gains
    n_settle = _steps(settle_s, params.dt_s, "settle_s")
    n_push = _steps(push_duration_s, params.dt_s, "push_duration_s")
    n_observe = _steps(observe_s, params.dt_s, "observe_s")
    plant = BipedPlant(params, seed=seed)
    target = standing_pose_rad(params.stance_knee_rad)
    push = force_n * np.array([math.cos(direction_rad), math.sin(direction_rad), 0.0])
    fell_at, max_tilt = None, 0.0
    for i in range(n_settle + n_push + n_observe):
        if i == n_settle:
            plant.set_trunk_force_n(push)
        elif i == n_settle + n_push:
            plant.set_trunk_force_n(np.zeros(3))
        _pd_step(plant, target, gains)
        max_tilt = max(max_tilt, plant.trunk_tilt_rad)
        if plant.fallen and fell_at is None:
            fell_at = plant.t_s
            break
    return PushResult(survived=fell_at is None, force_n=force_n, push_duration_s=n_push * params.dt_s,
                      impulse_n_s=force_n * n_push * params.dt_s, fell_at_s=fell_at,
                      max_trunk_tilt_rad=max_tilt)
