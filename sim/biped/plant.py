"""The 15-DOF biped as a MuJoCo plant: joint torques in, joint angles and foot corner forces out.

Same shape of interface as the posture model (``sim.posture.PosturePlant``): ``step(torques)``
advances one ``params.dt_s``; everything else is a read-only property. MuJoCo integrates with its
``implicitfast`` integrator (semi-implicit Euler with the joint damping implicit), single-threaded,
so a run is reproducible bit for bit.

Corner forces: each foot rests on four sphere pads at its corners, the only geoms of the foot
that touch the floor; a MuJoCo ``touch`` sensor on a site enclosing each pad reports the normal
contact force of that pad (N, >= 0). In static stance the eight readings sum to the body weight.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sim.biped.params import CORNER_NAMES, FOOT_NAMES, JOINT_NAMES, N_JOINTS, BipedParams, standing_pose_rad


class BipedPlant:
    """One simulated biped. ``BipedPlant(BipedParams(), seed=0)``; then ``step(torques_nm)``."""

    def __init__(self, params: BipedParams | None = None, seed: int | None = None) -> None:
        self._params = BipedParams() if params is None else params
        if not isinstance(self._params, BipedParams):
            raise ValueError(f"params must be a BipedParams, got {type(self._params).__name__}")
        model = mujoco.MjModel.from_xml_path(self._params.model_path)
        model.opt.timestep = self._params.dt_s
        self._model = model
        self._data = mujoco.MjData(model)
        self._bind_names()
        if self._params.armature_kg_m2 is not None:
            model.dof_armature[self._dof_adr] = np.asarray(self._params.armature_kg_m2, dtype=float)
        if self._params.damping_nm_s_per_rad is not None:
            model.dof_damping[self._dof_adr] = np.asarray(self._params.damping_nm_s_per_rad, dtype=float)
        self._n_steps = 0
        self._fallen = False
        self.reset(seed=seed)

    def _bind_names(self) -> None:
        m = self._model
        joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        act_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
        if min(joint_ids) < 0 or min(act_ids) < 0 or m.nu != N_JOINTS:
            raise ValueError(f"model_path: the model must have the joints and motors {JOINT_NAMES}")
        self._qpos_adr = m.jnt_qposadr[joint_ids].copy()
        self._dof_adr = m.jnt_dofadr[joint_ids].copy()
        self._act_ids = np.asarray(act_ids)
        self._act_in_order = bool(np.array_equal(self._act_ids, np.arange(N_JOINTS)))
        self._joint_range = m.jnt_range[joint_ids].copy()
        sensor_adr = []
        for foot in FOOT_NAMES:
            for corner in CORNER_NAMES:
                sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{foot}_corner_{corner}")
                if sid < 0:
                    raise ValueError(f"model_path: the model lacks the touch sensor {foot}_corner_{corner}")
                sensor_adr.append(m.sensor_adr[sid])
        self._sensor_adr = np.asarray(sensor_adr)
        self._corner_site_ids = np.asarray([
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{foot}_corner_{corner}")
            for foot in FOOT_NAMES for corner in CORNER_NAMES])
        self._pad_geom_ids = np.asarray([
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{foot}_pad_{corner}")
            for foot in FOOT_NAMES for corner in CORNER_NAMES])
        self._pelvis_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
        self._trunk_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        if min(self._pelvis_id, self._trunk_id, *self._pad_geom_ids, *self._corner_site_ids) < 0:
            raise ValueError("model_path: the model must have bodies pelvis, trunk and the foot pads and sites")

    # ------------------------------------------------------------------ life cycle
    def reset(self, seed: int | None = None, *, joint_angles_rad: np.ndarray | None = None) -> None:
        """Stand the robot on the floor at rest, feet flat, pads just touching; time back to 0.

        ``joint_angles_rad`` (15,) defaults to the standing pose of ``params.stance_knee_rad``;
        with ``params.initial_joint_noise_rad`` > 0 a Gaussian perturbation drawn from ``seed``
        is added. The pelvis is placed so the lowest pad touches z = 0.
        """
        self._rng = np.random.default_rng(seed)
        if joint_angles_rad is None:
            pose = standing_pose_rad(self._params.stance_knee_rad)
        else:
            pose = np.asarray(joint_angles_rad, dtype=float)
            if pose.shape != (N_JOINTS,):
                raise ValueError(f"joint_angles_rad must have shape ({N_JOINTS},), got {pose.shape}")
            if not np.all(np.isfinite(pose)):
                raise ValueError("joint_angles_rad must be finite")
        if self._params.initial_joint_noise_rad > 0.0:
            pose = pose + self._rng.normal(0.0, self._params.initial_joint_noise_rad, N_JOINTS)
        pose = np.clip(pose, self._joint_range[:, 0], self._joint_range[:, 1])
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        d.qpos[0:3] = (0.0, 0.0, 1.0)
        d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        d.qpos[self._qpos_adr] = pose
        mujoco.mj_kinematics(m, d)
        pad_bottom_z = d.geom_xpos[self._pad_geom_ids, 2] - m.geom_size[self._pad_geom_ids, 0]
        d.qpos[2] -= float(pad_bottom_z.min())
        mujoco.mj_forward(m, d)
        self._n_steps = 0
        self._fallen = False
        self._update_fallen()

    def step(self, torques_nm: np.ndarray) -> None:
        """Apply joint torques (15,) in ``JOINT_NAMES`` order for one step of ``params.dt_s``.

        Torques beyond a joint's peak drive torque (``torque_limits_nm``) are clipped, as the
        drive would saturate.
        """
        tau = np.asarray(torques_nm, dtype=float)
        if tau.shape != (N_JOINTS,):
            raise ValueError(f"torques_nm must have shape ({N_JOINTS},), got {tau.shape}")
        if not np.isfinite(tau).all():
            raise ValueError("torques_nm must be finite (got NaN or inf)")
        if self._act_in_order:
            self._data.ctrl[:] = tau
        else:
            self._data.ctrl[self._act_ids] = tau
        mujoco.mj_step(self._model, self._data)
        self._n_steps += 1
        self._update_fallen()

    def set_trunk_force_n(self, force_n: np.ndarray) -> None:
        """Hold an external force (3,) in world axes on the trunk's centre of mass (a push);
        it stays until changed (zeros to release) or ``reset``."""
        f = np.asarray(force_n, dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise ValueError(f"force_n must be 3 finite numbers (world x, y, z in N), got {force_n!r}")
        self._data.xfrc_applied[self._trunk_id, :3] = f

    def _update_fallen(self) -> None:
        if not self._fallen:
            self._fallen = (self.pelvis_height_m < self._params.fallen_pelvis_height_m
                            or self.trunk_tilt_rad > self._params.fallen_tilt_rad)

    # ------------------------------------------------------------------ read-only state
    @property
    def params(self) -> BipedParams:
        return self._params

    @property
    def joint_names(self) -> tuple[str, ...]:
        return JOINT_NAMES

    @property
    def t_s(self) -> float:
        return self._n_steps * self._params.dt_s

    @property
    def joint_angles_rad(self) -> np.ndarray:
        return self._data.qpos[self._qpos_adr]

    @property
    def joint_velocities_rad_s(self) -> np.ndarray:
        return self._data.qvel[self._dof_adr]

    @property
    def corner_forces_n(self) -> np.ndarray:
        """(2, 4) normal force at each foot corner: feet (left, right) x corners (fl, rl, rr, fr)."""
        return self._data.sensordata[self._sensor_adr].reshape(len(FOOT_NAMES), len(CORNER_NAMES))

    @property
    def corner_positions_m(self) -> np.ndarray:
        """(2, 4, 3) world position of each corner pad's centre, same order as ``corner_forces_n``."""
        return self._data.site_xpos[self._corner_site_ids].reshape(len(FOOT_NAMES), len(CORNER_NAMES), 3)

    @property
    def fallen(self) -> bool:
        """Latched: pelvis below ``fallen_pelvis_height_m`` or trunk tilt beyond ``fallen_tilt_rad``."""
        return self._fallen

    @property
    def pelvis_height_m(self) -> float:
        return float(self._data.xpos[self._pelvis_id, 2])

    @property
    def trunk_tilt_rad(self) -> float:
        """Angle between the trunk's z axis and the world vertical."""
        return math.acos(max(-1.0, min(1.0, float(self._data.xmat[self._trunk_id, 8]))))

    @property
    def com_m(self) -> np.ndarray:
        """(3,) world position of the whole robot's centre of mass."""
        return self._data.subtree_com[self._pelvis_id].copy()

    @property
    def trunk_force_n(self) -> np.ndarray:
        return self._data.xfrc_applied[self._trunk_id, :3].copy()

    @property
    def torque_limits_nm(self) -> np.ndarray:
        """(15,) peak torque of each joint's drive (the clip applied by ``step``)."""
        return self._model.actuator_ctrlrange[self._act_ids, 1].copy()

    @property
    def joint_limits_rad(self) -> np.ndarray:
        """(15, 2) lower and upper limit of each joint."""
        return self._joint_range.copy()

    @property
    def armature_kg_m2(self) -> np.ndarray:
        return self._model.dof_armature[self._dof_adr].copy()

    @property
    def damping_nm_s_per_rad(self) -> np.ndarray:
        return self._model.dof_damping[self._dof_adr].copy()

    @property
    def mass_kg(self) -> float:
        return float(self._model.body_mass.sum())

    @property
    def body_weight_n(self) -> float:
        return self.mass_kg * float(-self._model.opt.gravity[2])
