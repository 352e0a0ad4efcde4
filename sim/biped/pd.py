"""Joint-space PD baseline: tau = kp (q_ref - q) - kd dq, per joint, no model, no feed-forward.

Pure: arrays in, torques out. It holds the biped standing in double support because the feet are
flat on the floor and the stance keeps the centre of mass above the support polygon; the ankle
gains then act as a stiff ankle strategy against pushes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.biped.params import JOINT_NAMES, N_JOINTS

# Stiffness per joint kind (N m/rad) and damping (N m s/rad). With the reflected rotor inertia
# of the drives (armature 0.06-1.7 kg m^2, docs/biped_model.md) these give closed-loop joint
# frequencies of roughly 15-40 rad/s with damping ratios 0.3-1 — well inside the 1 ms step.
_KP_BY_KIND = {"hip_yaw": 100.0, "hip_roll": 400.0, "hip_pitch": 400.0, "knee": 400.0,
               "ankle_pitch": 400.0, "ankle_roll": 300.0,
               "spine_yaw": 100.0, "spine_roll": 300.0, "spine_pitch": 300.0}
_KD_BY_KIND = {"hip_yaw": 5.0, "hip_roll": 25.0, "hip_pitch": 30.0, "knee": 25.0,
               "ankle_pitch": 30.0, "ankle_roll": 20.0,
               "spine_yaw": 5.0, "spine_roll": 20.0, "spine_pitch": 20.0}


def _kind(joint_name: str) -> str:
    return joint_name[2:] if joint_name[:2] in ("l_", "r_") else joint_name


@dataclass(frozen=True)
class JointPDGains:
    """Per-joint PD gains in ``JOINT_NAMES`` order."""

    kp_nm_per_rad: tuple[float, ...] = tuple(_KP_BY_KIND[_kind(n)] for n in JOINT_NAMES)
    kd_nm_s_per_rad: tuple[float, ...] = tuple(_KD_BY_KIND[_kind(n)] for n in JOINT_NAMES)

    def __post_init__(self) -> None:
        for name in ("kp_nm_per_rad", "kd_nm_s_per_rad"):
            value = getattr(self, name)
            if len(value) != N_JOINTS:
                raise ValueError(f"{name} must have {N_JOINTS} entries, got {len(value)}")
            if not all(math.isfinite(v) and v >= 0.0 for v in value):
                raise ValueError(f"{name} must be finite and non-negative, got {value!r}")

    def scaled(self, factor: float) -> JointPDGains:
        """Both gains times ``factor`` (for gain sweeps)."""
        if not (math.isfinite(factor) and factor >= 0.0):
            raise ValueError(f"factor must be finite and non-negative, got {factor!r}")
        return JointPDGains(tuple(factor * k for k in self.kp_nm_per_rad),
                            tuple(factor * k for k in self.kd_nm_s_per_rad))


def pd_torques(joint_angles_rad: np.ndarray, joint_velocities_rad_s: np.ndarray,
               target_rad: np.ndarray, gains: JointPDGains) -> np.ndarray:
    """(15,) joint torques kp (target - q) - kd dq. Pure; no clipping (the plant saturates)."""
    q = np.asarray(joint_angles_rad, dtype=float)
    dq = np.asarray(joint_velocities_rad_s, dtype=float)
    ref = np.asarray(target_rad, dtype=float)
    for name, arr in (("joint_angles_rad", q), ("joint_velocities_rad_s", dq), ("target_rad", ref)):
        if arr.shape != (N_JOINTS,):
            raise ValueError(f"{name} must have shape ({N_JOINTS},), got {arr.shape}")
    return np.asarray(gains.kp_nm_per_rad) * (ref - q) - np.asarray(gains.kd_nm_s_per_rad) * dq
