"""Parameters, joint order and corner order of the 15-DOF biped plant.

The joints are those of the seed paper's Table 1 (Wahde, Pettersson et al., 2002): per leg an
ankle of 2 DOF, a knee of 1 and a hip of 3; a spine of 3. The physical numbers (masses, drive
ratios, armature, torque limits) live in the MJCF file ``sim/models/biped15.xml`` and are derived
in ``docs/biped_model.md``; this module only holds what a user changes without editing the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Joint order of every (15,) array of the plant: left leg, right leg, spine.
JOINT_NAMES: tuple[str, ...] = (
    "l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll",
    "r_hip_yaw", "r_hip_roll", "r_hip_pitch", "r_knee", "r_ankle_pitch", "r_ankle_roll",
    "spine_yaw", "spine_roll", "spine_pitch",
)
N_JOINTS = len(JOINT_NAMES)

#: Foot order (axis 0 of ``corner_forces_n``).
FOOT_NAMES: tuple[str, str] = ("l", "r")

#: Corner order (axis 1 of ``corner_forces_n``), in the foot's own frame (x forward, y left),
#: counter-clockwise from (+x, +y) as in ``sim.posture`` and ``sim.foot_sensor``:
#: front-left, rear-left, rear-right, front-right.
CORNER_NAMES: tuple[str, ...] = ("fl", "rl", "rr", "fr")

DEFAULT_MODEL_PATH = str(Path(__file__).resolve().parents[1] / "models" / "biped15.xml")


def _check_joint_tuple(name: str, value: tuple[float, ...] | None, *, allow_zero: bool) -> None:
    if value is None:
        return
    arr = np.asarray(value, dtype=float)
    if arr.shape != (N_JOINTS,):
        raise ValueError(f"{name} must have {N_JOINTS} entries (one per joint), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or (not allow_zero and np.any(arr == 0.0)):
        raise ValueError(f"{name} must be finite and non-negative, got {value!r}")


@dataclass(frozen=True)
class BipedParams:
    """Settings of the MuJoCo biped plant (SI units in the field names).

    ``armature_kg_m2`` / ``damping_nm_s_per_rad``: ``None`` keeps the model file's values (the
    rotor inertia reflected through each drive, and an assumed mechanical viscous friction).
    Set the armature to zeros when a drive-chain model (``pdu_model``) integrates the rotor
    itself and hands the plant the output torque, so the rotor is not counted twice.
    """

    dt_s: float = 0.001
    model_path: str = DEFAULT_MODEL_PATH
    #: Knee flexion of the standing pose; hip and ankle pitch are -knee/2 so the foot is flat and
    #: the hip is above the ankle (thigh and shank are both 0.30 m long).
    stance_knee_rad: float = 0.3
    #: Std. dev. of a Gaussian perturbation of the initial joint angles (drawn from the seed).
    initial_joint_noise_rad: float = 0.0
    #: ``fallen`` latches when the pelvis origin (hip-joint line, 0.65 m when standing) drops
    #: below this height ...
    fallen_pelvis_height_m: float = 0.45
    #: ... or when the trunk's z axis tilts further than this from vertical (about 40 deg).
    fallen_tilt_rad: float = 0.7
    armature_kg_m2: tuple[float, ...] | None = None
    damping_nm_s_per_rad: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive finite step in seconds, got {self.dt_s!r}")
        if not Path(self.model_path).is_file():
            raise ValueError(f"model_path does not name a file: {self.model_path!r}")
        if not (math.isfinite(self.stance_knee_rad) and 0.0 <= self.stance_knee_rad <= 1.2):
            raise ValueError(f"stance_knee_rad must be in [0, 1.2] rad, got {self.stance_knee_rad!r}")
        if not (math.isfinite(self.initial_joint_noise_rad) and self.initial_joint_noise_rad >= 0.0):
            raise ValueError(
                f"initial_joint_noise_rad must be finite and >= 0, got {self.initial_joint_noise_rad!r}")
        if not (math.isfinite(self.fallen_pelvis_height_m) and self.fallen_pelvis_height_m > 0.0):
            raise ValueError(
                f"fallen_pelvis_height_m must be positive and finite, got {self.fallen_pelvis_height_m!r}")
        if not (math.isfinite(self.fallen_tilt_rad) and 0.0 < self.fallen_tilt_rad < math.pi):
            raise ValueError(f"fallen_tilt_rad must be in (0, pi), got {self.fallen_tilt_rad!r}")
        _check_joint_tuple("armature_kg_m2", self.armature_kg_m2, allow_zero=True)
        _check_joint_tuple("damping_nm_s_per_rad", self.damping_nm_s_per_rad, allow_zero=True)


def standing_pose_rad(knee_rad: float = 0.3) -> np.ndarray:
    """(15,) joint angles of the symmetric double-support stance with the given knee flexion.

    Pitch axes are +y (x forward, z up): hip pitch -k/2 tilts the thigh forward, knee +k folds
    the shank back, ankle pitch -k/2 levels the foot, so the hip stays above the ankle.
    """
    if not (math.isfinite(knee_rad) and 0.0 <= knee_rad <= 1.2):
        raise ValueError(f"knee_rad must be in [0, 1.2] rad, got {knee_rad!r}")
    pose = np.zeros(N_JOINTS)
    for side in ("l", "r"):
        pose[JOINT_NAMES.index(f"{side}_hip_pitch")] = -0.5 * knee_rad
        pose[JOINT_NAMES.index(f"{side}_knee")] = knee_rad
        pose[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -0.5 * knee_rad
    return pose
