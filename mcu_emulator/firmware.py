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

The per-tick numerics are not here: the firmware's state is its row of a ``FirmwareArrays``
(``mcu_emulator.core``: arrays with a leading row axis, one row per MCU) and the ISRs are the
core's compiled kernels over it. ``Firmware`` is the face on the bus: frame handlers, the
state-machine table, EEPROM, configuration, the frames it sends; it writes into its row and
turns the kernels' reports (a fault that changes the state) into table transitions.
``Inputs`` is a convenience for driving one firmware by hand (tests, benches): ``control_isr``
and ``current_isr`` copy it into the row's ADC registers. A robot's wiring writes the registers
of all its MCUs' rows itself and runs the kernels over them (``Firmware(..., arrays=, row=)``,
``begin_control_tick`` / ``end_control_tick``).

``out`` is the same ``Outputs`` object every call (a view of the PWM registers): per channel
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

CAN FD (the DBC's ``<Prefix>_Setpoints`` / ``<Prefix>_JointStates``, every pair in one frame): the
Setpoints frame is taken in any profile and acts as the node's per-pair Setpoint frames sent at
once (a bad Mode in any pair drops the whole frame); the JointStates frame is sent when the
traffic profile gives it a cycle time. ``poll_tx`` returns them as ``(can_id, bytes)`` like the
rest; which IDs go as FD frames is the DBC's to say (``protocol`` / the wiring).

CANopen (CiA 301): NMT node control, SYNC (with or without its counter byte), the heartbeat at
the producer heartbeat time 1017h (a BOOT_UP heartbeat after every reset), an EMCY on entering
and leaving FAULT, and an expedited SDO server for the object dictionary of ``dbc.objects`` (the
configuration parameters 2000h+k, store 1010h, restore 1011h, CLEAR_FAULT 2100h). In STOPPED only
NMT and the heartbeat are served (no SDO, no robot frames).

Never raises on frames: unknown IDs are ignored; a wrong length, bad mode or bad NMT command is
counted (Counters.MalformedFrames) and flagged (Status.Event_MalformedFrame); out-of-range
setpoints are clamped, counted and flagged; a refused SDO access is answered with its CiA 301
abort code, counted (RejectedConfig, LastConfigResult the firmware's reason) and flagged. Safety
parameters (``config.Parameter.safety``: watchdog, current and torque limits, soft limits moved
outward) are written only in PRE-OPERATIONAL; elsewhere the write is refused with
SAFETY_PRE_OPERATIONAL_ONLY (abort 08000022h, counted in RejectedConfig and in
``safety_refusals``), so a running drive cannot have its watchdog stretched or its limits opened.
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

from dbc import objects
import numpy as np

from mcu_emulator import eeprom
from mcu_emulator.config import (
    CHANNEL_FIELDS, PARAMETERS, FirmwareConfig, validate_value,
)
from mcu_emulator.core import (  # noqa: F401  (the Status bits and modes are the firmware's API)
    AMPS_PER_COUNT, APPLIED, BOARD_TEMP_COUNTS, BRAKE, CURRENT_A, CURRENT_COUNTS, CURRENT_INTEGRAL,
    CURRENT_TARGET, DIR, DT_CURRENT_S, DT_S, DUTY, EVENT_CLAMPED, EVENT_CONFIG_REJECTED,
    EVENT_BUS_OFF, EVENT_MALFORMED, EVENT_TX_OVERFLOW, FAULT_ESTOP, FAULT_OVERCURRENT,
    FAULT_POT_RAIL, FAULT_POT_STUCK, FAULT_THERMAL, FAULT_WATCHDOG, FAULTED_CHANNELS, FAULTS,
    HAVE_SAMPLE, INTEGRAL, KT_POINTS, LAST_FEED_NS, LAST_POT, LIVE, MAX_PAIRS, MIX_A, MIX_B, MIX_WA,
    MIX_WB, MODE0, MODE_DUTY, MODE_OFF, MODE_POSITION, MODE_TORQUE, N_CHANNELS, OC_COUNT,
    OC_DERATE, OC_HOLD, OC_RECOVERY_PERIODS, OC_SCALE, OC_SEEN, OC_TICKS, POT_COUNTS, PWM, RAIL_COUNT,
    RAIL_LO, RAIL_TICKS, REPORT, REPORT_FAULT_DETECTED, SETPOINT, SNAP_CHANNELS, SNAP_FAULTS,
    SNAP_LIVE, SNAP_TEMPERATURE, SPLIT_A, SPLIT_B, SPLIT_KA, SPLIT_KB, STATE, STUCK_COUNT,
    STUCK_DUTY_PCT, STUCK_TICKS, TEMP_V_AT_0C, TEMP_V_PER_C, TEMPERATURE_C, THERMAL_COUNT,
    THERMAL_DERATE, THERMAL_FLAG, THERMAL_TICKS, THETA, TUNABLE_ROW, VEL_ALPHA, VELOCITY,
    WARN_CAN_ERROR_PASSIVE, WARN_DERATING, WARN_EEPROM_ERROR, WARN_SOFT_LIMIT, WARN_THERMAL_FLAG, WATCHDOG_NS,
    WATCHDOG_TRIPS, WRITTEN, ADC_REFERENCE_V, FOOT_COUNTS, FOOT_FORCES, FOOT_M0, FOOT_OFFSET,
    FOOT_WRENCH, FOOT_X, FOOT_Y, HAS_FOOT, FirmwareArrays, brake_rows, control_isr_rows,
    current_isr_rows, foot_rows, raise_fault, setpoint_rows,
)
from mcu_emulator.protocol import (
    CONFIG_RESULTS, EMCY_ERROR_CODES, EMCY_FAULT_FLAGS, NMT_COMMANDS, SDO_CLIENT_COMMANDS,
    SETPOINT_MODE, SETPOINT_RAW, STATUS_FLAGS, NodeProtocol, pack_corners, pack_counters,
    pack_emcy, pack_heartbeat, pack_joint_state, pack_sdo_abort, pack_sdo_download_ack,
    pack_sdo_upload, pack_status, pack_wrench, unpack_estop, unpack_nmt, unpack_sdo_request,
)
from mcu_emulator.state_machine import NMT_STATE_OF, Event, State, next_state

NMT_EVENTS = {code: Event[name] for name, code in NMT_COMMANDS.items()}
# The configuration operations behind the object dictionary (parameter objects, 1010h, 1011h).
CMD_READ, CMD_WRITE, CMD_SAVE, CMD_RESTORE = 0, 1, 2, 3
RESULT_OK, RESULT_UNKNOWN, RESULT_BAD_CHANNEL, RESULT_BAD_COMMAND, RESULT_WRONG_STATE, RESULT_EEPROM = (
    CONFIG_RESULTS[k] for k in ("OK", "UNKNOWN_PARAMETER", "BAD_CHANNEL", "BAD_COMMAND",
                                "WRONG_STATE", "EEPROM_ERROR"))
RESULT_SAFETY_PRE_OPERATIONAL_ONLY = CONFIG_RESULTS["SAFETY_PRE_OPERATIONAL_ONLY"]
_ABORT_OF_RESULT = {CONFIG_RESULTS[name]: code for name, code in objects.RESULT_ABORT.items()}
_SDO_UPLOAD, _SDO_DOWNLOAD = SDO_CLIENT_COMMANDS["UPLOAD"], SDO_CLIENT_COMMANDS["DOWNLOAD"]
_SDO_CLIENT_ABORT = SDO_CLIENT_COMMANDS["ABORT"]
# EMCY (CiA 301 7.2.7): each fault's error code and error-register bits, bit i = EMCY_FAULT_FLAGS[i]
_EMCY_OF_FAULT = tuple(objects.FAULT_EMCY[name] for name in EMCY_FAULT_FLAGS)
_EMCY_ERROR_RESET = EMCY_ERROR_CODES["ERROR_RESET"]
_FAULT_BITS_IN_STATUS = tuple(STATUS_FLAGS.index(name) for name in EMCY_FAULT_FLAGS)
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
    """The PWM/DIR/BRAKE registers of one firmware's row, read as lists (one object per firmware).

    ``written`` counts the register writes."""
    __slots__ = ("_I", "_RI", "_row", "_n")

    def __init__(self, arrays: FirmwareArrays, row: int, n_channels: int):
        self._I, self._RI, self._row, self._n = arrays.I, arrays.RI, row, n_channels

    @property
    def pwm_counts(self) -> list[int]:
        return self._I[PWM, self._row, :self._n].tolist()

    @property
    def direction(self) -> list[bool]:
        return (self._I[DIR, self._row, :self._n] != 0).tolist()

    @property
    def brake(self) -> list[bool]:
        return (self._I[BRAKE, self._row, :self._n] != 0).tolist()

    @property
    def written(self) -> int:
        return int(self._RI[WRITTEN, self._row])


def _row_value(table: str, index: int, kind=int):
    """A per-row scalar of the firmware's arrays as an attribute of the face."""
    def get(self):
        return kind(getattr(self, table)[index, self._row])

    def set(self, value):
        getattr(self, table)[index, self._row] = value
    return property(get, set)


class Firmware:
    """One MCU's firmware face; its state is row ``row`` of ``arrays`` (a one-row
    ``FirmwareArrays`` of its own when none is given)."""

    state = _row_value("_RI", STATE, State)
    _faults = _row_value("_RI", FAULTS)
    _faulted_channels = _row_value("_RI", FAULTED_CHANNELS)
    _last_feed_ns = _row_value("_RI", LAST_FEED_NS)
    _watchdog_ns = _row_value("_RI", WATCHDOG_NS)
    watchdog_trips = _row_value("_RI", WATCHDOG_TRIPS)
    temperature_c = _row_value("_RF", TEMPERATURE_C, float)

    def __init__(self, config: FirmwareConfig, db, eeprom_path: str | Path | None = None, *,
                 arrays: FirmwareArrays | None = None, row: int = 0):
        self.config = config
        self.protocol = NodeProtocol.from_db(db, config.node_name, config.tx_cycle_ms)
        self.eeprom_path = Path(eeprom_path) if eeprom_path is not None else None
        n = self.n = config.n_channels
        kt = [config.torque_per_amp_for(c) for c in range(n)]
        points = max(len(t.q_deg) for t in kt)
        if arrays is None:
            arrays, row = FirmwareArrays(1, n, points), 0
        if not 0 <= row < arrays.rows or arrays.channels < n or arrays.KX.shape[2] < points:
            raise ValueError(f"arrays: row {row} of {arrays.rows}, {arrays.channels} channels, "
                             f"{arrays.KX.shape[2]} table points cannot hold this firmware")
        self.arrays, self._row = arrays, row
        self._F, self._I, self._RF, self._RI = arrays.F, arrays.I, arrays.RF, arrays.RI
        self._args = arrays.kernel_args()
        F, I, RF, RI, r = arrays.F, arrays.I, arrays.RF, arrays.RI, row
        self.outputs = Outputs(arrays, row, n)
        self._channels = tuple(range(n))
        # Static maps: q_c = wa*theta[ca] + wb*theta[cb]; generalised torque T_c = sa*tau[ca] + sb*tau[cb].
        mix = [(c, 1.0, c, 0.0) for c in range(n)]
        split = [(c, 1.0, c, 0.0) for c in range(n)]
        for pair in config.differential_pairs:
            p, q, k = pair.pitch_channel, pair.roll_channel, pair.roll_ratio
            mix[p], mix[q] = (p, 1.0, q, k), (p, 1.0, q, -k)
            split[p], split[q] = (p, 0.5, q, 0.5 / k), (p, 0.5, q, -0.5 / k)
        for c in range(n):
            I[MIX_A, r, c], F[MIX_WA, r, c], I[MIX_B, r, c], F[MIX_WB, r, c] = mix[c]
            I[SPLIT_A, r, c], F[SPLIT_KA, r, c], I[SPLIT_B, r, c], F[SPLIT_KB, r, c] = split[c]
            I[KT_POINTS, r, c] = len(kt[c].q_deg)
            arrays.KX[r, c, :len(kt[c].q_deg)] = kt[c].q_deg
            arrays.KY[r, c, :len(kt[c].q_deg)] = kt[c].nm_per_a
        period = config.control_period_ns
        dt = config.control_period_s
        ticks = lambda ms: max(1, math.ceil(ms * 1_000_000 / period))  # noqa: E731
        RI[N_CHANNELS, r] = n
        RI[RAIL_TICKS, r] = ticks(config.pot_rail_ms)
        RI[STUCK_TICKS, r] = ticks(config.pot_stuck_ms) if config.pot_stuck_ms > 0 else 1 << 62
        RI[OC_TICKS, r] = ticks(config.overcurrent_fault_ms)
        RI[THERMAL_TICKS, r] = ticks(config.thermal_fault_ms)
        RI[RAIL_LO, r] = config.pot_rail_margin_counts
        RI[BOARD_TEMP_COUNTS, r] = -1
        RF[DT_S, r] = dt
        RF[DT_CURRENT_S, r] = config.current_period_ns * 1e-9
        RF[VEL_ALPHA, r] = 1.0 - math.exp(-2.0 * math.pi * config.velocity_filter_hz * dt)
        RF[AMPS_PER_COUNT, r] = self._amps_per_count = config.amps_per_current_count
        RF[STUCK_DUTY_PCT, r] = config.pot_stuck_duty_pct
        RF[THERMAL_DERATE, r] = config.thermal_derate
        RF[OC_DERATE, r] = config.overcurrent_derate
        RF[ADC_REFERENCE_V, r] = config.adc_reference_v
        RF[TEMP_V_AT_0C, r] = config.temperature_v_at_0c
        RF[TEMP_V_PER_C, r] = config.temperature_v_per_c
        # per-channel views of the row (the frame handlers index them as lists)
        for f in CHANNEL_FIELDS:
            setattr(self, "_" + f, F[TUNABLE_ROW[f], r, :n])
        for name, index in (("_theta", THETA), ("_velocity", VELOCITY), ("_current_a", CURRENT_A),
                            ("_integral", INTEGRAL), ("_current_integral", CURRENT_INTEGRAL),
                            ("_current_target", CURRENT_TARGET), ("_duty", DUTY),
                            ("_applied_duty", APPLIED), ("_oc_scale", OC_SCALE), ("_setpoint", SETPOINT)):
            setattr(self, name, F[index, r, :n])
        for name, index in (("_oc_seen", OC_SEEN), ("_oc_count", OC_COUNT), ("_oc_hold", OC_HOLD),
                            ("_thermal_count", THERMAL_COUNT), ("_rail_count", RAIL_COUNT),
                            ("_stuck_count", STUCK_COUNT), ("_last_pot", LAST_POT)):
            setattr(self, name, I[index, r, :n])
        self._pair_mode = RI[MODE0:MODE0 + MAX_PAIRS, r]
        self._raw_setpoint = np.zeros((1, 2), np.int64)     # a Setpoint frame's raw values
        self._clamp_count = np.zeros(1, np.int64)
        foot = config.foot
        self._foot_counts = arrays.FOOT[r, FOOT_COUNTS]    # the load cells' registers
        RI[HAS_FOOT, r] = foot is not None
        if foot is not None:
            arrays.FOOT[r, FOOT_M0:FOOT_M0 + 4] = foot.calibration_n_per_count
            arrays.FOOT[r, FOOT_OFFSET] = foot.offset_n
            arrays.FOOT[r, FOOT_X], arrays.FOOT[r, FOOT_Y] = foot.corner_x_m, foot.corner_y_m
        self._rx = {
            self.protocol.estop_id: self._rx_estop, self.protocol.nmt_id: self._rx_nmt,
            self.protocol.sync_id: self._rx_sync,
            self.protocol.sdo_request_id: self._rx_sdo,
            **{fid: self._rx_setpoint for fid in self.protocol.setpoint_ids},
        }
        if self.protocol.setpoints_fd is not None:
            self._rx[self.protocol.setpoints_fd.frame_id] = self._rx_setpoints_fd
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
        self.bus_off_events = 0
        self.last_config_result = RESULT_OK
        self._eeprom_error = False                # latched WARN_EEPROM_ERROR (see _rx_nmt, _save)
        self._tx_queue: list[tuple[int, bytes]] = []
        self._tx_due: list[int] | None = None
        self._next_tx_ns = 0                      # min(self._tx_due): poll_tx's early exit
        self._heartbeat = 0
        self.heartbeat_ms = int(round(self.protocol.heartbeat_ms))   # 1017h, power-on value
        self._hb_due: int | None = None               # next CANopen heartbeat (None: none due)
        self._torque_channels: tuple[int, ...] = ()
        # RAM of the row: duty (commanded by the control ISR, % signed), applied (what reached
        # the bridge after derating), integrals, filters, protection counters
        F, I, RI, r = self._F, self._I, self._RI, self._row
        for index in (THETA, VELOCITY, CURRENT_A, INTEGRAL, CURRENT_INTEGRAL, CURRENT_TARGET, DUTY,
                      APPLIED, SETPOINT):
            F[index, r, :n] = 0.0
        F[OC_SCALE, r, :n] = 1.0
        for index in (OC_SEEN, OC_COUNT, OC_HOLD, THERMAL_COUNT, RAIL_COUNT, STUCK_COUNT):
            I[index, r, :n] = 0
        I[LAST_POT, r, :n] = -1
        for index in (LAST_FEED_NS, HAVE_SAMPLE, LIVE, REPORT, WATCHDOG_TRIPS):
            RI[index, r] = 0
        self._pair_mode[:] = MODE_OFF
        self._foot_counts[:] = 0
        foot_rows(r, r + 1, RI, self.arrays.FOOT)
        self.temperature_c = 25.0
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
            getattr(self, "_" + f)[:] = [v[f] for v in self._tun]
        self.watchdog_ms = watchdog_ms
        self._watchdog_ns = int(round(watchdog_ms * 1_000_000))

    def tunables(self, channel: int) -> dict[str, float]:
        """The channel's parameters now in effect (a copy)."""
        return dict(self._tun[channel])

    # ------------------------------------------------------------------ helpers
    def _brake_all(self) -> None:
        brake_rows(self._row, self._row + 1, self._F, self._I, self._RI)

    def _transition(self, event: Event, t_ns: int, snapshot: bool = False) -> None:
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
            self._pair_mode[:] = MODE_OFF
            self._torque_channels = ()
            self._integral[:] = 0.0
            self._current_integral[:] = 0.0
        if new == State.FAULT:
            self._queue(self.protocol.emcy_id, self._build_emcy(snapshot))
        if old == State.FAULT:
            self._queue(self.protocol.emcy_id, pack_emcy(_EMCY_ERROR_RESET, 0, 0, 0, self.temperature_c))
            self._faults = 0
            self._faulted_channels = 0
            for counter in (self._oc_count, self._oc_hold, self._oc_seen, self._thermal_count,
                            self._rail_count, self._stuck_count):
                counter[:] = 0
            self._oc_scale[:] = 1.0
        if new == State.STOPPED:
            return                    # CiA 301 7.3.2.2.3: in STOPPED only NMT and the heartbeat
        self._queue(self._status_id, self._build_status(snapshot))

    def _fault(self, bit: int, t_ns: int, channel: int = -1) -> None:
        """Latch a fault from a frame handler (the kernels' own ``core.raise_fault``)."""
        raise_fault(self._row, bit, channel, *self._args)
        self.end_control_tick(t_ns)

    def end_control_tick(self, t_ns: int) -> None:
        """Turn the kernels' report for this row (a fault the table makes a state change) into
        the transition, its Status frame carrying the values of the moment of the fault."""
        report = int(self._RI[REPORT, self._row])
        if report:
            self._RI[REPORT, self._row] = 0
            if report & REPORT_FAULT_DETECTED:
                self._transition(Event.FAULT_DETECTED, t_ns, snapshot=True)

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
    def foot_registers(self) -> np.ndarray:
        """The load cells' four ADC registers (a view of this MCU's row), which the wiring writes
        each control tick and the control ISR reads."""
        return self._foot_counts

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
        return self._flags(self._faults, int(self._RI[LIVE, self._row]))

    def _flags(self, faults: int, live: int) -> int:
        """``live``: the ISR's derating / thermal flag / soft limit warning bits."""
        if self.tec >= 128 or self.rec >= 128:
            live |= WARN_CAN_ERROR_PASSIVE
        if self._eeprom_error:
            live |= WARN_EEPROM_ERROR
        return faults | live | self._events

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
        elif unpack_estop(data)[0]:
            self._fault(FAULT_ESTOP, t_ns)

    def _rx_sync(self, can_id, data, t_ns) -> None:
        if len(data) > 1:             # CiA 301 7.2.5: DLC 0, or 1 with the counter
            self._malformed()
        else:
            self._last_feed_ns = t_ns

    def _rx_nmt(self, can_id, data, t_ns) -> None:
        if len(data) != 2:
            self._malformed()
            return
        command, node = unpack_nmt(data)
        if node not in (0, self.protocol.node_id):
            return
        event = NMT_EVENTS.get(command)
        if event is None:
            self._malformed()
            return
        if event == Event.RESET_COMMUNICATION:
            self._reset_communication(t_ns)
            return
        self._transition(event, t_ns)

    def _reset_communication(self, t_ns: int) -> None:
        """NMT RESET_COMMUNICATION (CiA 301 7.3.2.2.4): the communication objects (1017h) back to
        their power-on values, then PRE-OPERATIONAL with a BOOT_UP heartbeat; the application
        (tunables, latched faults, counters) stays as it is, so a node in FAULT stays in FAULT."""
        if self.state == State.BOOT:
            return                    # still initialising: it is about to boot up anyway
        self.heartbeat_ms = int(round(self.protocol.heartbeat_ms))
        self._transition(Event.RESET_COMMUNICATION, t_ns)
        self._boot_up_heartbeat(t_ns)

    def _clear_fault(self, t_ns: int) -> None:
        """CLEAR_FAULT (object 2100h): acknowledges Warn_EepromError in any state and leaves FAULT."""
        self._eeprom_error = False
        self._transition(Event.CLEAR_FAULT, t_ns)

    def _rx_setpoint(self, can_id, data, t_ns) -> None:
        pair, joints = self.protocol.setpoint_ids[can_id]
        if len(data) != 1 + 2 * joints:
            self._malformed()
            return
        (mode,) = SETPOINT_MODE[joints](data)
        if mode > MODE_TORQUE:
            self._malformed()
            return
        if self.state != State.OPERATIONAL:
            return
        self._set_pair(pair, mode, SETPOINT_RAW[joints][mode](data) if mode != MODE_OFF else (), t_ns)

    def _rx_setpoints_fd(self, can_id, data, t_ns) -> None:
        """``<Prefix>_Setpoints`` (CAN FD): every pair's Setpoint in one frame, each pair as its
        classic frame; a bad Mode in any pair drops the whole frame (counted malformed)."""
        fd = self.protocol.setpoints_fd
        if len(data) != fd.length:
            self._malformed()
            return
        modes = fd.unpack_modes(data)
        if any(mode > MODE_TORQUE for mode in modes):
            self._malformed()
            return
        if self.state != State.OPERATIONAL:
            return
        for pair, mode in enumerate(modes):
            self._set_pair(pair, mode, fd.raw_values[pair][mode](data) if mode != MODE_OFF else (), t_ns)

    def _set_pair(self, pair: int, mode: int, raw_values, t_ns: int) -> None:
        """One pair's setpoint from its frame's raw values: the core's Setpoint kernel feeds the
        watchdog, clears the pair on a new mode, scales by the DBC's factor and clamps."""
        changed = mode != self._pair_mode[pair]
        raw = self._raw_setpoint
        for j, value in enumerate(raw_values):
            raw[0, j] = value
        clamped = self._clamp_count
        clamped[0] = 0
        setpoint_rows(self._row, self._row + 1, pair, mode, raw[:, :len(raw_values)], t_ns, self._F, self._RI,
                      clamped)
        if changed:
            self._update_torque_channels()
        for _ in range(int(clamped[0])):
            self._clamped()

    def _rx_sdo(self, can_id, data, t_ns) -> None:
        """Expedited SDO server (CiA 301 7.2.4.3): one request, one answer (upload, download
        acknowledgement or abort). Segmented and block transfers are answered with an abort."""
        if len(data) != 8:
            self._malformed()
            return
        if self.state == State.STOPPED:
            return                    # CiA 301 7.3.2.2.3: no SDO in STOPPED
        ccs, size_indicated, expedited, empty, index, subindex, raw = unpack_sdo_request(data)
        if ccs == _SDO_CLIENT_ABORT:
            return                    # the client gave up a transfer: nothing is open here
        if ccs == _SDO_UPLOAD:
            result, value, size = self._sdo_read(index, subindex)
            if result == RESULT_OK:
                self._queue(self.protocol.sdo_response_id,
                            pack_sdo_upload(1, 1, 4 - size, index, subindex, value))
                return
        elif ccs == _SDO_DOWNLOAD and expedited:
            size = 4 - empty if size_indicated else None
            result = self._sdo_write(index, subindex, raw, size, t_ns)
            if result == RESULT_OK:
                self._queue(self.protocol.sdo_response_id, pack_sdo_download_ack(index, subindex))
                return
        else:
            result = RESULT_BAD_COMMAND
        self._refused(result)
        self._queue(self.protocol.sdo_response_id,
                    pack_sdo_abort(index, subindex, _ABORT_OF_RESULT[result]))

    def _refused(self, result: int) -> None:
        self.last_config_result = result
        self.rejected_config += 1
        self._events |= EVENT_CONFIG_REJECTED

    def _parameter_at(self, index: int, subindex: int):
        """(parameter, channel, result) of a configuration object's entry; channel -1 node-wide."""
        described = objects.PARAMETER_BY_INDEX.get(index)
        if described is None:
            return None, -1, RESULT_UNKNOWN
        param = PARAMETERS[described.number]
        if not param.per_channel:
            return param, -1, (RESULT_OK if subindex == 0 else RESULT_BAD_CHANNEL)
        if not 1 <= subindex <= self.n:
            return param, -1, RESULT_BAD_CHANNEL
        return param, subindex - 1, RESULT_OK

    def _sdo_read(self, index: int, subindex: int) -> tuple[int, int, int]:
        """(result, value bits, size in bytes) of an upload."""
        if self.state == State.BOOT:
            return RESULT_WRONG_STATE, 0, 0
        fixed = self._fixed_objects().get((index, subindex))
        if fixed is not None:
            return RESULT_OK, *fixed
        if index == objects.CLEAR_FAULT and subindex == 0:
            return CONFIG_RESULTS["WRITE_ONLY"], 0, 0
        if index in objects.PARAMETER_BY_INDEX and subindex == 0 and objects.PARAMETER_BY_INDEX[index].per_channel:
            return RESULT_OK, self.n, 1                     # number of entries: the channels
        param, channel, result = self._parameter_at(index, subindex)
        if result != RESULT_OK:
            return result, 0, 0
        result, value = self._config(CMD_READ, max(channel, 0), param.index, 0.0)
        return result, objects.real32_bits(value), 4

    def _fixed_objects(self) -> dict[tuple[int, int], tuple[int, int]]:
        """The communication objects that read as a number: (index, sub) -> (value, size)."""
        return {
            (objects.DEVICE_TYPE, 0): (0, 4),
            (objects.ERROR_REGISTER, 0): (self.error_register(), 1),
            (objects.STORE_PARAMETERS, 0): (1, 1), (objects.STORE_PARAMETERS, 1): (1, 4),
            (objects.RESTORE_DEFAULTS, 0): (1, 1), (objects.RESTORE_DEFAULTS, 1): (1, 4),
            (objects.COB_ID_EMCY, 0): (self.protocol.emcy_id, 4),
            (objects.PRODUCER_HEARTBEAT_TIME, 0): (self.heartbeat_ms, 2),
            (objects.IDENTITY, 0): (1, 1), (objects.IDENTITY, 1): (0, 4),
        }

    def _sdo_write(self, index: int, subindex: int, raw: int, size: int | None, t_ns: int) -> int:
        """The result of a download of ``raw`` (``size`` bytes, None: not indicated)."""
        if self.state == State.BOOT:
            return RESULT_WRONG_STATE
        fits = lambda n: size is None or size == n  # noqa: E731
        if index == objects.PRODUCER_HEARTBEAT_TIME and subindex == 0:
            if not fits(2):
                return CONFIG_RESULTS["BAD_SIZE"]
            self.heartbeat_ms = raw & 0xFFFF
            self._hb_due = t_ns + self.heartbeat_ms * 1_000_000 if self.heartbeat_ms else None
            return RESULT_OK
        if index in (objects.STORE_PARAMETERS, objects.RESTORE_DEFAULTS) and subindex == 1:
            store = index == objects.STORE_PARAMETERS
            if not fits(4):
                return CONFIG_RESULTS["BAD_SIZE"]
            if raw != (objects.SIGNATURE_SAVE if store else objects.SIGNATURE_LOAD):
                return CONFIG_RESULTS["BAD_SIGNATURE"]
            return self._config(CMD_SAVE if store else CMD_RESTORE, 0, 0, 0.0)[0]
        if index == objects.CLEAR_FAULT and subindex == 0:
            if not fits(1):
                return CONFIG_RESULTS["BAD_SIZE"]
            if raw != objects.CLEAR_FAULT_VALUE:
                return CONFIG_RESULTS["OUT_OF_RANGE"]
            self._clear_fault(t_ns)
            return RESULT_OK
        if (index, subindex) in self._fixed_objects() or (
                index in objects.PARAMETER_BY_INDEX and subindex == 0
                and objects.PARAMETER_BY_INDEX[index].per_channel):
            return CONFIG_RESULTS["READ_ONLY"]
        param, channel, result = self._parameter_at(index, subindex)
        if result != RESULT_OK:
            return result
        if not fits(4):
            return CONFIG_RESULTS["BAD_SIZE"]
        value = objects.real32_value(raw)
        return self._config(CMD_WRITE, max(channel, 0), param.index, value)[0]

    def error_register(self) -> int:
        """Object 1001h (CiA 301 7.5.2.2): generic bit and each latched fault's class bit."""
        return self._error_register(self._faults)

    def _error_register(self, faults: int) -> int:
        register = 0
        for k, bit in enumerate(_FAULT_BITS_IN_STATUS):
            if faults >> bit & 1:
                register |= objects.ERROR_REGISTER_GENERIC | _EMCY_OF_FAULT[k][1]
        return register

    def _build_emcy(self, snapshot: bool) -> bytes:
        """The EMCY of entering FAULT: the first latched fault's error code, the error register,
        every latched fault flag, the faulted channels and the temperature (at the fault)."""
        RI, r = self._RI, self._row
        if snapshot:
            faults, channels = int(RI[SNAP_FAULTS, r]), int(RI[SNAP_CHANNELS, r])
            temperature = float(self._RF[SNAP_TEMPERATURE, r])
        else:
            faults, channels, temperature = self._faults, self._faulted_channels, self.temperature_c
        mask = sum(1 << k for k, bit in enumerate(_FAULT_BITS_IN_STATUS) if faults >> bit & 1)
        first = (mask & -mask).bit_length() - 1
        code = _EMCY_OF_FAULT[first][0] if mask else objects.EMCY_GENERIC_ERROR
        return pack_emcy(code, self._error_register(faults) or objects.ERROR_REGISTER_GENERIC,
                         mask, channels, temperature)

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
        """The 1 kHz control ISR on ``inputs`` (copied into the row's ADC registers)."""
        r, n = self._row, self.n
        self._I[POT_COUNTS, r, :n] = inputs.pot_counts
        self._I[THERMAL_FLAG, r, :n] = inputs.thermal_flag
        if self.config.foot is not None:
            self._foot_counts[:] = inputs.foot_counts
        board = inputs.board_temperature_counts
        self._RI[BOARD_TEMP_COUNTS, r] = -1 if board is None else board
        self.begin_control_tick(t_ns)
        control_isr_rows(r, r + 1, t_ns, *self._args)
        self.end_control_tick(t_ns)
        return self.outputs

    def begin_control_tick(self, t_ns: int) -> None:
        """The face's part of a control ISR before the kernel: completing the boot (BOOT ->
        PRE_OPERATIONAL, the boot-up Status, the periodic schedule; FAULT if a fault is latched)."""
        if self.state != State.BOOT:
            return
        self._boot_up_heartbeat(t_ns)
        self._transition(Event.BOOT_COMPLETE, t_ns)
        self._tx_due = [t_ns] * len(self._periodic)
        status = self._periodic[self._status_index]   # boot-up Status already queued
        self._tx_due[self._status_index] = t_ns + int(round(status.cycle_ms * 1_000_000))
        self._next_tx_ns = min(self._tx_due)
        if self._faults:
            self._transition(Event.FAULT_DETECTED, t_ns)
        # and on to the sampling: the frames sent at the boot tick carry readings

    def _boot_up_heartbeat(self, t_ns: int) -> None:
        """CiA 301 7.2.8.3.2.2: the BOOT_UP heartbeat, then one every 1017h ms."""
        self._queue(self.protocol.heartbeat_id, pack_heartbeat(NMT_STATE_OF[State.BOOT]))
        self._hb_due = t_ns + self.heartbeat_ms * 1_000_000 if self.heartbeat_ms else None

    # ------------------------------------------------------------------ current ISR (10 kHz)
    @property
    def amps_per_current_count(self) -> float:
        return self._amps_per_count

    def current_isr(self, t_ns: int, inputs: Inputs) -> Outputs:
        """Current-sense sampling, cycle-by-cycle overcurrent derating, torque-mode PI loop."""
        r = self._row
        self._I[CURRENT_COUNTS, r, :self.n] = inputs.current_counts
        current_isr_rows(r, r + 1, self._F, self._I, self._RF, self._RI)
        return self.outputs

    # ------------------------------------------------------------------ transmit
    def next_tx_due_ns(self) -> int | None:
        if self._tx_queue:
            return 0
        due = min(self._tx_due) if self._tx_due else None
        if self._hb_due is not None:
            due = self._hb_due if due is None else min(due, self._hb_due)
        return due

    def poll_tx(self, t_ns: int) -> list[tuple[int, bytes]]:
        frames, self._tx_queue = self._tx_queue, []
        if self._hb_due is not None and t_ns >= self._hb_due and self.state != State.BOOT:
            period = self.heartbeat_ms * 1_000_000
            self._hb_due += period * (1 + (t_ns - self._hb_due) // period)
            frames.append((self.protocol.heartbeat_id, pack_heartbeat(NMT_STATE_OF[self.state])))
        if self._tx_due is None or self.state in (State.BOOT, State.STOPPED) or t_ns < self._next_tx_ns:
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
            theta, vel, cur = self._theta.tolist(), self._velocity.tolist(), self._current_a.tolist()
            return pack_joint_state(
                [theta[c] if c < self.n else 0.0 for c in chans],
                [vel[c] if c < self.n else 0.0 for c in chans],
                [cur[c] if c < self.n else 0.0 for c in chans])
        if kind == "JointStates":
            fd, n = self.protocol.joint_states_fd, self.n
            theta, vel, cur = self._theta.tolist(), self._velocity.tolist(), self._current_a.tolist()
            return fd.pack(*[v for c in fd.channels
                             for v in ((theta[c], vel[c], cur[c]) if c < n else (0.0, 0.0, 0.0))])
        if kind == "Corners":
            return pack_corners(self.foot_forces_n())
        if kind == "Wrench":
            return pack_wrench(*self.foot_wrench())
        if kind == "Status":
            return self._build_status()
        return pack_counters(self.malformed_frames, self.clamped_setpoints, self.rejected_config,
                             self.watchdog_trips, self.last_config_result, self.bus_off_events)

    def _build_status(self, snapshot: bool = False) -> bytes:
        """The Status frame now; ``snapshot``: with the values a kernel kept at its fault."""
        RI, r = self._RI, self._row
        if snapshot:
            flags = self._flags(int(RI[SNAP_FAULTS, r]), int(RI[SNAP_LIVE, r]))
            temperature, channels = float(self._RF[SNAP_TEMPERATURE, r]), int(RI[SNAP_CHANNELS, r])
        else:
            flags, temperature, channels = self.status_flags(), self.temperature_c, self._faulted_channels
        data = pack_status(int(self.state), self._heartbeat, flags, temperature,
                           self.tec, self.rec, channels)
        self._heartbeat = (self._heartbeat + 1) & 0x0F
        self._events = 0
        return data

    def foot_forces_n(self) -> list[float]:
        """Calibrated corner forces (N) from the last sampled counts: F = M @ counts + offset
        (computed by the control ISR, ``core.foot_rows``)."""
        if self.config.foot is None:
            return [0.0, 0.0, 0.0, 0.0]
        return self.arrays.FOOT[self._row, FOOT_FORCES].tolist()

    def foot_wrench(self) -> tuple[float, float, float]:
        """(Fz, Mx, My): Fz = sum F, Mx = sum y F, My = -sum x F about the foot centre."""
        if self.config.foot is None:
            return 0.0, 0.0, 0.0
        fz, mx, my, _ = self.arrays.FOOT[self._row, FOOT_WRENCH].tolist()
        return fz, mx, my

    # ------------------------------------------------------------------ inspection
    def joint_angles_deg(self) -> list[float]:
        return self._theta.tolist()

    def joint_velocities_deg_s(self) -> list[float]:
        return self._velocity.tolist()

    def motor_currents_a(self) -> list[float]:
        return self._current_a.tolist()

    def duty_pct(self) -> list[float]:
        """Signed duty that reached the bridge (after derating); 0 when braked."""
        return self._applied_duty.tolist()
