"""The MCU firmware: one node, up to 16 channels (PDU + joint pot each).

API the wiring calls (all times are simulated integer nanoseconds; nothing here reads a clock)::

    fw = Firmware(config, db, eeprom_path=None)   # power-on; db = dbc.load()
    inputs = Inputs(config.n_channels)            # the ADC registers, filled by the wiring
    fw.on_frame(can_id, data, t_ns)               # CAN receive ISR, per frame on the bus
    out = fw.control_isr(t_ns, inputs)            # 1 kHz (config.control_period_ns)
    out = fw.current_isr(t_ns, inputs)            # config.current_loop_divider times per control period
    frames = fw.poll_tx(t_ns)                     # [(can_id, bytes)] due now; call every control tick
    fw.set_can_error_counters(tec, rec, bus_off_count)  # from the bus model's node state
    fw.next_tx_due_ns()                           # earliest periodic transmission (for a scheduler)

A control period as the wiring should run it (t = k * control_period_ns)::

    deliver every frame whose end-of-frame time is <= t      -> fw.on_frame(...)
    fill inputs.pot_counts / thermal_flag / foot_counts      (sampled at t)
    out = fw.control_isr(t, inputs)
    for j in range(divider):                                 # sub = current_period_ns
        step the PDU/actuator over [t + j*sub, t + (j+1)*sub) with out
        inputs.current_counts = sensed current codes          -> fw.current_isr(t + (j+1)*sub, inputs)
    queue fw.poll_tx(t) on the bus                           (and set_can_error_counters)

Keep the ``Inputs`` fields plain Python lists of ints/bools (assign ``array.tolist()``):
indexing numpy arrays element by element is several times slower in these loops.

``out`` is the same ``Outputs`` object every call (the PWM registers): per channel
``pwm_counts`` 0..1023, ``direction`` (True = forward, LMD18200 DIR high), ``brake``.
Sign-magnitude drive: |duty| on PWM, sign on DIR, BRAKE low. Safe state "braked" is
``brake=True, pwm_counts=1023`` (LMD18200 truth table: BRAKE high with PWM high shorts the motor
through both high or both low switches; BRAKE high with PWM low would be all-off/coast).

Inputs (integer counts, as the ADC gives them):
- ``pot_counts[c]`` 12-bit joint potentiometer of slot c; theta = (counts - zero) * deg_per_count.
- ``current_counts[c]`` 12-bit current-sense reading: LMD18200 sense output 377 uA/A (sourcing
  switches only, so the ADC is sampled in the PWM on-time and the recirculation current is not
  seen) into ``current_sense_resistor_ohm`` = 2.0 kOhm -> 0.754 V/A, on a 5 V 12-bit ADC
  (LSB = Vref/4096, as pdu_model.sensors.CurrentSenseParams): 1.62 mA per count, 6.63 A full
  scale (above the 6 A peak). The firmware signs it with its DIR output.
- ``thermal_flag[c]`` LMD18200 thermal warning (junction 145 degC).
- ``foot_counts`` 4 corner strain-gauge readings (counter-clockwise from front-left), if the
  config has a foot sensor; ``board_temperature_counts`` 12-bit board sensor or None.

Modes (per joint pair, from the Setpoint frame): OFF (braked), DUTY (actuator duties in %, bench
work), POSITION (joint angles: PID per actuator on its coordinate q, see config.py for the
differential-pair mapping), TORQUE (joint torques -> per-actuator generalised torque -> motor
current via the config's torque-per-amp table at the present q -> PI current loop in
``current_isr`` on the sensed current).

Never raises on frames: unknown IDs are ignored; a wrong length, bad mode or bad NMT command is
counted (Counters.MalformedFrames) and flagged (Status.Event_MalformedFrame); out-of-range
setpoints are clamped, counted and flagged; rejected configuration requests are answered with a
Result code, counted and flagged. Safety parameters (``config.Parameter.safety``: watchdog, current
and torque limits, soft limits moved outward) are written only in PRE-OPERATIONAL; elsewhere the
write is refused with SAFETY_PRE_OPERATIONAL_ONLY (counted in RejectedConfig and in
``safety_refusals``), so a running drive cannot have its watchdog stretched or its limits opened.
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

from mcu_emulator import eeprom
from mcu_emulator.config import (
    CHANNEL_FIELDS, PARAMETERS, PWM_MAX_COUNTS, FirmwareConfig, validate_value,
)
from mcu_emulator.pid import pid_step
from mcu_emulator.protocol import (
    CONFIG_REQUEST, SETPOINT_RANGE, SETPOINT_SCALE, NodeProtocol, pack_config_response,
    pack_corners, pack_counters, pack_joint_state, pack_status, pack_wrench,
)
from mcu_emulator.state_machine import Event, State, next_state

# Status flag bits (bit i = Status signal at bit 8 + i; order as dbc/build_robot_dbc.STATUS_BITS).
FAULT_WATCHDOG, FAULT_ESTOP, FAULT_OVERCURRENT, FAULT_THERMAL, FAULT_POT_RAIL, FAULT_POT_STUCK = (
    1 << i for i in range(6))
WARN_DERATING, WARN_THERMAL_FLAG, WARN_SOFT_LIMIT, WARN_CAN_ERROR_PASSIVE = (1 << i for i in range(6, 10))
EVENT_CLAMPED, EVENT_MALFORMED, EVENT_CONFIG_REJECTED, WARN_EEPROM_ERROR, EVENT_TX_OVERFLOW, EVENT_BUS_OFF = (
    1 << i for i in range(10, 16))

MODE_OFF, MODE_DUTY, MODE_POSITION, MODE_TORQUE = 0, 1, 2, 3
OC_RECOVERY_PERIODS = 2   # control periods without overcurrent before the derating is lifted
NMT_EVENTS = {1: Event.START, 2: Event.STOP, 128: Event.ENTER_PRE_OPERATIONAL,
              129: Event.RESET_NODE, 130: Event.CLEAR_FAULT}
CMD_READ, CMD_WRITE, CMD_SAVE, CMD_RESTORE = 0, 1, 2, 3
RESULT_OK, RESULT_UNKNOWN, RESULT_BAD_CHANNEL, RESULT_BAD_COMMAND, RESULT_WRONG_STATE, RESULT_EEPROM = (
    0, 1, 2, 6, 7, 8)
RESULT_SAFETY_PRE_OPERATIONAL_ONLY = 9   # a safety write outside PRE-OPERATIONAL (config.Parameter.safety)
_PWM_PER_PCT = PWM_MAX_COUNTS / 100.0
_F32 = struct.Struct("<f")


def _f32(x: float) -> float:
    """Round to IEEE float32, as the value travels on CAN and sits in EEPROM."""
    return _F32.unpack(_F32.pack(x))[0]


class Inputs:
    """The ADC registers the wiring writes before each ISR."""
    __slots__ = ("pot_counts", "current_counts", "thermal_flag", "foot_counts", "board_temperature_counts")

    def __init__(self, n_channels: int):
        self.pot_counts = [2048] * n_channels
        self.current_counts = [0] * n_channels
        self.thermal_flag = [False] * n_channels
        self.foot_counts = [0, 0, 0, 0]
        self.board_temperature_counts: int | None = None


class Outputs:
    """The PWM/DIR/BRAKE registers the firmware writes (one object, updated in place).

    ``written`` counts the register writes, so hardware models can skip re-reading unchanged
    registers between ISRs."""
    __slots__ = ("pwm_counts", "direction", "brake", "written")

    def __init__(self, n_channels: int):
        self.pwm_counts = [PWM_MAX_COUNTS] * n_channels
        self.direction = [True] * n_channels
        self.brake = [True] * n_channels
        self.written = 0


class Firmware:
    def __init__(self, config: FirmwareConfig, db, eeprom_path: str | Path | None = None):
        self.config = config
        self.protocol = NodeProtocol.from_db(db, config.node_name, config.tx_cycle_ms)
        self.eeprom_path = Path(eeprom_path) if eeprom_path is not None else None
        n = self.n = config.n_channels
        self.outputs = Outputs(n)
        self._channels = tuple(range(n))
        # Static maps: q_c = wa*theta[ca] + wb*theta[cb]; generalised torque T_c = sa*tau[ca] + sb*tau[cb].
        self._mix = [(c, 1.0, c, 0.0) for c in range(n)]
        self._split = [(c, 1.0, c, 0.0) for c in range(n)]
        for pair in config.differential_pairs:
            p, r, k = pair.pitch_channel, pair.roll_channel, pair.roll_ratio
            self._mix[p], self._mix[r] = (p, 1.0, r, k), (p, 1.0, r, -k)
            self._split[p], self._split[r] = (p, 0.5, r, 0.5 / k), (p, 0.5, r, -0.5 / k)
        self._kt = [config.torque_per_amp_for(c) for c in range(n)]
        period = config.control_period_ns
        self._dt = config.control_period_s
        self._dt_current = config.current_period_ns * 1e-9
        self._vel_alpha = 1.0 - math.exp(-2.0 * math.pi * config.velocity_filter_hz * self._dt)
        ticks = lambda ms: max(1, math.ceil(ms * 1_000_000 / period))  # noqa: E731
        self._rail_ticks = ticks(config.pot_rail_ms)
        self._stuck_ticks = ticks(config.pot_stuck_ms) if config.pot_stuck_ms > 0 else 1 << 62
        self._oc_ticks_limit = ticks(config.overcurrent_fault_ms)
        self._thermal_ticks_limit = ticks(config.thermal_fault_ms)
        self._amps_per_count = config.amps_per_current_count
        self._rx = {
            self.protocol.estop_id: self._rx_estop, self.protocol.nmt_id: self._rx_nmt,
            self.protocol.sync_id: self._rx_sync,
            self.protocol.config_request_id: self._rx_config,
            **{fid: self._rx_setpoint for fid in self.protocol.setpoint_ids},
        }
        # Transmit only what this build has: joint pairs with channels, the foot if configured.
        self._periodic = tuple(
            tx for tx in self.protocol.periodic
            if not (tx.kind == "JointState" and 2 * tx.pair >= n)
            and not (tx.kind in ("Corners", "Wrench") and config.foot is None))
        self._status_index = next(i for i, tx in enumerate(self._periodic) if tx.kind == "Status")
        self._status_id = self._periodic[self._status_index].frame_id
        self.tec = 0
        self.rec = 0
        self._bus_off_seen = 0    # the CAN controller's latched bus-off count (not RAM: survives a reset)
        self._boot()

    # ------------------------------------------------------------------ boot and EEPROM
    def _boot(self) -> None:
        """Power-on / RESET_NODE: RAM cleared, tunables from EEPROM (or defaults), state BOOT."""
        n = self.n
        self.state = State.BOOT
        self._faults = 0
        self._events = 0
        self._faulted_channels = 0
        self.malformed_frames = 0
        self.clamped_setpoints = 0
        self.rejected_config = 0
        self.safety_refusals = 0                  # of rejected_config: safety writes outside PRE-OPERATIONAL
        self.watchdog_trips = 0
        self.bus_off_events = 0
        self.last_config_result = RESULT_OK
        self._eeprom_error = False                # latched WARN_EEPROM_ERROR (see _rx_nmt, _save)
        self._tx_queue: list[tuple[int, bytes]] = []
        self._tx_due: list[int] | None = None
        self._next_tx_ns = 0                      # min(self._tx_due): poll_tx's early exit
        self._heartbeat = 0
        self._last_feed_ns = 0
        self._pair_mode = [MODE_OFF] * 8
        self._torque_channels: tuple[int, ...] = ()
        self._setpoint = [0.0] * n
        self._integral = [0.0] * n
        self._current_integral = [0.0] * n
        self._current_target = [0.0] * n
        self._duty = [0.0] * n           # commanded by the control ISR, % (signed)
        self._applied_duty = [0.0] * n   # what reached the bridge after derating
        self._oc_scale = [1.0] * n
        self._oc_seen = [False] * n
        self._oc_count = [0] * n
        self._oc_hold = [0] * n
        self._thermal_count = [0] * n
        self._rail_count = [0] * n
        self._stuck_count = [0] * n
        self._theta = [0.0] * n
        self._velocity = [0.0] * n
        self._current_a = [0.0] * n
        self._last_pot = [-1] * n
        self._have_sample = False
        self._foot_counts = [0, 0, 0, 0]
        self.temperature_c = 25.0
        self._derating = False
        self._soft_limit = False
        self._thermal_any = False
        self._brake_all()
        self._load_tunables()

    def _load_tunables(self) -> None:
        channels = [{f: _f32(getattr(self.config.defaults_for(c), f)) for f in CHANNEL_FIELDS}
                    for c in range(self.n)]
        watchdog = _f32(self.config.watchdog_ms)
        if self.eeprom_path is not None:
            try:
                image = eeprom.read_file(self.eeprom_path)
            except OSError:
                image, self._eeprom_error = None, True
            if image is not None:
                stored = eeprom.decode_image(image, self.n)
                if stored is not None and self._stored_values_valid(*stored):
                    channels, watchdog = stored
                else:
                    self._eeprom_error = True
        self._set_tunables(channels, watchdog)

    def _stored_values_valid(self, channels, watchdog) -> bool:
        for values in channels:
            for index, param in PARAMETERS.items():
                if param.per_channel and validate_value(param, values[param.field], values) != RESULT_OK:
                    return False
        return validate_value(PARAMETERS[32], watchdog, {}) == RESULT_OK

    def _set_tunables(self, channels: list[dict[str, float]], watchdog_ms: float) -> None:
        self._tun = [dict(v) for v in channels]
        for f in CHANNEL_FIELDS:
            setattr(self, "_" + f, [v[f] for v in self._tun])
        self.watchdog_ms = watchdog_ms
        self._watchdog_ns = int(round(watchdog_ms * 1_000_000))

    def tunables(self, channel: int) -> dict[str, float]:
        """The channel's parameters now in effect (a copy)."""
        return dict(self._tun[channel])

    # ------------------------------------------------------------------ helpers
    def _brake_all(self) -> None:
        out = self.outputs
        out.written += 1
        for c in range(self.n):
            out.pwm_counts[c] = PWM_MAX_COUNTS
            out.direction[c] = True
            out.brake[c] = True
            self._applied_duty[c] = 0.0

    def _transition(self, event: Event, t_ns: int) -> None:
        new = next_state(self.state, event)
        if new == self.state:
            return
        old, self.state = self.state, new
        if new == State.BOOT:
            self._boot()
            return
        if new != State.OPERATIONAL:
            self._brake_all()
        if new == State.OPERATIONAL:
            self._last_feed_ns = t_ns
            self._pair_mode = [MODE_OFF] * 8
            self._torque_channels = ()
            self._integral = [0.0] * self.n
            self._current_integral = [0.0] * self.n
        if old == State.FAULT:
            self._faults = 0
            self._faulted_channels = 0
            self._oc_count = [0] * self.n
            self._oc_hold = [0] * self.n
            self._oc_scale = [1.0] * self.n
            self._oc_seen = [False] * self.n
            self._thermal_count = [0] * self.n
            self._rail_count = [0] * self.n
            self._stuck_count = [0] * self.n
        self._queue(self._status_id, self._build_status())

    def _fault(self, bit: int, t_ns: int, channel: int = -1) -> None:
        if bit == FAULT_WATCHDOG and not self._faults & FAULT_WATCHDOG:
            self.watchdog_trips += 1
        self._faults |= bit
        if channel >= 0:
            self._faulted_channels |= 1 << channel
        if self.state in (State.PRE_OPERATIONAL, State.OPERATIONAL):
            self._transition(Event.FAULT_DETECTED, t_ns)

    def _queue(self, can_id: int, data: bytes) -> None:
        if len(self._tx_queue) >= self.config.tx_queue_len:
            self._events |= EVENT_TX_OVERFLOW
            return
        self._tx_queue.append((can_id, data))

    def _malformed(self) -> None:
        self.malformed_frames += 1
        self._events |= EVENT_MALFORMED

    def _update_torque_channels(self) -> None:
        self._torque_channels = tuple(c for c in self._channels if self._pair_mode[c >> 1] == MODE_TORQUE)

    def _clamped(self) -> None:
        self.clamped_setpoints += 1
        self._events |= EVENT_CLAMPED

    @property
    def faults(self) -> int:
        """Latched fault bits (FAULT_*)."""
        return self._faults

    @property
    def eeprom_error(self) -> bool:
        """Status.Warn_EepromError: defaults in effect after a bad EEPROM, or a failed SAVE."""
        return self._eeprom_error

    @property
    def faulted_channels(self) -> int:
        return self._faulted_channels

    @property
    def watchdog_deadline_ns(self) -> int:
        """The watchdog trips at the first control ISR with t_ns >= this (when OPERATIONAL):
        ``watchdog_ms`` after the last SYNC or valid setpoint (or the NMT START)."""
        return self._last_feed_ns + self._watchdog_ns

    def status_flags(self) -> int:
        """All 15 Status flag bits as the next Status frame would carry them."""
        live = 0
        if self._derating:
            live |= WARN_DERATING
        if self._thermal_any:
            live |= WARN_THERMAL_FLAG
        if self._soft_limit:
            live |= WARN_SOFT_LIMIT
        if self.tec >= 128 or self.rec >= 128:
            live |= WARN_CAN_ERROR_PASSIVE
        if self._eeprom_error:
            live |= WARN_EEPROM_ERROR
        return self._faults | live | self._events

    def set_can_error_counters(self, tec: int, rec: int, bus_off_count: int | None = None) -> None:
        """The CAN controller's error counters, and its latched count of bus-off entries.

        A rise of ``bus_off_count`` (as a controller's latched bus-off interrupt flag, so a short
        bus-off between two polls is not missed) counts in Counters.BusOffEvents and sets
        Status.Event_BusOff; the node cannot transmit while bus-off, so the Status that carries it
        goes out after the recovery (ISO 11898-1: 128 x 11 recessive bits)."""
        self.tec = int(tec)
        self.rec = int(rec)
        if bus_off_count is not None and bus_off_count > self._bus_off_seen:
            self.bus_off_events += int(bus_off_count) - self._bus_off_seen
            self._bus_off_seen = int(bus_off_count)
            self._events |= EVENT_BUS_OFF

    # ------------------------------------------------------------------ CAN receive ISR
    def on_frame(self, can_id, data, t_ns: int) -> None:
        """Frame-receive handler. Never raises: unknown IDs are ignored, bad frames counted."""
        handler = self._rx.get(can_id) if isinstance(can_id, int) else None
        if handler is None:
            return
        if not isinstance(data, (bytes, bytearray, memoryview)):
            self._malformed()
            return
        handler(can_id, bytes(data), t_ns)

    def _rx_estop(self, can_id, data, t_ns) -> None:
        if len(data) != 1:
            self._malformed()
        elif data[0] & 1:
            self._fault(FAULT_ESTOP, t_ns)

    def _rx_sync(self, can_id, data, t_ns) -> None:
        if len(data) != 1:
            self._malformed()
        else:
            self._last_feed_ns = t_ns

    def _rx_nmt(self, can_id, data, t_ns) -> None:
        if len(data) != 2:
            self._malformed()
            return
        command, node = data[0], data[1]
        if node not in (0, self.protocol.node_id):
            return
        event = NMT_EVENTS.get(command)
        if event is None:
            self._malformed()
            return
        if event == Event.CLEAR_FAULT:
            self._eeprom_error = False    # acknowledged (in any state; the fault part needs FAULT)
        self._transition(event, t_ns)

    def _rx_setpoint(self, can_id, data, t_ns) -> None:
        pair, joints = self.protocol.setpoint_ids[can_id]
        if len(data) != 1 + 2 * joints or (data[0] & 0x0F) > MODE_TORQUE:
            self._malformed()
            return
        if self.state != State.OPERATIONAL:
            return
        self._last_feed_ns = t_ns
        mode = data[0] & 0x0F
        if mode != self._pair_mode[pair]:
            self._pair_mode[pair] = mode
            self._update_torque_channels()
            for c in (2 * pair, 2 * pair + 1):
                if c < self.n:
                    self._integral[c] = 0.0
                    self._current_integral[c] = 0.0
                    self._setpoint[c] = 0.0
                    self._duty[c] = 0.0
        if mode == MODE_OFF:
            return
        scale, span = SETPOINT_SCALE[mode], SETPOINT_RANGE[mode]
        for j in range(joints):
            c = 2 * pair + j
            if c >= self.n:
                continue
            raw = int.from_bytes(data[1 + 2 * j:3 + 2 * j], "little", signed=True)
            value = raw * scale
            if mode == MODE_POSITION:
                lo, hi = max(-span, self._position_min_deg[c]), min(span, self._position_max_deg[c])
            elif mode == MODE_DUTY:
                hi = min(span, self._duty_limit_pct[c])
                lo = -hi
            else:
                hi = min(span, self._torque_limit_nm[c])
                lo = -hi
            if value < lo:
                value = lo
                self._clamped()
            elif value > hi:
                value = hi
                self._clamped()
            self._setpoint[c] = value

    def _rx_config(self, can_id, data, t_ns) -> None:
        if len(data) != CONFIG_REQUEST.size:
            self._malformed()
            return
        head, index, value, sequence = CONFIG_REQUEST.unpack(data)
        command, channel = head & 0x0F, head >> 4
        result, reply_value = self._config(command, channel, index, value)
        self.last_config_result = result
        if result != RESULT_OK:
            self.rejected_config += 1
            self._events |= EVENT_CONFIG_REJECTED
        self._queue(self.protocol.config_response_id,
                    pack_config_response(command, channel, index, reply_value, sequence, result))

    def _config(self, command: int, channel: int, index: int, value: float) -> tuple[int, float]:
        if self.state == State.BOOT:
            return RESULT_WRONG_STATE, 0.0
        if command in (CMD_SAVE, CMD_RESTORE):
            if self.state == State.OPERATIONAL:
                return RESULT_WRONG_STATE, 0.0
            if command == CMD_RESTORE and self.state != State.PRE_OPERATIONAL:   # it writes the safety limits
                self.safety_refusals += 1
                return RESULT_SAFETY_PRE_OPERATIONAL_ONLY, 0.0
            if command == CMD_RESTORE:
                defaults = [{f: _f32(getattr(self.config.defaults_for(c), f)) for f in CHANNEL_FIELDS}
                            for c in range(self.n)]
                self._set_tunables(defaults, _f32(self.config.watchdog_ms))
                return RESULT_OK, 0.0
            return self._save(), 0.0
        if command not in (CMD_READ, CMD_WRITE):
            return RESULT_BAD_COMMAND, 0.0
        param = PARAMETERS.get(index)
        if param is None:
            return RESULT_UNKNOWN, 0.0
        if param.per_channel and channel >= self.n:
            return RESULT_BAD_CHANNEL, 0.0
        current = self._tun[channel][param.field] if param.per_channel else self.watchdog_ms
        if command == CMD_READ:
            return RESULT_OK, current
        result = validate_value(param, value, self._tun[channel] if param.per_channel else {})
        if result != RESULT_OK:
            return result, current
        if self.state != State.PRE_OPERATIONAL and param.needs_pre_operational(value, current):
            self.safety_refusals += 1
            return RESULT_SAFETY_PRE_OPERATIONAL_ONLY, current
        if param.per_channel:
            self._tun[channel][param.field] = value
            getattr(self, "_" + param.field)[channel] = value
        else:
            self._set_tunables(self._tun, value)
        return RESULT_OK, value

    def _save(self) -> int:
        if self.eeprom_path is None:
            self._eeprom_error = True
            return RESULT_EEPROM
        try:
            eeprom.write_file_atomic(self.eeprom_path, eeprom.encode_image(self._tun, self.watchdog_ms))
        except OSError:
            self._eeprom_error = True
            return RESULT_EEPROM
        self._eeprom_error = False    # the EEPROM now holds the values in effect
        return RESULT_OK

    # ------------------------------------------------------------------ control ISR (1 kHz)
    def control_isr(self, t_ns: int, inputs: Inputs) -> Outputs:
        if self.state == State.BOOT:
            self._transition(Event.BOOT_COMPLETE, t_ns)
            self._tx_due = [t_ns] * len(self._periodic)
            status = self._periodic[self._status_index]   # boot-up Status already queued
            self._tx_due[self._status_index] = t_ns + int(round(status.cycle_ms * 1_000_000))
            self._next_tx_ns = min(self._tx_due)
            if self._faults:
                self._transition(Event.FAULT_DETECTED, t_ns)
            # and on to the sampling below: the frames sent at the boot tick carry readings
        dt = self._dt
        pots, flags = inputs.pot_counts, inputs.thermal_flag
        theta, vel = self._theta, self._velocity
        zero, dpc = self._pot_zero_counts, self._pot_deg_per_count
        lo_deg, hi_deg = self._position_min_deg, self._position_max_deg
        rail_count, stuck_count, last_pot = self._rail_count, self._stuck_count, self._last_pot
        stuck_ticks = self._stuck_ticks
        thermal_count, oc_seen, oc_count = self._thermal_count, self._oc_seen, self._oc_count
        oc_hold = self._oc_hold
        applied = self._applied_duty
        alpha = self._vel_alpha
        rail_lo = self.config.pot_rail_margin_counts
        rail_hi = (1 << 12) - 1 - rail_lo
        first = not self._have_sample
        soft_limit = thermal_any = derating = False
        stuck_duty = self.config.pot_stuck_duty_pct
        for c in self._channels:
            counts = pots[c]
            angle = (counts - zero[c]) * dpc[c]
            vel[c] = 0.0 if first else vel[c] + alpha * ((angle - theta[c]) / dt - vel[c])
            theta[c] = angle
            if angle < lo_deg[c] or angle > hi_deg[c]:
                soft_limit = True
            # sensor faults: a rail reading, or a frozen reading while the drive pushes hard
            if counts <= rail_lo or counts >= rail_hi:
                rail_count[c] += 1
                if rail_count[c] >= self._rail_ticks:
                    self._fault(FAULT_POT_RAIL, t_ns, c)
            elif rail_count[c]:
                rail_count[c] = 0
            if counts == last_pot[c] and (applied[c] >= stuck_duty or applied[c] <= -stuck_duty):
                stuck_count[c] += 1
                if stuck_count[c] >= stuck_ticks:
                    self._fault(FAULT_POT_STUCK, t_ns, c)
            elif stuck_count[c]:
                stuck_count[c] = 0
            last_pot[c] = counts
            # thermal flag: derate at once, fault if it persists
            if flags[c]:
                thermal_any = derating = True
                thermal_count[c] += 1
                if thermal_count[c] >= self._thermal_ticks_limit:
                    self._fault(FAULT_THERMAL, t_ns, c)
            elif thermal_count[c]:
                thermal_count[c] = 0
            # overcurrent seen by the current ISR during the last period: derate, then fault.
            # A leaky bucket of overcurrent demand: +2 for a period with overcurrent, +1 for a
            # period spent derated (the drive wanted more than it got), -1 for a clean period
            # at full duty. The duty stays derated for OC_RECOVERY_PERIODS clean periods. So a
            # stalled motor that the derating alone keeps below the limit (trip, derate, retry,
            # trip, ...) still ends in a fault, and a short spike drains away.
            if oc_seen[c]:
                oc_seen[c] = False
                derating = True
                oc_count[c] += 2
                oc_hold[c] = OC_RECOVERY_PERIODS
            elif oc_hold[c]:
                oc_hold[c] -= 1
                oc_count[c] += 1
                if oc_hold[c]:
                    derating = True
                else:
                    self._oc_scale[c] = 1.0
            elif oc_count[c]:
                oc_count[c] -= 1
            if oc_count[c] >= 2 * self._oc_ticks_limit:
                self._fault(FAULT_OVERCURRENT, t_ns, c)
        self._have_sample = True
        self._soft_limit, self._thermal_any, self._derating = soft_limit, thermal_any, derating
        if self.config.foot is not None:
            self._foot_counts = list(inputs.foot_counts)
        if inputs.board_temperature_counts is not None:
            volts = inputs.board_temperature_counts * self.config.adc_reference_v / 4096.0
            self.temperature_c = (volts - self.config.temperature_v_at_0c) / self.config.temperature_v_per_c
        if self.state == State.OPERATIONAL and t_ns - self._last_feed_ns >= self._watchdog_ns:
            self._fault(FAULT_WATCHDOG, t_ns)
        if self.state != State.OPERATIONAL:
            return self.outputs
        self._control_law()
        return self._write_outputs()

    def _control_law(self) -> None:
        dt = self._dt
        theta, vel, sp = self._theta, self._velocity, self._setpoint
        modes, duties, integrals = self._pair_mode, self._duty, self._integral
        duty_limit, thermal_count = self._duty_limit_pct, self._thermal_count
        thermal_derate = self.config.thermal_derate
        for c, (ca, wa, cb, wb) in zip(self._channels, self._mix):
            mode = modes[c >> 1]
            limit = duty_limit[c]
            if thermal_count[c]:
                limit *= thermal_derate
            if mode == MODE_POSITION:
                duty, integrals[c] = pid_step(
                    wa * (sp[ca] - theta[ca]) + wb * (sp[cb] - theta[cb]),
                    wa * vel[ca] + wb * vel[cb], integrals[c], self._position_kp[c],
                    self._position_ki[c], self._position_kd[c], dt, self._integral_limit_pct[c], limit)
            elif mode == MODE_DUTY:
                duty = sp[c]
                duty = limit if duty > limit else -limit if duty < -limit else duty
                if self._pushes_past_limit(c, duty):
                    duty = 0.0
            elif mode == MODE_TORQUE:
                sa, ka, sb, kb = self._split[c]
                torque = ka * self._limited_torque(sa) + kb * self._limited_torque(sb)
                amps = torque / self._kt[c].at(wa * theta[ca] + wb * theta[cb])
                ratio = self._back_drive_torque_ratio[c]
                if ratio != 1.0:   # back-driven: the screw's friction helps, ask the motor for less
                    v = wa * vel[ca] + wb * vel[cb]
                    s = (-v if torque > 0.0 else v) / self._friction_velocity_deg_s[c]
                    if s > 0.0:
                        amps *= 1.0 - (1.0 if s > 1.0 else s) * (1.0 - ratio)
                cl = self._current_limit_a[c]
                self._current_target[c] = cl if amps > cl else -cl if amps < -cl else amps
                duty = duties[c]  # the current ISR owns the duty in torque mode
                duty = limit if duty > limit else -limit if duty < -limit else duty
            else:
                duty = 0.0
            duties[c] = duty

    def _limited_torque(self, c: int) -> float:
        """Joint torque setpoint of slot c with the soft limits applied (no push outward)."""
        tau = self._setpoint[c]
        if (tau > 0 and self._theta[c] >= self._position_max_deg[c]) or (
                tau < 0 and self._theta[c] <= self._position_min_deg[c]):
            return 0.0
        return tau

    def _pushes_past_limit(self, c: int, duty: float) -> bool:
        ca, wa, cb, wb = self._mix[c]
        for j in {ca, cb}:
            if (duty > 0 and self._theta[j] >= self._position_max_deg[j]) or (
                    duty < 0 and self._theta[j] <= self._position_min_deg[j]):
                return True
        return False

    def _write_outputs(self) -> Outputs:
        out, duty, scale, modes = self.outputs, self._duty, self._oc_scale, self._pair_mode
        pwm, direction, brake, applied = out.pwm_counts, out.direction, out.brake, self._applied_duty
        out.written += 1
        for c in self._channels:
            if modes[c >> 1] == MODE_OFF:      # OFF: the braked safe state, as outside OPERATIONAL
                pwm[c], direction[c], brake[c], applied[c] = PWM_MAX_COUNTS, True, True, 0.0
                continue
            d = duty[c] * scale[c]
            applied[c] = d
            if d >= 0.0:
                pwm[c] = int(d * _PWM_PER_PCT + 0.5)
                direction[c] = True
            else:
                pwm[c] = int(-d * _PWM_PER_PCT + 0.5)
                direction[c] = False
            brake[c] = False
        return out

    # ------------------------------------------------------------------ current ISR (10 kHz)
    @property
    def amps_per_current_count(self) -> float:
        return self._amps_per_count

    def passive_current_limits_a(self) -> list[float] | None:
        """The channels' current limits (A) while the current ISR is passive, else None.

        Passive: no torque loop runs (no channel in TORQUE mode, or not OPERATIONAL), so a reading
        only replaces the last one unless its amps (counts x ``amps_per_current_count``) exceed its
        channel's limit. Sampling several times and calling the ISR once, with the last reading or
        at the first reading over a limit, then leaves the firmware exactly as calling it every
        time would (tests/integration/test_robot_wiring_batched.py)."""
        if self._torque_channels and self.state == State.OPERATIONAL:
            return None
        return self._current_limit_a

    def current_isr(self, t_ns: int, inputs: Inputs) -> Outputs:
        """Current-sense sampling, cycle-by-cycle overcurrent derating, torque-mode PI loop."""
        apc, derate = self._amps_per_count, self.config.overcurrent_derate
        cur, scale = self._current_a, self._oc_scale
        changed = False
        for c, counts, forward, limit in zip(self._channels, inputs.current_counts,
                                             self.outputs.direction, self._current_limit_a):
            amps = counts * apc
            cur[c] = amps if forward else -amps
            if amps > limit:
                self._oc_seen[c] = True
                if scale[c] != derate:
                    scale[c] = derate
                    changed = True
        if self.state != State.OPERATIONAL:
            return self.outputs
        if self._torque_channels:
            self._current_loop(cur, scale)
        if changed:
            self._write_outputs()
        return self.outputs

    def _current_loop(self, cur: list[float], scale: list[float]) -> None:
        """Torque-mode PI on the sensed current; the same law as ``pid.pi_step``, inlined for the
        10 kHz path (tests/unit/test_mcu_firmware.py checks them against each other)."""
        dt, out = self._dt_current, self.outputs
        pwm, direction, brake, applied = out.pwm_counts, out.direction, out.brake, self._applied_duty
        out.written += 1
        for c in self._torque_channels:
            limit = self._duty_limit_pct[c]
            if self._thermal_count[c] > 0:
                limit *= self.config.thermal_derate
            error = self._current_target[c] - cur[c]
            proportional = self._current_kp[c] * error
            integral = self._current_integral[c]
            candidate = integral + self._current_ki[c] * error * dt
            if candidate > limit:
                candidate = limit
            elif candidate < -limit:
                candidate = -limit
            u = proportional + candidate
            if (u > limit and error > 0.0) or (u < -limit and error < 0.0):
                candidate = integral if -limit <= integral <= limit else (limit if integral > 0 else -limit)
                u = proportional + candidate
            if u > limit:
                u = limit
            elif u < -limit:
                u = -limit
            self._current_integral[c] = candidate
            self._duty[c] = u
            d = u * scale[c]
            applied[c] = d
            if d >= 0.0:
                pwm[c] = int(d * _PWM_PER_PCT + 0.5)
                direction[c] = True
            else:
                pwm[c] = int(-d * _PWM_PER_PCT + 0.5)
                direction[c] = False
            brake[c] = False

    # ------------------------------------------------------------------ transmit
    def next_tx_due_ns(self) -> int | None:
        if self._tx_queue:
            return 0
        return min(self._tx_due) if self._tx_due else None

    def poll_tx(self, t_ns: int) -> list[tuple[int, bytes]]:
        frames, self._tx_queue = self._tx_queue, []
        if self._tx_due is None or self.state == State.BOOT or t_ns < self._next_tx_ns:
            return frames
        for i, tx in enumerate(self._periodic):
            due = self._tx_due[i]
            if t_ns < due:
                continue
            period = int(round(tx.cycle_ms * 1_000_000))
            self._tx_due[i] = due + period * (1 + (t_ns - due) // period)
            frames.append((tx.frame_id, self._build(tx)))
        self._next_tx_ns = min(self._tx_due)
        return frames

    def _build(self, tx) -> bytes:
        kind = tx.kind
        if kind == "JointState":
            chans = [2 * tx.pair + j for j in range(self.protocol.joints_per_pair[tx.pair])]
            return pack_joint_state(
                [self._theta[c] if c < self.n else 0.0 for c in chans],
                [self._velocity[c] if c < self.n else 0.0 for c in chans],
                [self._current_a[c] if c < self.n else 0.0 for c in chans])
        if kind == "Corners":
            return pack_corners(self.foot_forces_n())
        if kind == "Wrench":
            return pack_wrench(*self.foot_wrench())
        if kind == "Status":
            return self._build_status()
        return pack_counters(self.malformed_frames, self.clamped_setpoints, self.rejected_config,
                             self.watchdog_trips, self.last_config_result, self.bus_off_events)

    def _build_status(self) -> bytes:
        data = pack_status(int(self.state), self._heartbeat, self.status_flags(), self.temperature_c,
                           self.tec, self.rec, self._faulted_channels)
        self._heartbeat = (self._heartbeat + 1) & 0x0F
        self._events = 0
        return data

    def foot_forces_n(self) -> list[float]:
        """Calibrated corner forces (N) from the last sampled counts: F = M @ counts + offset."""
        foot = self.config.foot
        if foot is None:
            return [0.0, 0.0, 0.0, 0.0]
        counts = self._foot_counts
        return [sum(m * x for m, x in zip(row, counts)) + off
                for row, off in zip(foot.calibration_n_per_count, foot.offset_n)]

    def foot_wrench(self) -> tuple[float, float, float]:
        """(Fz, Mx, My): Fz = sum F, Mx = sum y F, My = -sum x F about the foot centre."""
        forces = self.foot_forces_n()
        foot = self.config.foot
        if foot is None:
            return 0.0, 0.0, 0.0
        return (sum(forces), sum(y * f for y, f in zip(foot.corner_y_m, forces)),
                -sum(x * f for x, f in zip(foot.corner_x_m, forces)))

    # ------------------------------------------------------------------ inspection
    def joint_angles_deg(self) -> list[float]:
        return list(self._theta)

    def joint_velocities_deg_s(self) -> list[float]:
        return list(self._velocity)

    def motor_currents_a(self) -> list[float]:
        return list(self._current_a)

    def duty_pct(self) -> list[float]:
        """Signed duty that reached the bridge (after derating); 0 when braked."""
        return list(self._applied_duty)
