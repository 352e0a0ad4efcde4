"""Build a robot from its description on a simulated bus: MCU firmware, PDUs and actuators, sensors,
and the plant, all stepped by the world's scheduler.

Per control period (1 ms by default; every MCU of a robot runs on the same period, phase 0), one
hardware event at ``PRIORITY_HARDWARE`` does, at t = k * period:

1. sample the sensors at t: joint pots (12-bit ADC, pdu_model.sensors: INL, noise), the foot load
   cells (sim.foot_sensor.LoadCellArray), the board temperature;
2. every MCU's control ISR: the robot's MCUs are the rows of one ``mcu_emulator.core``
   ``FirmwareArrays``; the sensors write their registers, one compiled call runs the control ISR
   of every row, and each ``Firmware`` face turns its row's report (a fault) into a transition;
3. ``current_loop_divider`` electrical sub-steps over [t, t + period): the actuator bank (LMD18200,
   motor, gearbox, lead screw, lever; all channels of the robot in one ``ActuatorBank``) with the
   PWM/DIR/BRAKE registers, then the current-sense ADC and every MCU's current ISR, in one
   compiled call for the period unless a sub-step needs the bank's scalar path (that one is done
   in Python, and the call resumes after it): ``hil.robot.drive.DriveChain``, which the batched
   twin (``hil.robot.twin``) runs too;
4. the plant advances one step over [t, t + period) with the sub-step mean of the joint torques;
5. each MCU's due frames (``poll_tx(t)``) go into its bus node's transmit queue (as CAN FD frames,
   with BRS as the DBC says, those the DBC marks FD: a robot whose traffic has them needs an FD bus).

Frames reach the firmware (``on_frame``) at their end-of-frame time through the node's listener,
so a setpoint acts at the next control ISR, as on the real MCU.

Differential pairs (paper: ankle and hip pitch/roll): the two actuators of a pair work on the
coordinates q1 = pitch + k roll and q2 = pitch - k roll (k = roll_ratio, the firmware's
``DifferentialPair``); each actuator is a lever linkage on its q. By virtual work the joint torques
are tau_pitch = tau_q1 + tau_q2 and tau_roll = k (tau_q1 - tau_q2).

The actuators take the torque-only path of ``pdu_model.actuator`` (stick spring), which needs the
plant to carry the transmission's reflected inertia (``reflected_inertia_kgm2``, m_eq (dx/dq)^2:
~0.48 kg m^2 per default actuator, against the foot plate's 0.0075). The biped model gets it as
its MuJoCo armature (at q = 0, the diagonal); the posture plant gets the joint-space matrix sum_i J_i m_i m_i^T (m_i the row of
actuator i in the q map) each period and solves it into the ankle torque within the step
(``PosturePlantAdapter``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.bus import FdFrame, Frame
from hil.clock import PRIORITY_HARDWARE
from mcu_emulator.core import BOARD_TEMP_COUNTS, STATE, THERMAL_FLAG
from hil.robot.plants import make_plant
from hil.robot.spec import McuSpec, RobotSpec, load_robot_spec

BOARD_TEMPERATURE_C = 25.0     # MCP9700-class sensor on the MCU board (firmware's default scaling)
TORQUE_TABLE_POINTS = 25       # the firmware's torque-per-amp table: -60 .. 60 deg in 5 deg steps


@dataclass
class McuUnit:
    """One MCU: its firmware (a row of the robot's firmware arrays), bus node and where its
    channels sit in the bank."""
    spec: McuSpec
    firmware: object
    node: object
    bank_slots: list[int]                    # bank index of each channel
    foot_cells: object | None = None
    tx_dropped: int = 0
    fd_tx: dict = field(default_factory=dict)    # frame id -> BRS of the CAN FD frames it sends

    @property
    def name(self) -> str:
        return self.spec.node


@dataclass
class Robot:
    spec: RobotSpec
    world: object
    plant: object
    mcus: list[McuUnit]
    bank: object
    bank_state: object
    on_step: list = field(default_factory=list)    # callbacks(t_ns) after each plant step
    steps: int = 0
    task: object = None
    stepper: object = None
    stand: object = None        # hil.robot.stand.Stand: NMT RESET_NODE puts the plant back on it

    def reset_plant(self) -> None:
        """The plant back in its initial posture at plant time 0 and the drive chain at rest, as
        when the robot was built (the firmware is the MCUs' own business: NMT RESET_NODE)."""
        self.plant.reset()
        self.plant.torques_nm[:] = 0.0
        self.bank_state = self.bank.initial_state()
        if self.stepper is not None:
            self.stepper.reset()

    # ---------------------------------------------------------------- fault injection points
    # Faults of the hardware around the firmware, for the fault campaign (hil.fault_campaign) and
    # HIL tests: each acts from the next control period on and is undone with None.
    def inject_pot_counts(self, node: str, channel: int, counts: int | None) -> None:
        """The pot reading of ``node``'s ``channel`` replaced by ``counts`` (a broken wiper wire
        reads the rail, a stuck reading a frozen code); None: the pot is healthy again."""
        slot = self.mcu(node).bank_slots[channel]
        self.stepper.drive.pot_fault_counts[slot] = -1.0 if counts is None else float(counts)

    def set_supply_v(self, node: str, volts: float | None) -> None:
        """The supply of ``node``'s PDUs (a sagging supply); None: back to the robot file's."""
        unit = self.mcu(node)
        self.stepper.drive.supply_v[unit.bank_slots] = unit.spec.supply_v if volts is None else float(volts)

    def overload_corner(self, node: str, corner: int, extra_n: float | None) -> None:
        """``extra_n`` newtons more on one load cell of ``node``'s foot than the plant puts there
        (a load beyond the cell's range saturates its ADC); None: no extra load."""
        unit = self.mcu(node)
        if unit.foot_cells is None:
            raise ValueError(f"{node} reads no foot")
        self.stepper.foot_extra_n[node][corner] = 0.0 if extra_n is None else float(extra_n)

    def mcu(self, node: str) -> McuUnit:
        for m in self.mcus:
            if m.name == node:
                return m
        raise KeyError(node)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.spec.joint_names

    def stop(self) -> None:
        if self.task is not None:
            self.task.cancel()
            self.task = None


def _dbc_layout_check(db, mcu: McuSpec) -> None:
    """Channel c must be slot c % 2 of the MCU's Setpoint pair frame c // 2 (docs/protocol.md)."""
    for c, ch in enumerate(mcu.channels):
        prefix, _, joint = ch.joint.partition("_")
        name = f"{prefix}_Setpoint{c // 2}"
        try:
            msg = db.get_message_by_name(name)
        except KeyError:
            raise ValueError(f"robot {mcu.node}: channel {c} ({ch.joint}) needs message {name} in the DBC") from None
        signals = [s.name for s in msg.signals if s.name.endswith("_Position")]
        if c % 2 >= len(signals) or signals[c % 2] != f"{joint}_Position":
            raise ValueError(f"robot {mcu.node}: channel {c} is {ch.joint} but {name} carries "
                             f"{', '.join(s[:-9] for s in signals)} in that order")


def _firmware_config(mcu: McuSpec, actuators: list, pair_ratio: dict, foot_params, tx_cycle_ms: dict):
    from dataclasses import asdict
    from mcu_emulator.config import (PARAMETERS, ChannelTunables, DifferentialPair, FirmwareConfig,
                                     FootSensorConfig, TorquePerAmp, validate_value)
    names = list(mcu.joint_names)
    tunables = []
    for ch in mcu.channels:
        try:
            tun = ChannelTunables(**ch.tunables)
        except TypeError as exc:
            raise ValueError(f"robot {mcu.node}: channel {ch.joint} tunables: {exc}") from None
        values = asdict(tun)
        for param in PARAMETERS.values():   # the same checks as a configuration write over CAN
            if param.per_channel and validate_value(param, values[param.field], values) != 0:
                raise ValueError(f"robot {mcu.node}: channel {ch.joint} tunables: {param.field} = "
                                 f"{values[param.field]!r} is outside [{param.minimum:g}, {param.maximum:g}] "
                                 "or inconsistent")
        tunables.append(tun)
    pairs = tuple(DifferentialPair(names.index(p), names.index(r), k) for (p, r), k in pair_ratio.items())
    grid = np.linspace(-60.0, 60.0, TORQUE_TABLE_POINTS)
    tpa = tuple(TorquePerAmp(tuple(grid.tolist()),
                             tuple(abs(a.joint_torque_from_current_nm(1.0, math.radians(q))) for q in grid))
                for a in actuators)
    foot = None
    if mcu.foot is not None:
        cpn, off = foot_params.counts_per_newton, foot_params.offset_counts
        foot = FootSensorConfig(
            adc_bits=foot_params.chain.adc_bits,
            calibration_n_per_count=tuple(tuple(1.0 / cpn if i == j else 0.0 for j in range(4)) for i in range(4)),
            offset_n=(-off / cpn,) * 4)
    return FirmwareConfig(
        node_name=mcu.node, n_channels=len(mcu.channels), channel_defaults=tuple(tunables),
        differential_pairs=pairs, torque_per_amp=tpa, watchdog_ms=mcu.watchdog_ms,
        control_period_ns=mcu.control_period_us * 1000, current_loop_divider=mcu.current_loop_divider,
        foot=foot, tx_cycle_ms=tx_cycle_ms)


@dataclass
class McuLayout:
    """One MCU of a robot file as the firmware and the bank see it."""
    spec: McuSpec
    config: object                  # mcu_emulator.config.FirmwareConfig
    slots: list[int]                # bank slot of each channel
    board_temperature_counts: int   # the board sensor's ADC reading at BOARD_TEMPERATURE_C


@dataclass
class RobotLayout:
    """What a robot file asks of the firmware rows, the bank and the plant (``robot_layout``)."""
    mcus: list[McuLayout]
    actuators: list                 # pdu_model actuator parameters of each bank slot
    joint_of_slot: np.ndarray       # plant joint driven by each bank slot
    mixes: list                     # (slot_a, slot_b, plant joint a, plant joint b, k); slot_b = -1: single
    period_ns: int
    divider: int


def check_robot(spec: RobotSpec, db) -> None:
    """The robot file's demands on one control period: a ValueError naming what does not fit."""
    periods = {m.control_period_us for m in spec.mcus}
    if periods != {spec.plant.step_us}:
        raise ValueError(f"robot {spec.name}: every MCU's control period must equal the plant step "
                         f"({spec.plant.step_us} us), got {sorted(periods)}")
    dividers = {m.current_loop_divider for m in spec.mcus}
    if len(dividers) != 1:
        raise ValueError(f"robot {spec.name}: all MCUs need the same current_loop_divider")
    db_messages = {m.name for m in db.messages}
    for msg in spec.traffic_ms:
        if msg not in db_messages:
            raise ValueError(f"robot {spec.name}: traffic names {msg!r}, which is not in the DBC")


def robot_layout(spec: RobotSpec, db, plant, foot_params) -> RobotLayout:
    """Each MCU's firmware configuration and bank slots, the plant joint of each slot and the
    differential mixes, as the timed-bus robot and the twin both build them."""
    all_params, joint_of_slot = [], []
    mcus = []
    mixes = []
    for mspec in spec.mcus:
        _dbc_layout_check(db, mspec)
        names = list(mspec.joint_names)
        pair_ratio = {(p.pitch, p.roll): p.roll_ratio for p in mspec.differential}
        acts = [spec.actuators[c.actuator] for c in mspec.channels]
        slots = list(range(len(all_params), len(all_params) + len(acts)))
        all_params.extend(acts)
        plant_idx = [plant.joint_index(c.plant_joint) for c in mspec.channels]
        for c, idx in zip(mspec.channels, plant_idx):
            if idx in joint_of_slot:
                raise ValueError(f"robot {spec.name}: plant joint {c.plant_joint!r} is driven by two channels")
        joint_of_slot.extend(plant_idx)
        paired = set()
        for (p, r), k in pair_ratio.items():
            ip, ir = names.index(p), names.index(r)
            mixes.append((slots[ip], slots[ir], plant_idx[ip], plant_idx[ir], k))
            paired.update((ip, ir))
        for i in range(len(names)):
            if i not in paired:
                mixes.append((slots[i], -1, plant_idx[i], -1, 0.0))
        own = _own_traffic(db, spec, mspec.node)
        config = _firmware_config(mspec, acts, pair_ratio, foot_params, own)
        board = int(round((config.temperature_v_at_0c + config.temperature_v_per_c * BOARD_TEMPERATURE_C)
                          / config.adc_reference_v * 4096))
        mcus.append(McuLayout(mspec, config, slots, board))
    spec0 = spec.mcus[0]
    return RobotLayout(mcus, all_params, np.array(joint_of_slot), mixes, spec0.control_period_us * 1000,
                       spec0.current_loop_divider)


def build_robot(world, robot: str | Path | RobotSpec, seed: int = 0,
                eeprom_dir: str | Path | None = None) -> Robot:
    """Attach the robot's MCUs to ``world.bus`` and schedule firmware, drive and plant.

    ``seed`` fixes every random draw (sensor noise, the plant's perturbation); ``eeprom_dir`` keeps
    each MCU's EEPROM in ``DIR/<node>.eeprom`` so a rebuilt robot keeps its configuration.
    """
    import dbc
    from dbc.codec import Codec
    from mcu_emulator.core import FirmwareArrays
    from mcu_emulator.firmware import Firmware
    from pdu_model import ActuatorBank
    from sim.foot_sensor import LoadCellArray, LoadCellParams

    spec = load_robot_spec(robot)
    db = dbc.load()
    codec = Codec.of(db)
    rng = np.random.default_rng([seed, 0x48494C])
    plant_rng_seed = int(np.random.default_rng([seed, 1]).integers(2**31))
    check_robot(spec, db)
    _check_bus(spec, world.bus)
    plant = make_plant(spec.plant.kind, spec.plant.options, spec.plant.step_us * 1e-6, plant_rng_seed)
    foot_params = LoadCellParams()
    layout = robot_layout(spec, db, plant, foot_params)
    arrays = FirmwareArrays(len(spec.mcus), max(len(m.channels) for m in spec.mcus), TORQUE_TABLE_POINTS)
    mcus = []
    for row, m in enumerate(layout.mcus):
        eeprom = None if eeprom_dir is None else Path(eeprom_dir) / f"{m.spec.node}.eeprom"
        fw = Firmware(m.config, db, eeprom_path=eeprom, arrays=arrays, row=row)
        node = world.bus.attach(m.spec.node, queue_size=64)
        arrays.RI[BOARD_TEMP_COUNTS, row] = m.board_temperature_counts
        cells = None
        if m.spec.foot is not None:
            cells = LoadCellArray(foot_params, np.random.default_rng([seed, 2, row]))
        fd_tx = {tx.frame_id: codec[tx.name].bitrate_switch for tx in fw.protocol.periodic
                 if codec[tx.name].is_fd}
        unit = McuUnit(spec=m.spec, firmware=fw, node=node, bank_slots=m.slots, foot_cells=cells, fd_tx=fd_tx)
        node.listeners.append(_receiver(fw, node))
        mcus.append(unit)

    bank = ActuatorBank(layout.actuators, backend="numba")
    robot = Robot(spec=spec, world=world, plant=plant, mcus=mcus, bank=bank,
                  bank_state=bank.initial_state())
    stepper = robot.stepper = _Stepper(robot, layout.mixes, layout.joint_of_slot, rng)
    if hasattr(plant, "use_drive_inertia"):
        plant.use_drive_inertia(stepper.reflected_inertia_at_rest())
    stepper.warm_up()
    from hil.robot.stand import Stand
    robot.stand = Stand(robot)
    period_ns = spec.plant.step_us * 1000
    now = world.scheduler.now_ns
    start = -(-now // period_ns) * period_ns
    robot.task = world.scheduler.every(period_ns, stepper.tick, start_ns=start, priority=PRIORITY_HARDWARE)
    return robot


def _check_bus(spec: RobotSpec, bus) -> None:
    """The bus must be the robot's: its nominal and data bit rates, and CAN FD where the robot's
    traffic has FD frames (a classic-only bus would refuse every one of them)."""
    fd = spec.fd_messages
    if fd and bus.data_bitrate_bps is None:
        raise ValueError(f"robot {spec.name}: traffic profile {spec.traffic_profile} sends CAN FD frames "
                         f"({fd[0]}, ...) but bus {bus.name} is classic CAN only; open it as CAN FD with "
                         f"data bit rate {spec.bus.data_bitrate_bps} bit/s")
    want = spec.bus
    if want.bitrate_bps is not None and bus.bitrate_bps != want.bitrate_bps:
        raise ValueError(f"robot {spec.name}: needs a {want.bitrate_bps} bit/s bus, {bus.name} runs at "
                         f"{bus.bitrate_bps} bit/s")
    if want.data_bitrate_bps is not None and bus.data_bitrate_bps != want.data_bitrate_bps:
        raise ValueError(f"robot {spec.name}: needs a CAN FD data phase at {want.data_bitrate_bps} bit/s, "
                         f"{bus.name} runs it at {bus.data_bitrate_bps} bit/s")


def _own_traffic(db, spec: RobotSpec, node: str) -> dict:
    """The cycle times of what ``node`` sends: its traffic profile's, None for a periodic message
    the profile leaves out (not sent); without a profile, the DBC's own."""
    if spec.traffic_profile is None:
        return {msg: ms for msg, ms in spec.traffic_ms.items() if _sent_by(db, msg) == node}
    return {m.name: spec.traffic_ms.get(m.name) for m in db.messages
            if node in m.senders and (m.cycle_time or m.name in spec.traffic_ms)}


def _sent_by(db, message_name: str) -> str | None:
    msg = db.get_message_by_name(message_name)
    return msg.senders[0] if msg.senders else None


def _receiver(fw, node):
    from mcu_emulator import State
    on_frame = fw.on_frame
    boot = State.BOOT

    def deliver(frame, t_ns):
        on_frame(frame.can_id, frame.data, t_ns)
        if fw.state == boot and node.tx_queue:
            node.tx_queue.clear()   # rebooted (NMT RESET_NODE): the CAN controller's pending frames go too
    return deliver


class _Stepper:
    """The hardware event of one control period (see the module docstring)."""

    def __init__(self, robot: Robot, mixes, joint_of_slot: np.ndarray, rng: np.random.Generator) -> None:
        from hil.robot.drive import DriveChain
        self.robot = robot
        n = self.n = robot.bank.n
        spec0 = robot.spec.mcus[0]
        self.divider = spec0.current_loop_divider
        self.period_ns = spec0.control_period_us * 1000
        self.slices = [(u.bank_slots[0], u.bank_slots[-1] + 1) for u in robot.mcus]
        drive = self.drive = DriveChain(
            robot.bank, robot.bank_state, [m.spec.supply_v for m in robot.mcus for _ in m.bank_slots],
            [i for i, u in enumerate(robot.mcus) for _ in u.bank_slots],
            [c for u in robot.mcus for c in range(len(u.bank_slots))], self.divider, self.period_ns, rng)
        robot.bank_state = drive.bank_state   # the same state, its fields now views of the period's arrays
        self.slot_angles, self.q, self.qd = drive.slot_angles, drive.q, drive.qd
        self.firmwares = [u.firmware for u in robot.mcus]
        self.arrays = self.firmwares[0].arrays       # every MCU of the robot: one row each
        self.rows = self.arrays.rows
        self.foot_extra_n = {u.name: np.zeros(4) for u in robot.mcus if u.foot_cells is not None}
        self.feet = [(u.firmware.foot_registers, u.foot_cells, u.spec.foot, self.foot_extra_n[u.name])
                     for u in robot.mcus if u.foot_cells is not None]
        self.joint_of_slot = joint_of_slot
        n_joints = len(robot.plant.torques_nm)
        self.q_map = q_map(mixes, n, n_joints)
        self.q_map_t = np.ascontiguousarray(self.q_map.T)
        self._has_inertia_hook = hasattr(robot.plant, "reflected_inertia_kgm2")
        params = robot.bank.params
        self._m_eq = np.array([p.screw_equivalent_mass_kg for p in params])
        self._jac_rest = np.array([p.linkage.jacobian_m_per_rad(0.0) for p in params])

    def reset(self) -> None:
        """Forget the last period's drive: the next tick starts as the first one did."""
        self.robot.steps = 0
        self.arrays.I[THERMAL_FLAG] = 0     # the LMD18200 thermal flags as at power-on

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel of the tick on scratch copies, so the
        first real tick is not late by the compile time (matters in realtime serving)."""
        self.drive.warm_up()
        warm = getattr(self.robot.plant, "warm_up", None)
        if warm is not None:
            warm()

    def _coordinates(self) -> None:
        plant = self.robot.plant
        np.dot(self.q_map, plant.joint_angles_rad, out=self.q)
        np.dot(self.q_map, plant.joint_velocities_rad_s, out=self.qd)

    def _joint_inertia(self, j_q: np.ndarray) -> np.ndarray:
        """Joint-space reflected inertia sum_i J_i m_i m_i^T of actuator inertias J_i on q."""
        return (self.q_map.T * j_q) @ self.q_map

    def reflected_inertia_at_rest(self) -> np.ndarray:
        """Joint-space reflected inertia of the drive with every actuator at q = 0."""
        return self._joint_inertia(self._m_eq * self._jac_rest * self._jac_rest)

    def _drive_inertia(self) -> None:
        """The plant's reflected inertia at the present q: J_i = m_eq,i (dx/dq)^2 with the bank's
        Jacobians of the last sub-step (at q = 0 before the first period)."""
        jac = self.drive.buf[1] if self.robot.steps else self._jac_rest
        self.robot.plant.reflected_inertia_kgm2 = self._joint_inertia(self._m_eq * jac * jac)

    def _sample_feet(self) -> None:
        """The foot load cells into the firmware's registers (the pots and thermal flags are
        sampled in the compiled period, ``hil.robot.kernels.sample_registers``)."""
        plant = self.robot.plant
        for registers, cells, foot, extra_n in self.feet:
            forces = plant.corner_forces_n(foot)
            registers[:] = cells.sample(forces + extra_n if extra_n.any() else forces)

    def _end_control_ticks(self, t_ns: int) -> None:
        for fw in self.firmwares:
            fw.end_control_tick(t_ns)

    def tick(self, t_ns: int) -> None:
        robot = self.robot
        drive = self.drive
        pot_noise = drive.noise_rows(1)[0]
        np.take(robot.plant.joint_angles_rad, self.joint_of_slot, out=self.slot_angles)
        self._sample_feet()
        self._coordinates()
        if self._has_inertia_hook:
            self._drive_inertia()
        state = self.arrays.RI[STATE]
        for i, fw in enumerate(self.firmwares):
            if state[i] == 0:               # State.BOOT: the face completes the boot
                fw.begin_control_tick(t_ns)
        drive.bank_state = robot.bank_state   # the scalar path steps the robot's (reset_plant renews it)
        tau = drive.period(t_ns, robot.steps > 0, self.arrays, pot_noise, self._end_control_ticks)
        np.dot(self.q_map_t, tau, out=robot.plant.torques_nm)
        robot.plant.step()
        robot.steps += 1
        for unit in robot.mcus:
            fw = unit.firmware
            node = unit.node
            fw.set_can_error_counters(node.counters.tec, node.counters.rec, node.bus_off_count)
            fd = unit.fd_tx
            for can_id, data in fw.poll_tx(t_ns):
                frame = FdFrame(can_id, data, bitrate_switch=fd[can_id]) if fd and can_id in fd else Frame(can_id, data)
                if not node.send(frame):
                    unit.tx_dropped += 1
        for callback in robot.on_step:
            callback(t_ns)


def q_map(mixes, n_slots: int, n_joints: int) -> np.ndarray:
    """The actuator coordinates q = q_map @ joint angles (rows: bank slots), from the mixes
    (slot_a, slot_b, plant joint a, plant joint b, k): a single joint (slot_b = -1) is its own q;
    a differential pair works on q1 = pitch + k roll, q2 = pitch - k roll. By virtual work the
    joint torques are q_map^T tau_q."""
    m = np.zeros((n_slots, n_joints))
    for a, b, pa, pb, k in mixes:
        if b < 0:
            m[a, pa] = 1.0
        else:
            m[a, pa], m[a, pb] = 1.0, k
            m[b, pa], m[b, pb] = 1.0, -k
    return m


def position_setpoint_frames(db, spec: RobotSpec, plant_angles_deg: dict) -> list[Frame]:
    """POSITION-mode Setpoint frames that hold every joint at ``plant_angles_deg[plant joint
    name]`` — what a Brain sends to hold a pose: one per DBC pair frame of the robot's MCUs, or
    one CAN FD ``<Node>_Setpoints`` per MCU (every pair in POSITION) where its traffic sends that."""
    from dbc.codec import Codec
    plant_joint = {c.joint: c.plant_joint for m in spec.mcus for c in m.channels}
    codec = Codec.of(db)
    frames = []
    for m in db.messages:
        prefix, _, kind = m.name.partition("_")
        fd = f"{prefix}_Setpoints" in spec.traffic_ms
        if kind == "Setpoints" and fd:
            values = {}
            for s in m.signals:
                joint, _, field_name = s.name.rpartition("_")
                values[s.name] = ("POSITION" if field_name == "Mode" else
                                  plant_angles_deg[plant_joint[f"{prefix}_{joint}"]] if field_name == "Position" else 0)
            frames.append(FdFrame(m.frame_id, m.encode(values), bitrate_switch=codec[m.name].bitrate_switch))
            continue
        if not kind.startswith("Setpoint") or m.is_fd or fd:      # the per-pair (classic) frames
            continue
        values = {"Mode": 2}
        for s in m.signals:
            if s.name.endswith("_Position"):
                name = f"{prefix}_{s.name[:-len('_Position')]}"
                if name not in plant_joint:
                    break
                values[s.name] = plant_angles_deg[plant_joint[name]]
        else:
            frames.append(Frame(m.frame_id, m.encode(values)))
    return frames
