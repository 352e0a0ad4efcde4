"""Build a robot from its description on a simulated bus: MCU firmware, PDUs and actuators, sensors,
and the plant, all stepped by the world's scheduler.

Per control period (1 ms by default; every MCU of a robot runs on the same period, phase 0), one
hardware event at ``PRIORITY_HARDWARE`` does, at t = k * period:

1. sample the sensors at t: joint pots (12-bit ADC, pdu_model.sensors: INL, noise), the foot load
   cells (sim.foot_sensor.LoadCellArray), the board temperature;
2. each MCU's ``control_isr(t)``;
3. ``current_loop_divider`` electrical sub-steps over [t, t + period): the actuator bank (LMD18200,
   motor, gearbox, lead screw, lever; all channels of the robot in one ``ActuatorBank``) with the
   PWM/DIR/BRAKE registers, then the current-sense ADC and each MCU's ``current_isr``. While no
   torque loop runs the ISR is passive (``Firmware.passive_current_limits_a``): the sub-steps run
   in one compiled call up to the first reading over a current limit, and the ISR sees that
   reading or the period's last — the firmware ends in the same state as with ten calls;
4. the plant advances one step over [t, t + period) with the sub-step mean of the joint torques;
5. each MCU's due frames (``poll_tx(t)``) go into its bus node's transmit queue.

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

from hil.bus import Frame
from hil.clock import PRIORITY_HARDWARE
from mcu_emulator.config import PWM_MAX_COUNTS
from hil.robot.plants import make_plant
from hil.robot.spec import McuSpec, RobotSpec, load_robot_spec

BOARD_TEMPERATURE_C = 25.0     # MCP9700-class sensor on the MCU board (firmware's default scaling)
NOISE_BLOCK = 8192             # Gaussian samples drawn per refill (one seeded Generator)


@dataclass
class McuUnit:
    """One MCU: its firmware, bus node, ADC registers and where its channels sit in the bank."""
    spec: McuSpec
    firmware: object
    node: object
    inputs: object
    bank_slots: list[int]                    # bank index of each channel
    foot_cells: object | None = None
    tx_dropped: int = 0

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
    grid = np.linspace(-60.0, 60.0, 25)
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


def build_robot(world, robot: str | Path | RobotSpec, seed: int = 0,
                eeprom_dir: str | Path | None = None) -> Robot:
    """Attach the robot's MCUs to ``world.bus`` and schedule firmware, drive and plant.

    ``seed`` fixes every random draw (sensor noise, the plant's perturbation); ``eeprom_dir`` keeps
    each MCU's EEPROM in ``DIR/<node>.eeprom`` so a rebuilt robot keeps its configuration.
    """
    import dbc
    from mcu_emulator.firmware import Firmware, Inputs
    from pdu_model import ActuatorBank
    from sim.foot_sensor import LoadCellArray, LoadCellParams

    spec = load_robot_spec(robot)
    db = dbc.load()
    rng = np.random.default_rng([seed, 0x48494C])
    plant_rng_seed = int(np.random.default_rng([seed, 1]).integers(2**31))
    periods = {m.control_period_us for m in spec.mcus}
    if periods != {spec.plant.step_us}:
        raise ValueError(f"robot {spec.name}: every MCU's control period must equal the plant step "
                         f"({spec.plant.step_us} us), got {sorted(periods)}")
    dividers = {m.current_loop_divider for m in spec.mcus}
    if len(dividers) != 1:
        raise ValueError(f"robot {spec.name}: all MCUs need the same current_loop_divider")
    plant = make_plant(spec.plant.kind, spec.plant.options, spec.plant.step_us * 1e-6, plant_rng_seed)
    db_messages = {m.name for m in db.messages}
    for msg in spec.traffic_ms:
        if msg not in db_messages:
            raise ValueError(f"robot {spec.name}: traffic names {msg!r}, which is not in the DBC")

    foot_params = LoadCellParams()
    all_params, joint_of_slot = [], []
    mcus = []
    mixes = []    # (slot_a, slot_b, plant joint a, plant joint b, k); slot_b = -1 for a single joint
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
        eeprom = None if eeprom_dir is None else Path(eeprom_dir) / f"{mspec.node}.eeprom"
        fw = Firmware(config, db, eeprom_path=eeprom)
        node = world.bus.attach(mspec.node, queue_size=64)
        inputs = Inputs(config.n_channels)
        inputs.board_temperature_counts = int(round(
            (config.temperature_v_at_0c + config.temperature_v_per_c * BOARD_TEMPERATURE_C)
            / config.adc_reference_v * 4096))
        cells = None
        if mspec.foot is not None:
            cells = LoadCellArray(foot_params, np.random.default_rng([seed, 2, len(mcus)]))
        unit = McuUnit(spec=mspec, firmware=fw, node=node, inputs=inputs, bank_slots=slots, foot_cells=cells)
        node.listeners.append(_receiver(fw, node))
        mcus.append(unit)

    bank = ActuatorBank(all_params, backend="numba")
    robot = Robot(spec=spec, world=world, plant=plant, mcus=mcus, bank=bank,
                  bank_state=bank.initial_state())
    stepper = robot.stepper = _Stepper(robot, mixes, np.array(joint_of_slot), rng)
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
        from pdu_model import AdcParams, CurrentSenseParams, PotentiometerParams
        self.robot = robot
        n = self.n = robot.bank.n
        self.rng = rng
        self.pot = PotentiometerParams()
        self.pot_adc = AdcParams()
        self.sense = CurrentSenseParams()
        spec0 = robot.spec.mcus[0]
        self.divider = spec0.current_loop_divider
        self.period_ns = spec0.control_period_us * 1000
        self.sub_ns = self.period_ns // self.divider
        self.sub_s = self.sub_ns * 1e-9
        self.slices = [(u.bank_slots[0], u.bank_slots[-1] + 1) for u in robot.mcus]
        self.supply_v = np.array([m.spec.supply_v for m in robot.mcus for _ in m.bank_slots])
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.duty = np.zeros(n)
        self.dir = np.zeros(n, bool)
        self.brake = np.ones(n, bool)
        self.tau_q = np.zeros(n)
        self.volts = np.zeros(n)
        self.codes = np.zeros(n, np.int64)          # current-sense ADC register (10 kHz)
        self.pot_codes = np.zeros(n, np.int64)      # pot ADC register (1 kHz)
        self.buf, self.bbuf = robot.bank.new_buffers()
        self.seen_writes = [-1] * len(robot.mcus)
        self.outputs = [u.firmware.outputs for u in robot.mcus]    # the register objects, updated in place
        self.isrs = [(u.firmware.current_isr, u.inputs, s0, s1) for u, (s0, s1) in zip(robot.mcus, self.slices)]
        self.passive_limits = [u.firmware.passive_current_limits_a for u in robot.mcus]
        self.amps_per_count = np.array([u.firmware.amps_per_current_count for u in robot.mcus for _ in u.bank_slots])
        self.limit_a = np.zeros(n)
        self.joint_of_slot = joint_of_slot
        self.slot_angles = np.zeros(n)
        self._noise = np.empty((0, n))
        self._noise_row = 0
        n_joints = len(robot.plant.torques_nm)
        # q = q_map @ joint angles (rows: actuators); by virtual work joint torques = q_map^T tau_q
        self.q_map = np.zeros((n, n_joints))
        for a, b, pa, pb, k in mixes:
            if b < 0:
                self.q_map[a, pa] = 1.0
            else:
                self.q_map[a, pa], self.q_map[a, pb] = 1.0, k
                self.q_map[b, pa], self.q_map[b, pb] = 1.0, -k
        self.q_map_t = np.ascontiguousarray(self.q_map.T)
        self._has_inertia_hook = hasattr(robot.plant, "reflected_inertia_kgm2")
        params = robot.bank.params
        self._m_eq = np.array([p.screw_equivalent_mass_kg for p in params])
        self._jac_rest = np.array([p.linkage.jacobian_m_per_rad(0.0) for p in params])

    def reset(self) -> None:
        """Forget the last period's drive: the next tick starts as the first one did."""
        self.robot.steps = 0
        self.seen_writes = [-1] * len(self.robot.mcus)
        for unit in self.robot.mcus:
            unit.inputs.thermal_flag = [False] * len(unit.bank_slots)

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel of the tick on scratch copies, so the
        first real tick is not late by the compile time (matters in realtime serving)."""
        from hil.robot._fast import adc_codes_into, drive_substep, drive_substeps_passive, pot_volts_into
        scratch = np.zeros(self.n)
        pot_volts_into(scratch, 0.0, 1.0, 0.0, 5.0, scratch.copy())
        adc_codes_into(scratch, scratch, 1.0, 5.0, 0.0, 4095.0, np.zeros(self.n, np.int64))
        state = self.robot.bank.initial_state()
        buf, bbuf = self.robot.bank.new_buffers()
        self.robot.bank.step_inplace(state, scratch, np.zeros(self.n, bool), np.ones(self.n, bool),
                                     self.supply_v, scratch, scratch, self.sub_s, buf, bbuf)
        drive_substep(scratch, np.zeros(self.n, bool), np.ones(self.n, bool), self.supply_v, scratch,
                      scratch, self.sub_s, state.motor_current_a, state.junction_temperature_c,
                      state.case_temperature_c, state.thermal_shutdown, state.undervoltage_lockout,
                      state.overcurrent_off_remaining_s, state.stick_anchor_m,
                      self.robot.bank.packed_params, buf, bbuf, np.zeros(self.n), 2000.0, scratch,
                      1.0, 5.0, 0.0, 4095.0, np.zeros(self.n, np.int64))
        drive_substeps_passive(1, scratch, np.zeros(self.n, bool), np.ones(self.n, bool), self.supply_v,
                               scratch, scratch, self.sub_s, state.motor_current_a,
                               state.junction_temperature_c, state.case_temperature_c,
                               state.thermal_shutdown, state.undervoltage_lockout,
                               state.overcurrent_off_remaining_s, state.stick_anchor_m,
                               self.robot.bank.packed_params, buf, bbuf, np.zeros(self.n), 2000.0,
                               np.zeros((1, self.n)), 1.0, 5.0, 0.0, 4095.0, np.zeros(self.n, np.int64),
                               scratch, scratch)
        warm = getattr(self.robot.plant, "warm_up", None)
        if warm is not None:
            warm()

    def _noise_rows(self, k: int) -> np.ndarray:
        """k rows of standard normal noise (one per ADC sampling), drawn in blocks."""
        if self._noise_row + k > self._noise.shape[0]:
            self._noise = self.rng.standard_normal((max(NOISE_BLOCK // self.n, k), self.n))
            self._noise_row = 0
        rows = self._noise[self._noise_row:self._noise_row + k]
        self._noise_row += k
        return rows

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
        jac = self.buf[1] if self.robot.steps else self._jac_rest
        self.robot.plant.reflected_inertia_kgm2 = self._joint_inertia(self._m_eq * jac * jac)

    def _sample(self) -> None:
        """Joint pots (each channel's pot reads its own joint), foot load cells, thermal flags."""
        from hil.robot._fast import adc_codes_into, pot_volts_into
        robot = self.robot
        p, adc = self.pot, self.pot_adc
        np.take(robot.plant.joint_angles_rad, self.joint_of_slot, out=self.slot_angles)
        pot_volts_into(self.slot_angles, p.angle_at_mid_rad, p.electrical_travel_rad,
                       p.linearity_error_fraction, p.reference_v, self.volts)
        adc_codes_into(self.volts, self._noise_rows(1)[0] * adc.noise_lsb_rms, adc.lsb_v,
                       adc.reference_v, adc.inl_lsb, float(adc.full_scale_code), self.pot_codes)
        flags = None
        if robot.steps:
            flags = (self.buf[9] >= robot.bank.thermal_flag_c).tolist()
        for unit, (s0, s1) in zip(robot.mcus, self.slices):
            unit.inputs.pot_counts = self.pot_codes[s0:s1].tolist()
            if flags is not None:
                unit.inputs.thermal_flag = flags[s0:s1]
            if unit.foot_cells is not None:
                unit.inputs.foot_counts = unit.foot_cells.sample(robot.plant.corner_forces_n(unit.spec.foot))

    def _read_registers(self, outputs) -> None:
        """Re-read the MCUs' PWM/DIR/BRAKE registers, those written since the last read only."""
        seen, duty = self.seen_writes, self.duty
        for i, o in enumerate(outputs):
            if o.written != seen[i]:
                seen[i] = o.written
                s0, s1 = self.slices[i]
                duty[s0:s1] = o.pwm_counts
                duty[s0:s1] *= 1.0 / PWM_MAX_COUNTS   # 10-bit PWM register -> duty
                self.dir[s0:s1] = o.direction
                self.brake[s0:s1] = o.brake

    def tick(self, t_ns: int) -> None:
        from hil.robot._fast import adc_codes_into, drive_substep, drive_substeps_passive
        robot = self.robot
        self._sample()
        self._coordinates()
        if self._has_inertia_hook:
            self._drive_inertia()
        units = robot.mcus
        for unit in units:
            unit.firmware.control_isr(t_ns, unit.inputs)
        bank, state, buf, bbuf = robot.bank, robot.bank_state, self.buf, self.bbuf
        duty, dirs, brake, tau = self.duty, self.dir, self.brake, self.tau_q
        supply_v, q, qd, sub_s, volts, codes = self.supply_v, self.q, self.qd, self.sub_s, self.volts, self.codes
        tau[:] = 0.0
        adc = self.sense.adc
        lsb, ref, inl, fs = adc.lsb_v, adc.reference_v, adc.inl_lsb, float(adc.full_scale_code)
        r_sense = self.sense.sense_resistor_ohm
        noise = self._noise_rows(self.divider) * adc.noise_lsb_rms
        sense, torque = buf[7], buf[11]
        i0, tj, tc = state.motor_current_a, state.junction_temperature_c, state.case_temperature_c
        tsd, uvlo = state.thermal_shutdown, state.undervoltage_lockout
        ocoff, anchor, kernel_p = state.overcurrent_off_remaining_s, state.stick_anchor_m, bank.packed_params
        outputs, isrs = self.outputs, self.isrs
        start = 0
        limits = [limits_of() for limits_of in self.passive_limits]
        if None not in limits:   # no torque loop: the sub-steps up to a reading over a limit in one call
            self._read_registers(outputs)
            limit_a = self.limit_a
            for lim, (s0, s1) in zip(limits, self.slices):
                limit_a[s0:s1] = lim
            start, _over_limit = drive_substeps_passive(
                self.divider, duty, dirs, brake, supply_v, q, qd, sub_s, i0, tj, tc, tsd, uvlo, ocoff,
                anchor, kernel_p, buf, bbuf, tau, r_sense, noise, lsb, ref, inl, fs, codes,
                self.amps_per_count, limit_a)
            if start:
                t_sub = t_ns + start * self.sub_ns
                counts = codes.tolist()
                for isr, inputs, s0, s1 in isrs:
                    inputs.current_counts = counts[s0:s1]
                    isr(t_sub, inputs)
        for j in range(start, self.divider):
            self._read_registers(outputs)
            if not drive_substep(duty, dirs, brake, supply_v, q, qd, sub_s, i0, tj, tc, tsd, uvlo,
                                 ocoff, anchor, kernel_p, buf, bbuf, tau, r_sense, noise[j], lsb,
                                 ref, inl, fs, codes):
                bank.step_inplace(state, duty, dirs, brake, supply_v, q, qd, sub_s, buf, bbuf)
                tau += torque
                np.multiply(sense, r_sense, out=volts)
                adc_codes_into(volts, noise[j], lsb, ref, inl, fs, codes)
            t_sub = t_ns + (j + 1) * self.sub_ns
            counts = codes.tolist()   # the firmware's ADC registers are plain lists (fast in its loops)
            for isr, inputs, s0, s1 in isrs:
                inputs.current_counts = counts[s0:s1]
                isr(t_sub, inputs)
        tau *= 1.0 / self.divider
        np.dot(self.q_map_t, tau, out=robot.plant.torques_nm)
        robot.plant.step()
        robot.steps += 1
        for unit in units:
            fw = unit.firmware
            node = unit.node
            fw.set_can_error_counters(node.counters.tec, node.counters.rec, node.bus_off_count)
            for can_id, data in fw.poll_tx(t_ns):
                if not node.send(Frame(can_id, data)):
                    unit.tx_dropped += 1
        for callback in robot.on_step:
            callback(t_ns)


def position_setpoint_frames(db, spec: RobotSpec, plant_angles_deg: dict) -> list[Frame]:
    """POSITION-mode Setpoint frames (one per DBC pair frame of the robot's MCUs) that hold every
    joint at ``plant_angles_deg[plant joint name]`` — what a Brain sends to hold a pose."""
    plant_joint = {c.joint: c.plant_joint for m in spec.mcus for c in m.channels}
    frames = []
    for m in db.messages:
        prefix, _, kind = m.name.partition("_")
        if not kind.startswith("Setpoint"):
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
