"""A batched twin of a robot file: N robots stepping the timed-bus robot's own kernels, with the
bus replaced by its measured transport.

``Twin(robot, n)`` builds, from the same robot file and with the same layout as
``hil.robot.wiring.build_robot`` (``robot_layout``), N rows of everything: the MCUs' firmware
arrays (``mcu_emulator.core``; row ``m * n + i`` is MCU m of robot i), one actuator bank of all
robots' channels and the drive chain of a control period (``hil.robot.drive.DriveChain``, the
very code the timed-bus robot's hardware event runs), the sensors and a batched plant. No face
per row: the firmware faces of one template robot configure and boot the rows, frames act on
the rows through the frame handlers' kernels (``core.setpoint_rows``), and a fault reported by
the control ISR is turned into its transition by the table (``core.apply_reports``).

The bus, as measured on the timed-bus robot (tests/integration/test_twin_conformance.py):

- tick k samples the sensors at t = k * period and runs the control ISR; the frames the MCU sends
  after that tick's plant step (Corners, JointState) carry those readings at the DBC's scaling
  (``corners_n``, ``joint_positions_deg``: packed and unpacked through the codec's signal
  layouts, ``dbc.codec``);
- what a Brain sends on tick k's frames (Sync, Setpoint: ``setpoints``) arrives before tick
  k + 1 and acts there; the watchdog counts from its arrival (the same trip tick as any arrival
  within (k, k + 1] periods);
- at boot the firmware completes its boot at tick 0 (PRE-OPERATIONAL, bridges braked) and the
  Brain's NMT START, sent before anything, arrives during tick 0's period (``start``).

With one row and the same seed the twin draws the same noise as the timed-bus robot (the drive's
Generator, the load cells' own), so the two agree bit for bit wherever the bus delivers on time.
"""
from __future__ import annotations


import numpy as np

from hil.robot.spec import RobotSpec, load_robot_spec



class SignalPack:
    """Signals ``names`` of a message (``dbc.codec`` MessageCodec) packed and unpacked as the codec
    does it, for (n, len(names)) arrays at once: physical -> raw = round half to even of
    (value - offset) / scale (the value first saturated to the DBC's [min|max] with ``limit``),
    saturated to the bit field; raw -> raw * scale + offset."""

    def __init__(self, message, names) -> None:
        layouts = [message.signal(name) for name in names]
        for s in layouts:
            if s.is_float:
                raise ValueError(f"{message.name}.{s.name}: float signals are not packed here")
        self.scale = np.array([s.scale for s in layouts])
        self.offset = np.array([s.offset for s in layouts])
        self.raw_lo = np.array([float(s.raw_min) for s in layouts])
        self.raw_hi = np.array([float(s.raw_max) for s in layouts])
        inf = float("inf")
        self.lo = np.array([-inf if s.minimum is None or s.maximum is None else s.minimum for s in layouts])
        self.hi = np.array([inf if s.minimum is None or s.maximum is None else s.maximum for s in layouts])
        self._offset = bool(self.offset.any())

    def raw(self, values: np.ndarray, limit: bool = False) -> np.ndarray:
        v = np.minimum(np.maximum(values, self.lo), self.hi) if limit else values
        q = (v - self.offset) / self.scale if self._offset else v / self.scale
        return np.minimum(np.maximum(np.rint(q), self.raw_lo), self.raw_hi).astype(np.int64)

    def physical(self, raw: np.ndarray) -> np.ndarray:
        out = raw * self.scale
        return out + self.offset if self._offset else out


class PostureRows:
    """The posture plant (sim.posture, paper §3.1) for n robots: joints ``ankle_roll``,
    ``ankle_pitch`` as ``hil.robot.plants.PosturePlantAdapter`` has them, the drive's reflected
    inertia solved into the ankle torques within the step (``kernels.ankle_torques_rows``)."""

    def __init__(self, options: dict, step_s: float, seed: int, n: int, *, perturbation=None,
                 leg_angles_rad=None) -> None:
        from hil.robot.plants import PosturePlantAdapter
        from sim.posture import PostureParams, PosturePlant
        self.JOINTS = PosturePlantAdapter.JOINTS
        params = self.params = PostureParams(dt_s=step_s)
        kwargs = PosturePlantAdapter.plant_kwargs(options)
        if perturbation is not None:
            kwargs["perturbation"] = perturbation
        if leg_angles_rad is not None:
            kwargs["leg_angles_rad"] = leg_angles_rad
        ideal = PosturePlant(params, n=n, seed=seed, **kwargs)
        self.state = np.array(ideal.state)
        self.perturbation = np.ascontiguousarray(ideal.perturbation)
        self.fallen = np.array(ideal.fallen)
        self.forces = np.array(ideal.corner_forces_n)
        self.torques = np.zeros((len(self.state), 2))
        self._kp = params.kernel_params
        self.steps = 0
        self.t_s = 0.0

    def joint_index(self, name: str) -> int:
        from hil.robot.plants import PosturePlantAdapter
        return PosturePlantAdapter.joint_index(self, name)

    @property
    def joint_angles_rad(self) -> np.ndarray:
        """(n, 2) ankle angles leg - foot (roll about x, pitch about y): what the pots read."""
        return self.state[:, 3:5] - self.state[:, 1:3]

    @property
    def joint_velocities_rad_s(self) -> np.ndarray:
        return self.state[:, 8:10] - self.state[:, 6:8]

    def corner_forces_n(self, foot: str) -> np.ndarray:
        if foot != "left":
            raise ValueError("the posture plant has one foot, 'left'")
        return self.forces

    def step(self, drive_torques_nm: np.ndarray, inertia_kgm2: np.ndarray) -> None:
        from hil.robot.kernels import ankle_torques_rows
        from sim.posture.kernel import posture_step_inplace
        ankle_torques_rows(self.state, self.forces, self.perturbation, self.t_s, self._kp,
                           drive_torques_nm, inertia_kgm2, self.torques)
        posture_step_inplace(self.state, self.torques, self.perturbation, self._kp, self.t_s,
                             self.fallen, self.forces)
        self.steps += 1
        self.t_s = self.steps * self.params.dt_s    # as PosturePlant: no drift

    def select(self, idx: np.ndarray) -> None:
        for name in ("state", "perturbation", "fallen", "forces", "torques"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[idx]))


class BipedRows:
    """The 15-DOF MuJoCo biped (sim.biped) for n robots: one model and ``MjData`` per row (a
    ``BipedPlant`` each), the drive's reflected inertia as the models' armature
    (``use_drive_inertia``, as ``hil.robot.plants.BipedPlantAdapter``)."""

    wants_inertia = False       # the armature carries it

    def __init__(self, options: dict, step_s: float, seed: int, n: int) -> None:
        from sim.biped import JOINT_NAMES, BipedParams, BipedPlant
        self.JOINTS = JOINT_NAMES
        self._step_s, self._seed = step_s, seed
        self.rows = [BipedPlant(BipedParams(dt_s=step_s), seed=seed) for _ in range(n)]

    def use_drive_inertia(self, joint_inertia_kgm2: np.ndarray) -> None:
        from sim.biped import BipedParams, BipedPlant
        armature = tuple(float(v) for v in np.diag(joint_inertia_kgm2))
        self.rows = [BipedPlant(BipedParams(dt_s=self._step_s, armature_kg_m2=armature), seed=self._seed)
                     for _ in self.rows]

    def joint_index(self, name: str) -> int:
        from hil.robot.plants import BipedPlantAdapter
        return BipedPlantAdapter.joint_index(self, name)

    @property
    def joint_angles_rad(self) -> np.ndarray:
        return np.stack([p.joint_angles_rad for p in self.rows])

    @property
    def joint_velocities_rad_s(self) -> np.ndarray:
        return np.stack([p.joint_velocities_rad_s for p in self.rows])

    def corner_forces_n(self, foot: str) -> np.ndarray:
        return np.stack([p.corner_forces_n[0 if foot == "left" else 1] for p in self.rows])

    @property
    def fallen(self) -> np.ndarray:
        return np.array([p.fallen for p in self.rows])

    def step(self, torques_nm: np.ndarray, inertia_kgm2) -> None:
        for p, tau in zip(self.rows, torques_nm):
            p.step(tau)

    def select(self, idx: np.ndarray) -> None:
        self.rows = [self.rows[i] for i in idx]

    @property
    def stand_pose_rad(self) -> np.ndarray:
        """(J,) the standing pose the models start in (``sim.biped.standing_pose_rad``)."""
        from sim.biped import standing_pose_rad
        return standing_pose_rad(self.rows[0].params.stance_knee_rad)

    @property
    def trunk_tilt_rad(self) -> np.ndarray:
        """(n,) angle of each trunk's z axis from the vertical."""
        return np.array([p.trunk_tilt_rad for p in self.rows])

    def set_trunk_force_n(self, force_n: np.ndarray) -> None:
        """(n, 3) world force on each trunk, held until set again (``BipedPlant.set_trunk_force_n``)."""
        for p, f in zip(self.rows, np.asarray(force_n, dtype=float)):
            p.set_trunk_force_n(f)


TWIN_PLANTS = {"posture": PostureRows, "biped": BipedRows}    # the plants a twin batches


class Twin:
    """``n`` robots of one robot file (see the module doc).

    Twin(robot, n, seed=0, *, perturbation=None, leg_angles_rad=None, sensor_noise=True)

    ``seed`` as ``build_robot``'s (the drive's noise, the load cells', the plant's draw);
    ``perturbation``, ``leg_angles_rad``: the posture plant's (n, 8) / (n, 2) start, overriding
    the robot file's. ``sensor_noise=False``: the ADCs and load cells without noise.
    """

    def __init__(self, robot: str | RobotSpec, n: int, seed: int = 0, *, perturbation=None,
                 leg_angles_rad=None, sensor_noise: bool = True) -> None:
        import dbc
        from dbc.codec import Codec
        from hil.robot.drive import DriveChain
        from hil.robot.wiring import TORQUE_TABLE_POINTS, check_robot, q_map, robot_layout
        from mcu_emulator.core import BOARD_TEMP_COUNTS, FirmwareArrays
        from mcu_emulator.firmware import Firmware
        from pdu_model import ActuatorBank
        from sim.foot_sensor import LoadCellArray, LoadCellParams

        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        spec = robot if isinstance(robot, RobotSpec) else load_robot_spec(robot)
        if spec.plant.kind not in TWIN_PLANTS:
            raise ValueError(f"robot {spec.name}: [plant] kind = {spec.plant.kind!r}: the twin batches "
                             f"only {', '.join(TWIN_PLANTS)} plants")
        backend = spec.plant.options.get("backend", "numba")
        if backend != "numba":
            raise ValueError(f"robot {spec.name}: [plant] backend = {backend!r}: the twin batches the "
                             "numba kernels only")
        if spec.plant.kind != "posture" and (perturbation is not None or leg_angles_rad is not None):
            raise ValueError(f"robot {spec.name}: perturbation and leg_angles_rad are the posture plant's")
        db = dbc.load()
        check_robot(spec, db)
        self.spec, self.n, self.seed = spec, int(n), int(seed)
        self._codec = Codec.of(db)
        plant_seed = int(np.random.default_rng([seed, 1]).integers(2**31))   # as build_robot
        kwargs = {} if spec.plant.kind != "posture" else {"perturbation": perturbation,
                                                           "leg_angles_rad": leg_angles_rad}
        self.plant = TWIN_PLANTS[spec.plant.kind](spec.plant.options, spec.plant.step_us * 1e-6, plant_seed,
                                                  self.n, **kwargs)
        foot_params = LoadCellParams()
        layout = self.layout = robot_layout(spec, db, self.plant, foot_params)
        m_count = self.mcu_count = len(layout.mcus)
        channels = max(len(m.spec.channels) for m in layout.mcus)
        # the template robot: its faces configure and boot the rows (BOOT -> PRE-OPERATIONAL at tick 0)
        template = self.template = FirmwareArrays(m_count, channels, TORQUE_TABLE_POINTS)
        self.faces = []
        for row, m in enumerate(layout.mcus):
            face = Firmware(m.config, db, arrays=template, row=row)
            template.RI[BOARD_TEMP_COUNTS, row] = m.board_temperature_counts
            face.begin_control_tick(0)
            face.poll_tx(0)
            self.faces.append(face)
        self.arrays = FirmwareArrays(m_count * self.n, channels, TORQUE_TABLE_POINTS)
        self._tile_rows()
        s_count = self.slots_per_robot = len(layout.actuators)
        self._mcu_of_slot = np.zeros(s_count, np.int64)
        self._ch_of_slot = np.zeros(s_count, np.int64)
        for mi, m in enumerate(layout.mcus):
            for c, s in enumerate(m.slots):
                self._mcu_of_slot[s], self._ch_of_slot[s] = mi, c
        self._all_actuators = list(layout.actuators) * self.n
        bank = ActuatorBank(self._all_actuators, backend="numba")
        supply = np.tile([layout.mcus[self._mcu_of_slot[s]].spec.supply_v for s in range(s_count)], self.n)
        self.drive = DriveChain(bank, bank.initial_state(), supply, self._slot_rows(np.arange(self.n)),
                                np.tile(self._ch_of_slot, self.n), layout.divider, layout.period_ns,
                                np.random.default_rng([seed, 0x48494C]))
        if not sensor_noise:
            from hil.robot import kernels
            self.drive.K[kernels.K_POT_NOISE_LSB] = self.drive.K[kernels.K_SENSE_NOISE_LSB] = 0.0
        self._feet = []          # (mcu index, foot name, LoadCellArray)
        for mi, m in enumerate(layout.mcus):
            if m.spec.foot is not None:
                rng = np.random.default_rng([seed, 2, mi]) if sensor_noise else None
                self._feet.append((mi, m.spec.foot, LoadCellArray(foot_params, rng)))
        self.q_map = q_map(layout.mixes, s_count, len(self.plant.JOINTS))
        self._q_map_t = np.ascontiguousarray(self.q_map.T)
        self._m_eq = np.array([p.screw_equivalent_mass_kg for p in layout.actuators])
        self._jac_rest = np.array([p.linkage.jacobian_m_per_rad(0.0) for p in layout.actuators])
        if hasattr(self.plant, "use_drive_inertia"):   # as build_robot: the drive's inertia at rest
            j_q = self._m_eq * self._jac_rest * self._jac_rest
            self.plant.use_drive_inertia((self.q_map.T * j_q) @ self.q_map)
        self._pending: list = []     # frames for the next tick: (kind, args)
        self._packs: dict = {}       # SignalPack of each frame and field list the Brain side uses
        self._clamped = np.zeros(self.n * m_count, np.int64)
        self.steps = 0
        self.drive.warm_up()

    # --- layout ------------------------------------------------------------------------------
    def _tile_rows(self) -> None:
        """Every row of MCU m a copy of the template's row m (rows m * n .. (m + 1) * n - 1)."""
        t, a, n = self.template, self.arrays, self.n
        for src, dst in ((t.F, a.F), (t.I, a.I)):
            dst[:] = np.repeat(src, n, axis=1)
        a.RF[:] = np.repeat(t.RF, n, axis=1)
        a.RI[:] = np.repeat(t.RI, n, axis=1)
        a.KX[:], a.KY[:], a.FOOT[:] = (np.repeat(x, n, axis=0) for x in (t.KX, t.KY, t.FOOT))

    def _slot_rows(self, robots: np.ndarray) -> np.ndarray:
        """Firmware row of each bank slot for a batch of ``len(robots)`` robots (robot-major slots)."""
        n = len(robots)
        return (self._mcu_of_slot[None, :] * n + np.arange(n)[:, None]).ravel()

    def rows_of(self, mcu: int) -> slice:
        """The firmware rows of MCU ``mcu`` (one per robot, in batch order)."""
        return slice(mcu * self.n, (mcu + 1) * self.n)

    # --- the Brain's side of the bus ------------------------------------------------------------
    def start(self) -> None:
        """NMT START to every MCU (as a Brain's start): delivered with the next tick's frames."""
        self._pending.append(("nmt", "START"))

    def setpoints(self, mcu: int, pair: int, mode: str, values, fields=None) -> None:
        """A Setpoint frame of joint pair ``pair`` to MCU ``mcu`` of every robot: ``mode``
        ("OFF", "DUTY", "POSITION", "TORQUE") and (n, len(fields)) physical values of signals
        ``fields`` (default: the mode's signals in frame order; others 0), packed as the Brain
        packs them (DBC scaling, limited to [min|max]); it acts at the next tick."""
        fields = None if fields is None else tuple(fields)
        key = ("setpoint", mcu, pair, mode, fields)
        if key not in self._packs:
            msg = self._codec[f"{self._prefix(mcu)}_Setpoint{pair}"]
            mode_value = msg.choices(msg.multiplexer)[mode]
            names = [s for s in msg.signal_names(mode_value) if s != msg.multiplexer]
            given = names if fields is None else list(fields)
            if not set(given) <= set(names):
                raise ValueError(f"setpoints: {msg.name} {mode} carries {', '.join(names)}, not "
                                 f"{', '.join(sorted(set(given) - set(names)))}")
            self._packs[key] = (mode_value, len(names), [names.index(f) for f in given], SignalPack(msg, given))
        mode_value, width, columns, pack = self._packs[key]
        v = np.asarray(values, dtype=float).reshape(self.n, -1)
        if v.shape[1] != len(columns):
            raise ValueError(f"setpoints: {len(columns)} values per robot, got {v.shape[1]}")
        raw = np.zeros((self.n, width), np.int64)
        raw[:, columns] = pack.raw(v, limit=True)
        self._pending.append(("setpoint", (mcu, pair, mode_value, raw)))

    def position_pairs(self) -> list[tuple[int, int, tuple, tuple, str]]:
        """``(mcu, pair, fields, plant joints, message name)`` of every per-pair Setpoint frame a Brain sends to
        hold a pose in POSITION (as ``hil.robot.wiring.position_setpoint_frames``: a frame whose
        position signals are not all the MCU's channels is left out): ``fields`` its POSITION
        signals in frame order, ``plant joints`` the plant joint each one drives."""
        out = []
        for mi, m in enumerate(self.layout.mcus):
            prefix = self._prefix(mi)
            plant_joint = {c.joint: c.plant_joint for c in m.spec.channels}
            for pair in range((len(m.spec.channels) + 1) // 2):
                msg = self._codec[f"{prefix}_Setpoint{pair}"]
                fields = tuple(s for s in msg.signal_names(msg.choices(msg.multiplexer)["POSITION"])
                               if s != msg.multiplexer)
                joints = tuple(plant_joint.get(f"{prefix}_{f[:-len('_Position')]}") for f in fields)
                if None not in joints:
                    out.append((mi, pair, fields, joints, msg.name))
        return out

    def feet(self) -> list[tuple[int, str, tuple]]:
        """``(mcu, foot, corner signal names)`` of every MCU with a foot, the names in the order
        ``corners_n`` gives the forces (its Corners frame's)."""
        out = []
        for mi, m in enumerate(self.layout.mcus):
            if m.spec.foot is not None:
                out.append((mi, m.spec.foot, tuple(self._codec[self._corners_name(mi)].signal_names())))
        return out

    def _corners_name(self, mcu: int) -> str:
        return f"{self.layout.mcus[mcu].spec.foot.capitalize()}Foot_Corners"

    def _prefix(self, mcu: int) -> str:
        return self.layout.mcus[mcu].spec.channels[0].joint.partition("_")[0]

    def _deliver(self, t_ns: int) -> None:
        from mcu_emulator.core import setpoint_rows
        a = self.arrays
        for kind, args in self._pending:
            if kind == "nmt":
                for mi in range(self.mcu_count):
                    self._broadcast_nmt(mi, args, t_ns)
            else:
                mcu, pair, mode, raw = args
                r = self.rows_of(mcu)
                setpoint_rows(r.start, r.stop, pair, mode, raw, t_ns, a.F, a.RI, self._clamped[r])
        self._pending.clear()

    def _broadcast_nmt(self, mcu: int, command: str, t_ns: int) -> None:
        """An NMT command as the template face handles it, its effect on the row copied to every
        row of MCU ``mcu`` (a state transition writes the same values whatever the row's readings:
        the template and the rows share their state, only the samples differ)."""
        face, t, a = self.faces[mcu], self.template, self.arrays
        nmt = self._codec["Nmt"]
        data = nmt.packer(("Command", "NodeId"), raw=("Command", "NodeId"))(
            nmt.choices("Command")[command], face.protocol.node_id)
        before = [x[:, mcu].copy() for x in (t.F, t.I, t.RF, t.RI)]
        face.on_frame(nmt.frame_id, data, t_ns)
        face.poll_tx(t_ns)
        rows = self.rows_of(mcu)
        for old, src, dst in zip(before, (t.F, t.I, t.RF, t.RI), (a.F, a.I, a.RF, a.RI)):
            new = src[:, mcu]
            changed = old != new
            if changed.any():     # dst[:, rows] is a view: written in place
                np.copyto(dst[:, rows], np.expand_dims(new, 1), where=np.expand_dims(changed, 1))

    # --- one control period ---------------------------------------------------------------------
    def step(self) -> None:
        """One control period of every robot (the timed-bus robot's hardware event, batched)."""
        from mcu_emulator.core import FOOT_COUNTS
        drive, plant, arrays = self.drive, self.plant, self.arrays
        t_ns = self.steps * self.layout.period_ns
        if self.steps:       # what was sent before tick 0 goes out during it (the MCU boots then)
            self._deliver(t_ns)
        pot_noise = drive.noise_rows(1)[0]
        angles, velocities = plant.joint_angles_rad, plant.joint_velocities_rad_s
        drive.slot_angles[:] = angles[:, self.layout.joint_of_slot].ravel()
        for mi, foot, cells in self._feet:
            arrays.FOOT[self.rows_of(mi), FOOT_COUNTS] = cells.counts(plant.corner_forces_n(foot))
        drive.q[:] = np.matmul(self.q_map[None], angles[:, :, None]).ravel()
        drive.qd[:] = np.matmul(self.q_map[None], velocities[:, :, None]).ravel()
        inertia = self._drive_inertia() if getattr(plant, "wants_inertia", True) else None
        tau = drive.period(t_ns, self.steps > 0, arrays, pot_noise, self._apply_reports)
        torques = np.matmul(self._q_map_t[None], tau.reshape(self.n, -1, 1))[:, :, 0]
        plant.step(torques, inertia)
        self.steps += 1

    def _apply_reports(self, t_ns: int) -> None:
        from mcu_emulator.core import apply_reports
        apply_reports(0, self.arrays.rows, self.arrays.RI, self.arrays.FSM)

    def _drive_inertia(self) -> np.ndarray:
        """(n, J, J) joint-space reflected inertia sum_i J_i m_i m_i^T, J_i = m_eq,i (dx/dq)^2 with
        the bank's Jacobians of the last sub-step (at q = 0 before the first period); the same
        stacked products as the timed-bus robot's."""
        s = self.slots_per_robot
        jac = self.drive.buf[1].reshape(self.n, s) if self.steps else np.broadcast_to(self._jac_rest, (self.n, s))
        j_q = self._m_eq * jac * jac
        return np.matmul(self.q_map.T[None] * j_q[:, None, :], self.q_map[None])

    # --- what the Brain reads ---------------------------------------------------------------------
    def corners_n(self, mcu: int) -> np.ndarray:
        """(n, 4) the MCU's Corners frame of the last tick as the Brain unpacks it (N)."""
        from mcu_emulator.core import FOOT_FORCES
        key = ("corners", mcu)
        if key not in self._packs:
            msg = self._codec[self._corners_name(mcu)]
            self._packs[key] = SignalPack(msg, msg.signal_names())
        pack = self._packs[key]
        return pack.physical(pack.raw(self.arrays.FOOT[self.rows_of(mcu), FOOT_FORCES]))

    def joint_positions_deg(self, mcu: int, pair: int, fields=None) -> np.ndarray:
        """(n, joints) the JointState frame of ``pair`` of the last tick as the Brain unpacks it:
        ``fields`` (position signal names, default the frame's order) in deg."""
        from mcu_emulator.core import THETA
        key = ("joints", mcu, pair, None if fields is None else tuple(fields))
        if key not in self._packs:
            msg = self._codec[f"{self._prefix(mcu)}_JointState{pair}"]
            names = [s for s in msg.signal_names() if s.endswith("_Position")]
            given = names if fields is None else list(fields)
            self._packs[key] = ([2 * pair + names.index(f) for f in given], SignalPack(msg, given))
        channels, pack = self._packs[key]
        return pack.physical(pack.raw(self.arrays.F[THETA, self.rows_of(mcu)][:, channels]))

    # --- the batch ---------------------------------------------------------------------------------
    def select(self, index) -> None:
        """Keep only robots ``index`` (e.g. those still up), in that order."""
        from pdu_model import ActuatorBank
        idx = np.asarray(index, dtype=np.int64)
        if idx.ndim != 1 or idx.size == 0 or idx.min() < 0 or idx.max() >= self.n:
            raise ValueError(f"index must be a non-empty 1-d array of robot indices in [0, {self.n})")
        m, s = self.mcu_count, self.slots_per_robot
        rows = (np.arange(m)[:, None] * self.n + idx[None, :]).ravel()
        a = self.arrays
        a.F, a.I, a.RF, a.RI = (np.ascontiguousarray(x[:, rows]) for x in (a.F, a.I, a.RF, a.RI))
        a.KX, a.KY, a.FOOT = (np.ascontiguousarray(x[rows]) for x in (a.KX, a.KY, a.FOOT))
        a.rows = len(rows)
        self._clamped = self._clamped[rows]
        slots = (idx[:, None] * s + np.arange(s)[None, :]).ravel()
        bank = ActuatorBank(self._all_actuators[:len(slots)], backend="numba")
        self.plant.select(idx)
        self.n = int(idx.size)
        self.drive.select(slots, bank, self._slot_rows(idx))

    @property
    def clamped_setpoints(self) -> np.ndarray:
        """(rows,) setpoint values each row's firmware clamped (its Counters.ClampedSetpoints)."""
        return self._clamped

