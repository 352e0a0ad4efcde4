"""The plants a robot file can name, behind one small interface for the wiring.

    plant.joint_index(name) -> int          # a plant joint by name
    plant.joint_angles_rad, plant.joint_velocities_rad_s   (J,) arrays, read after each step
    plant.torques_nm                        (J,) array the drive writes before each step
    plant.corner_forces_n(foot) -> (4,)     # counter-clockwise from front-left (as sim.posture)
    plant.step(); plant.fallen; plant.t_s
    plant.reset()                           # back to the initial posture, plant time 0
    plant.held                              # on its stand: step() leaves the state as it is

Joint angles and torques are in the joint's own sense (a positive torque drives the angle up).
"""
from __future__ import annotations

import math

import numpy as np


class PosturePlantAdapter:
    """The paper's one-leg posture model (sim.posture, §3.1) as a two-joint plant.

    Joints: ``ankle_roll`` (about x) and ``ankle_pitch`` (about y); angles are the ankle angles
    leg - foot (what the ankle pots read), torques the ankle torques (tau_x, tau_y).
    Options (robot file ``[plant]``): ``backend`` ("numba" default), ``perturbation`` ("random":
    drawn from the seed, "none", or the eight eq. 4-5 constants), ``leg_angles_deg`` (start).
    """

    JOINTS = ("ankle_roll", "ankle_pitch")
    OPTIONS = ("backend", "perturbation", "leg_angles_deg")   # the robot file's [plant] keys it reads
    held = False      # on its stand: ``step`` leaves the state (and t_s) as they are

    def __init__(self, options: dict, step_s: float, seed: int) -> None:
        from sim.posture import PostureParams, PosturePlant
        params = PostureParams(dt_s=step_s)
        kwargs = self.plant_kwargs(options)
        self.plant = PosturePlant(params, n=1, seed=seed, backend=options.get("backend", "numba"), **kwargs)
        self.reflected_inertia_kgm2 = None   # (2, 2) joint-space drive inertia, set by the wiring
        self._kp = params.kernel_params
        self.torques_nm = np.zeros(2)
        self._torques_2d = self.torques_nm.reshape(1, 2)
        self.joint_angles_rad = np.zeros(2)
        self.joint_velocities_rad_s = np.zeros(2)
        self._initial = (self.plant.state.copy(), self.plant.perturbation.copy())
        self._read()

    def reset(self) -> None:
        """Back to the initial posture and plant time 0, with the same perturbation."""
        state, perturbation = self._initial
        self.plant.reset(state=state, perturbation=perturbation)
        self._torques_2d[0] = 0.0
        self._read()

    @staticmethod
    def plant_kwargs(options: dict) -> dict:
        """``sim.posture.PosturePlant`` arguments from the robot file's ``[plant]`` options."""
        pert = options.get("perturbation", "random")
        kwargs = {}
        if pert == "none":
            kwargs["perturbation"] = 0
        elif pert != "random":
            kwargs["perturbation"] = np.asarray(pert, float)
        if "leg_angles_deg" in options:
            kwargs["leg_angles_rad"] = np.radians(np.asarray(options["leg_angles_deg"], float))
        return kwargs

    @property
    def applied_torques_nm(self) -> np.ndarray:
        """(2,) ankle torques (tau_x, tau_y) the last step applied (after the inertia solve)."""
        return self._torques_2d[0]

    def warm_up(self) -> None:
        """Compile the plant's numba step on a scratch copy (the real state is untouched)."""
        if self.plant.backend == "numba":
            from sim.posture.kernel import posture_step_inplace
            p = self.plant
            posture_step_inplace(p.state.copy(), np.zeros((1, 2)), p.perturbation.copy(),
                                 p.params.kernel_params, 0.0, p.fallen.copy(), np.zeros((1, 4)))

    def joint_index(self, name: str) -> int:
        if name not in self.JOINTS:
            raise ValueError(f"posture plant has no joint {name!r} (joints: {', '.join(self.JOINTS)})")
        return self.JOINTS.index(name)

    def _read(self) -> None:
        s = self.plant.state[0]
        # state columns z, phi, theta, a, b, then their rates (sim.posture.dynamics)
        self.joint_angles_rad[0] = s[3] - s[1]
        self.joint_angles_rad[1] = s[4] - s[2]
        self.joint_velocities_rad_s[0] = s[8] - s[6]
        self.joint_velocities_rad_s[1] = s[9] - s[7]

    def corner_forces_n(self, foot: str) -> np.ndarray:
        if foot != "left":
            raise ValueError("the posture plant has one foot, 'left'")
        return self.plant.corner_forces_n[0]

    def step(self) -> None:
        if self.held:
            return
        if self.reflected_inertia_kgm2 is not None:
            self._torques_2d[0] = self._through_drive_inertia(self.torques_nm)
        self.plant.step(self._torques_2d)
        self._read()

    def _through_drive_inertia(self, drive_torques_nm: np.ndarray) -> tuple[float, float]:
        """Ankle torques once the drive's reflected inertia has taken its share
        (``hil.robot.kernels.ankle_torques_through_drive_inertia``, solved within the step)."""
        from hil.robot.kernels import ankle_torques_through_drive_inertia
        s = self.plant.state[0]
        f = self.plant.corner_forces_n[0]
        j = self.reflected_inertia_kgm2
        return ankle_torques_through_drive_inertia(
            s[3], s[4], s[8], s[9], f[0], f[1], f[2], f[3], self.plant.perturbation[0],
            self.plant.t_s, self._kp, float(drive_torques_nm[0]), float(drive_torques_nm[1]),
            j[0, 0], j[0, 1], j[1, 0], j[1, 1])

    @property
    def fallen(self) -> bool:
        return bool(self.plant.fallen[0])

    @property
    def t_s(self) -> float:
        return self.plant.t_s

    def trace(self) -> dict:
        """What ``hil run`` records each step."""
        p = self.plant
        return {"leg_angles_rad": p.leg_angles_rad[0].copy(), "corner_forces_n": p.corner_forces_n[0].copy()}


class BipedPlantAdapter:
    """The 15-DOF MuJoCo biped (sim.biped). Joint names as ``sim.biped.JOINT_NAMES``.

    The drive model's transmission inertia becomes the model's armature (``use_drive_inertia``,
    called by the wiring with the robot file's actuators), so the actuators take the torque-only
    path as on the posture plant.
    Options: none (it starts in ``sim.biped.standing_pose_rad``).
    """

    OPTIONS = ()      # the robot file's [plant] keys it reads (besides kind and step_us)
    held = False      # on its stand: ``step`` leaves the state (and t_s) as they are

    def __init__(self, options: dict, step_s: float, seed: int) -> None:
        from sim.biped import JOINT_NAMES, BipedParams, BipedPlant
        self.JOINTS = JOINT_NAMES
        self._step_s, self._seed = step_s, seed
        self.plant = BipedPlant(BipedParams(dt_s=step_s), seed=seed)
        self.torques_nm = np.zeros(len(JOINT_NAMES))
        self.joint_angles_rad = np.zeros(len(JOINT_NAMES))
        self.joint_velocities_rad_s = np.zeros(len(JOINT_NAMES))
        self._read()

    def use_drive_inertia(self, joint_inertia_kgm2: np.ndarray) -> None:
        """Rebuild the model (before the first step) with the drive's reflected inertia as its
        armature: MuJoCo's armature is per joint, so the diagonal (identical actuators of a pair
        have no cross term: k (J1 - J2) = 0)."""
        from sim.biped import BipedParams, BipedPlant
        if self.plant.t_s != 0.0:
            raise ValueError("the drive inertia must be set before the first step")
        armature = tuple(float(v) for v in np.diag(joint_inertia_kgm2))
        self.plant = BipedPlant(BipedParams(dt_s=self._step_s, armature_kg_m2=armature), seed=self._seed)
        self._read()

    def reset(self) -> None:
        """Back to the initial pose (the seed's) at plant time 0."""
        self.plant.reset(seed=self._seed)
        self._read()

    def joint_index(self, name: str) -> int:
        if name not in self.JOINTS:
            raise ValueError(f"biped has no joint {name!r} (joints: {', '.join(self.JOINTS)})")
        return self.JOINTS.index(name)

    def _read(self) -> None:
        self.joint_angles_rad[:] = self.plant.joint_angles_rad
        self.joint_velocities_rad_s[:] = self.plant.joint_velocities_rad_s

    def corner_forces_n(self, foot: str) -> np.ndarray:
        return self.plant.corner_forces_n[0 if foot == "left" else 1]

    def step(self) -> None:
        if self.held:
            return
        self.plant.step(self.torques_nm)
        self._read()

    @property
    def fallen(self) -> bool:
        return bool(self.plant.fallen)

    @property
    def t_s(self) -> float:
        return self.plant.t_s

    def trace(self) -> dict:
        return {"joint_angles_rad": self.joint_angles_rad.copy(),
                "corner_forces_n": self.plant.corner_forces_n.copy()}


PLANTS = {"posture": PosturePlantAdapter, "biped": BipedPlantAdapter}


def make_plant(kind: str, options: dict, step_s: float, seed: int):
    if not math.isfinite(step_s) or step_s <= 0:
        raise ValueError(f"plant step must be positive, got {step_s!r}")
    return PLANTS[kind](options, step_s, seed)
