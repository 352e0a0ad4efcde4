"""The firmware's numeric core: its state as fixed arrays with a leading row axis, its ISRs as
compiled kernels over them.

A row is one MCU (one robot's MCU in a batch of robots; one of a robot's MCUs on the timed bus).
As on a real MCU the state is a set of fixed structs, here five arrays (``FirmwareArrays``):

    F  float64 (F_ROWS, rows, channels)   per-channel reals: tunables, theta, velocity, integrals ...
    I  int64   (I_ROWS, rows, channels)   per-channel integers: ADC registers, PWM/DIR/BRAKE, counters
    RF float64 (RF_ROWS, rows)            per-row reals: periods, filter constant, temperature ...
    RI int64   (RI_ROWS, rows)            per-row integers: state, faults, watchdog, pair modes ...
    KX, KY float64 (rows, channels, points)  torque-per-amp tables (q in deg, Nm per A)
    FOOT float64 (rows, FOOT_ROWS, 4)      the foot's load cells: calibration, counts, forces, wrench

Kernels run rows ``r0 .. r1 - 1`` (the timed-bus firmware runs its one row, a batch all of them):

- ``control_isr_rows``: the 1 kHz control ISR: sampling (pots -> theta, filtered velocity), the
  rail and stuck pot faults, the thermal flag's derate and fault, the overcurrent leaky bucket,
  the board temperature, the watchdog deadline, the control law (OFF / DUTY / POSITION / TORQUE)
  and the PWM write;
- ``current_isr_rows``: the 10 kHz current ISR: current sense, cycle-by-cycle overcurrent derate,
  the torque-mode PI loop;
- ``brake_rows`` and ``raise_fault``: the braked safe state and a latched fault, for the face;
- ``apply_reports``: the reported transitions made from the table, for a batch without faces.

The kernels never change ``RI[STATE]``: the state machine is data (mcu_emulator.state_machine).
A fault that the transition table turns into a state change is reported in ``RI[REPORT]`` (bit
``1 << Event.FAULT_DETECTED``) with the Status values of that moment (``RI[SNAP_*]``,
``RF[SNAP_TEMPERATURE]``); the kernel goes on as the new state (braked, no control law) and the
face (``mcu_emulator.firmware.Firmware``) makes the transition from the table before the
current ISR runs (a batch without faces: ``apply_reports``). The kernels'
uncompiled ``.py_func`` is the reference they are tested against.
"""
from __future__ import annotations

import numba
import numpy as np

from mcu_emulator.config import CHANNEL_FIELDS, PWM_MAX_COUNTS, interp_clamped
from mcu_emulator.protocol import MODES, SETPOINT_RANGE, SETPOINT_SCALE, STATUS_FLAGS
from mcu_emulator.state_machine import TRANSITIONS, Event, State

# Status flag bits from the DBC (bit i = the Status frame's i-th flag signal, mcu_emulator.protocol)
# and the Setpoint modes; plain ints, so the kernels compile them in as constants.
_BIT = {name: 1 << i for i, name in enumerate(STATUS_FLAGS)}
FAULT_WATCHDOG, FAULT_ESTOP, FAULT_OVERCURRENT, FAULT_THERMAL, FAULT_POT_RAIL, FAULT_POT_STUCK = (
    _BIT[n] for n in ("Fault_Watchdog", "Fault_EStop", "Fault_Overcurrent", "Fault_Thermal", "Fault_PotRail",
                      "Fault_PotStuck"))
WARN_DERATING, WARN_THERMAL_FLAG, WARN_SOFT_LIMIT, WARN_CAN_ERROR_PASSIVE, WARN_EEPROM_ERROR = (
    _BIT[n] for n in ("Warn_Derating", "Warn_ThermalFlag", "Warn_SoftLimit", "Warn_CanErrorPassive",
                      "Warn_EepromError"))
EVENT_CLAMPED, EVENT_MALFORMED, EVENT_CONFIG_REJECTED, EVENT_TX_OVERFLOW, EVENT_BUS_OFF = (
    _BIT[n] for n in ("Event_SetpointClamped", "Event_MalformedFrame", "Event_ConfigRejected",
                      "Event_TxOverflow", "Event_BusOff"))

MODE_OFF, MODE_DUTY, MODE_POSITION, MODE_TORQUE = (MODES[k] for k in ("OFF", "DUTY", "POSITION", "TORQUE"))
MAX_PAIRS = 8
OC_RECOVERY_PERIODS = 2   # control periods without overcurrent before the derating is lifted
PWM_PER_PCT = PWM_MAX_COUNTS / 100.0
# the Setpoint's raw -> value factor and symmetric span per Mode (DBC), indexed by the mode
_SCALE_BY_MODE = np.array([SETPOINT_SCALE.get(m, 0.0) for m in range(max(MODES.values()) + 1)])
_SPAN_BY_MODE = np.array([SETPOINT_RANGE.get(m, 0.0) for m in range(max(MODES.values()) + 1)])

# F rows: the tunables first, in CHANNEL_FIELDS order (EEPROM and CAN parameter fields)
(T_POSITION_KP, T_POSITION_KI, T_POSITION_KD, T_INTEGRAL_LIMIT, T_DUTY_LIMIT, T_POSITION_MIN,
 T_POSITION_MAX, T_CURRENT_LIMIT, T_CURRENT_KP, T_CURRENT_KI, T_TORQUE_LIMIT, T_POT_ZERO,
 T_POT_DPC, T_BACK_DRIVE_RATIO, T_FRICTION_VELOCITY) = range(15)
TUNABLE_ROW = {f: i for i, f in enumerate(CHANNEL_FIELDS)}
(THETA, VELOCITY, CURRENT_A, INTEGRAL, CURRENT_INTEGRAL, CURRENT_TARGET, DUTY, APPLIED, OC_SCALE,
 SETPOINT, MIX_WA, MIX_WB, SPLIT_KA, SPLIT_KB) = range(15, 29)
F_ROWS = 29
# I rows
(POT_COUNTS, CURRENT_COUNTS, THERMAL_FLAG, PWM, DIR, BRAKE, OC_SEEN, OC_COUNT, OC_HOLD,
 THERMAL_COUNT, RAIL_COUNT, STUCK_COUNT, LAST_POT, MIX_A, MIX_B, SPLIT_A, SPLIT_B, KT_POINTS) = range(18)
I_ROWS = 18
# RF rows
(DT_S, DT_CURRENT_S, VEL_ALPHA, AMPS_PER_COUNT, STUCK_DUTY_PCT, THERMAL_DERATE, OC_DERATE,
 TEMPERATURE_C, ADC_REFERENCE_V, TEMP_V_AT_0C, TEMP_V_PER_C, SNAP_TEMPERATURE) = range(12)
RF_ROWS = 12
# RI rows; MODE0 .. MODE0 + 7: the mode of joint pair j (channels 2j, 2j + 1)
(STATE, N_CHANNELS, FAULTS, FAULTED_CHANNELS, HAVE_SAMPLE, LIVE, LAST_FEED_NS, WATCHDOG_NS,
 RAIL_TICKS, STUCK_TICKS, OC_TICKS, THERMAL_TICKS, RAIL_LO, BOARD_TEMP_COUNTS, REPORT, SNAP_FAULTS,
 SNAP_CHANNELS, SNAP_LIVE, WATCHDOG_TRIPS, WRITTEN, HAS_FOOT, MODE0) = range(22)
RI_ROWS = MODE0 + MAX_PAIRS
# FOOT rows (4 corners each, counter-clockwise from front-left): F = M @ counts + offset, the
# wrench (Fz, Mx, My) about the foot centre in the first three entries of FOOT_WRENCH
FOOT_M0, FOOT_OFFSET, FOOT_X, FOOT_Y, FOOT_COUNTS, FOOT_FORCES, FOOT_WRENCH = 0, 4, 5, 6, 7, 8, 9
FOOT_ROWS = 10

assert tuple(TUNABLE_ROW) == CHANNEL_FIELDS and TUNABLE_ROW["friction_velocity_deg_s"] == T_FRICTION_VELOCITY

ST_OPERATIONAL = int(State.OPERATIONAL)
EV_FAULT_DETECTED = int(Event.FAULT_DETECTED)
REPORT_FAULT_DETECTED = 1 << EV_FAULT_DETECTED


def transition_table() -> np.ndarray:
    """``state_machine.TRANSITIONS`` as an int array [state, event] -> next state (the kernels'
    copy of the table's data, not of its logic: unchanged where the table has no entry)."""
    table = np.empty((len(State), len(Event)), np.int64)
    for s in State:
        for e in Event:
            table[s, e] = TRANSITIONS.get((s, e), s)
    return table


FSM = transition_table()


class FirmwareArrays:
    """The state of ``rows`` MCUs of up to ``channels`` channels each (see the module doc)."""

    def __init__(self, rows: int, channels: int, table_points: int = 1) -> None:
        self.rows, self.channels = rows, channels
        self.F = np.zeros((F_ROWS, rows, channels))
        self.I = np.zeros((I_ROWS, rows, channels), np.int64)
        self.RF = np.zeros((RF_ROWS, rows))
        self.RI = np.zeros((RI_ROWS, rows), np.int64)
        self.KX = np.zeros((rows, channels, table_points))
        self.KY = np.ones((rows, channels, table_points))
        self.FOOT = np.zeros((rows, FOOT_ROWS, 4))
        self.FSM = FSM.copy()

    def kernel_args(self) -> tuple:
        """(F, I, RF, RI, KX, KY, FOOT, FSM): the arrays the ISR kernels take after their rows."""
        return self.F, self.I, self.RF, self.RI, self.KX, self.KY, self.FOOT, self.FSM


# ----------------------------------------------------------------------------- the laws
# PID with conditional-integration anti-windup and an output clamp (mcu_emulator.pid documents it).
@numba.njit(cache=True)
def pid_step(error: float, measured_rate: float, integral: float, kp: float, ki: float,
             kd: float, dt_s: float, integral_limit: float, output_limit: float) -> tuple[float, float]:
    """One step. Returns ``(output, integral)``.

    output = kp*e + I - kd*d(measurement)/dt (derivative on the measurement: no kick on a
    setpoint step). Anti-windup: the integral only grows while the unclamped output is inside
    the limit or the error drives it back (conditional integration, Astrom & Hagglund, "PID
    Controllers", 1995, sec. 3.5); then the integral is clamped to +/- integral_limit and the
    output to +/- output_limit.
    """
    proportional = kp * error
    derivative = kd * measured_rate
    candidate = integral + ki * error * dt_s
    if candidate > integral_limit:
        candidate = integral_limit
    elif candidate < -integral_limit:
        candidate = -integral_limit
    unclamped = proportional + candidate - derivative
    if (unclamped > output_limit and error > 0.0) or (unclamped < -output_limit and error < 0.0):
        candidate = integral if abs(integral) <= integral_limit else (
            integral_limit if integral > 0 else -integral_limit)
        unclamped = proportional + candidate - derivative
    if unclamped > output_limit:
        unclamped = output_limit
    elif unclamped < -output_limit:
        unclamped = -output_limit
    return unclamped, candidate


@numba.njit(cache=True)
def pi_step(error: float, integral: float, kp: float, ki: float, dt_s: float,
            output_limit: float) -> tuple[float, float]:
    """The current loop's PI: ``pid_step`` without derivative, integral bounded by the output limit."""
    return pid_step(error, 0.0, integral, kp, ki, 0.0, dt_s, output_limit, output_limit)


# ----------------------------------------------------------------------------- the kernels
@numba.njit(cache=True)
def _brake_row(r, F, I, RI):
    RI[WRITTEN, r] += 1
    for c in range(RI[N_CHANNELS, r]):
        I[PWM, r, c] = PWM_MAX_COUNTS
        I[DIR, r, c] = 1
        I[BRAKE, r, c] = 1
        F[APPLIED, r, c] = 0.0


@numba.njit(cache=True)
def brake_rows(r0, r1, F, I, RI):
    """The braked safe state on every channel (LMD18200: BRAKE high with PWM high)."""
    for r in range(r0, r1):
        _brake_row(r, F, I, RI)


@numba.njit(cache=True)
def _fault(r, bit, channel, state, F, I, RF, RI, FSM):
    """Latch fault ``bit`` (on ``channel``, -1 for the node) in row r, now in ``state``; returns
    the state the rest of the ISR runs in. A state change is reported, not made (module doc)."""
    if bit == FAULT_WATCHDOG and not RI[FAULTS, r] & FAULT_WATCHDOG:
        RI[WATCHDOG_TRIPS, r] += 1
    RI[FAULTS, r] |= bit
    if channel >= 0:
        RI[FAULTED_CHANNELS, r] |= 1 << channel
    new = FSM[state, EV_FAULT_DETECTED]     # the table says which states a fault leaves
    if new != state:
        RI[REPORT, r] |= REPORT_FAULT_DETECTED
        RI[SNAP_FAULTS, r] = RI[FAULTS, r]
        RI[SNAP_CHANNELS, r] = RI[FAULTED_CHANNELS, r]
        RI[SNAP_LIVE, r] = RI[LIVE, r]
        RF[SNAP_TEMPERATURE, r] = RF[TEMPERATURE_C, r]
        if new != ST_OPERATIONAL:
            _brake_row(r, F, I, RI)
        return new
    return state


@numba.njit(cache=True)
def raise_fault(r, bit, channel, F, I, RF, RI, KX, KY, FOOT, FSM):
    """A fault from outside the ISRs (the E-stop frame) on row r; see ``_fault``."""
    _fault(r, bit, channel, RI[STATE, r], F, I, RF, RI, FSM)


@numba.njit(cache=True)
def _write_outputs(r, F, I, RI):
    """Sign-magnitude PWM: |duty x derate| in 10-bit counts on PWM, its sign on DIR, BRAKE low;
    a pair in OFF mode braked."""
    RI[WRITTEN, r] += 1
    for c in range(RI[N_CHANNELS, r]):
        if RI[MODE0 + (c >> 1), r] == MODE_OFF:     # OFF: the braked safe state
            I[PWM, r, c] = PWM_MAX_COUNTS
            I[DIR, r, c] = 1
            I[BRAKE, r, c] = 1
            F[APPLIED, r, c] = 0.0
            continue
        _write_channel(r, c, F[DUTY, r, c] * F[OC_SCALE, r, c], F, I)


@numba.njit(cache=True, inline="always")
def _write_channel(r, c, d, F, I):
    F[APPLIED, r, c] = d
    if d >= 0.0:
        I[PWM, r, c] = int(d * PWM_PER_PCT + 0.5)
        I[DIR, r, c] = 1
    else:
        I[PWM, r, c] = int(-d * PWM_PER_PCT + 0.5)
        I[DIR, r, c] = 0
    I[BRAKE, r, c] = 0


@numba.njit(cache=True, inline="always")
def _limited_torque(r, c, F):
    """Joint torque setpoint of slot c with the soft limits applied (no push outward)."""
    tau = F[SETPOINT, r, c]
    if (tau > 0 and F[THETA, r, c] >= F[T_POSITION_MAX, r, c]) or (
            tau < 0 and F[THETA, r, c] <= F[T_POSITION_MIN, r, c]):
        return 0.0
    return tau


@numba.njit(cache=True, inline="always")
def _past_limit(r, j, duty, F):
    return (duty > 0 and F[THETA, r, j] >= F[T_POSITION_MAX, r, j]) or (
        duty < 0 and F[THETA, r, j] <= F[T_POSITION_MIN, r, j])


@numba.njit(cache=True)
def _control_law(r, F, I, RF, RI, KX, KY):
    """POSITION: PID per actuator on its coordinate q = wa theta[ca] + wb theta[cb]; DUTY: the
    setpoint, stopped at a soft limit; TORQUE: joint torques -> generalised torque (the
    differential split) -> motor amps through the torque-per-amp table at the present q, less
    when back-driven, clamped to the current limit (the current ISR's target); OFF: 0."""
    dt = RF[DT_S, r]
    thermal_derate = RF[THERMAL_DERATE, r]
    for c in range(RI[N_CHANNELS, r]):
        mode = RI[MODE0 + (c >> 1), r]
        ca, cb = I[MIX_A, r, c], I[MIX_B, r, c]
        wa, wb = F[MIX_WA, r, c], F[MIX_WB, r, c]
        limit = F[T_DUTY_LIMIT, r, c]
        if I[THERMAL_COUNT, r, c]:
            limit *= thermal_derate
        if mode == MODE_POSITION:
            duty, F[INTEGRAL, r, c] = pid_step(
                wa * (F[SETPOINT, r, ca] - F[THETA, r, ca]) + wb * (F[SETPOINT, r, cb] - F[THETA, r, cb]),
                wa * F[VELOCITY, r, ca] + wb * F[VELOCITY, r, cb], F[INTEGRAL, r, c],
                F[T_POSITION_KP, r, c], F[T_POSITION_KI, r, c], F[T_POSITION_KD, r, c], dt,
                F[T_INTEGRAL_LIMIT, r, c], limit)
        elif mode == MODE_DUTY:
            duty = F[SETPOINT, r, c]
            duty = limit if duty > limit else -limit if duty < -limit else duty
            if _past_limit(r, ca, duty, F) or _past_limit(r, cb, duty, F):
                duty = 0.0
        elif mode == MODE_TORQUE:
            sa, sb = I[SPLIT_A, r, c], I[SPLIT_B, r, c]
            torque = F[SPLIT_KA, r, c] * _limited_torque(r, sa, F) + F[SPLIT_KB, r, c] * _limited_torque(r, sb, F)
            amps = torque / interp_clamped(KX[r, c], KY[r, c], I[KT_POINTS, r, c],
                                           wa * F[THETA, r, ca] + wb * F[THETA, r, cb])
            ratio = F[T_BACK_DRIVE_RATIO, r, c]
            if ratio != 1.0:   # back-driven: the screw's friction helps, ask the motor for less
                v = wa * F[VELOCITY, r, ca] + wb * F[VELOCITY, r, cb]
                s = (-v if torque > 0.0 else v) / F[T_FRICTION_VELOCITY, r, c]
                if s > 0.0:
                    amps *= 1.0 - (1.0 if s > 1.0 else s) * (1.0 - ratio)
            cl = F[T_CURRENT_LIMIT, r, c]
            F[CURRENT_TARGET, r, c] = cl if amps > cl else -cl if amps < -cl else amps
            duty = F[DUTY, r, c]  # the current ISR owns the duty in torque mode
            duty = limit if duty > limit else -limit if duty < -limit else duty
        else:
            duty = 0.0
        F[DUTY, r, c] = duty


@numba.njit(cache=True)
def foot_rows(r0, r1, RI, FOOT):
    """The foot's corner forces from its load-cell counts, F = M @ counts + offset, and the
    wrench Fz = sum F, Mx = sum y F, My = -sum x F about the foot centre (rows with a foot)."""
    for r in range(r0, r1):
        if not RI[HAS_FOOT, r]:
            continue
        fz = mx = my = 0.0
        for c in range(4):
            f = 0.0
            for j in range(4):
                f += FOOT[r, FOOT_M0 + c, j] * FOOT[r, FOOT_COUNTS, j]
            f += FOOT[r, FOOT_OFFSET, c]
            FOOT[r, FOOT_FORCES, c] = f
            fz += f
            mx += FOOT[r, FOOT_Y, c] * f
            my += FOOT[r, FOOT_X, c] * f
        FOOT[r, FOOT_WRENCH, 0] = fz
        FOOT[r, FOOT_WRENCH, 1] = mx
        FOOT[r, FOOT_WRENCH, 2] = -my


@numba.njit(cache=True)
def _control_isr_row(r, t_ns, F, I, RF, RI, KX, KY, FOOT, FSM):
    state = RI[STATE, r]
    dt = RF[DT_S, r]
    alpha = RF[VEL_ALPHA, r]
    rail_lo = RI[RAIL_LO, r]
    rail_hi = (1 << 12) - 1 - rail_lo
    stuck_duty = RF[STUCK_DUTY_PCT, r]
    first = RI[HAVE_SAMPLE, r] == 0
    soft_limit = thermal_any = derating = False
    for c in range(RI[N_CHANNELS, r]):
        counts = I[POT_COUNTS, r, c]
        angle = (counts - F[T_POT_ZERO, r, c]) * F[T_POT_DPC, r, c]
        if first:
            F[VELOCITY, r, c] = 0.0
        else:
            F[VELOCITY, r, c] = F[VELOCITY, r, c] + alpha * ((angle - F[THETA, r, c]) / dt - F[VELOCITY, r, c])
        F[THETA, r, c] = angle
        if angle < F[T_POSITION_MIN, r, c] or angle > F[T_POSITION_MAX, r, c]:
            soft_limit = True
        # sensor faults: a rail reading, or a frozen reading while the drive pushes hard
        if counts <= rail_lo or counts >= rail_hi:
            I[RAIL_COUNT, r, c] += 1
            if I[RAIL_COUNT, r, c] >= RI[RAIL_TICKS, r]:
                state = _fault(r, FAULT_POT_RAIL, c, state, F, I, RF, RI, FSM)
        elif I[RAIL_COUNT, r, c]:
            I[RAIL_COUNT, r, c] = 0
        applied = F[APPLIED, r, c]
        if counts == I[LAST_POT, r, c] and (applied >= stuck_duty or applied <= -stuck_duty):
            I[STUCK_COUNT, r, c] += 1
            if I[STUCK_COUNT, r, c] >= RI[STUCK_TICKS, r]:
                state = _fault(r, FAULT_POT_STUCK, c, state, F, I, RF, RI, FSM)
        elif I[STUCK_COUNT, r, c]:
            I[STUCK_COUNT, r, c] = 0
        I[LAST_POT, r, c] = counts
        # thermal flag: derate at once, fault if it persists
        if I[THERMAL_FLAG, r, c]:
            thermal_any = derating = True
            I[THERMAL_COUNT, r, c] += 1
            if I[THERMAL_COUNT, r, c] >= RI[THERMAL_TICKS, r]:
                state = _fault(r, FAULT_THERMAL, c, state, F, I, RF, RI, FSM)
        elif I[THERMAL_COUNT, r, c]:
            I[THERMAL_COUNT, r, c] = 0
        # overcurrent seen by the current ISR during the last period: derate, then fault.
        # A leaky bucket of overcurrent demand: +2 for a period with overcurrent, +1 for a
        # period spent derated (the drive wanted more than it got), -1 for a clean period
        # at full duty. The duty stays derated for OC_RECOVERY_PERIODS clean periods. So a
        # stalled motor that the derating alone keeps below the limit (trip, derate, retry,
        # trip, ...) still ends in a fault, and a short spike drains away.
        if I[OC_SEEN, r, c]:
            I[OC_SEEN, r, c] = 0
            derating = True
            I[OC_COUNT, r, c] += 2
            I[OC_HOLD, r, c] = OC_RECOVERY_PERIODS
        elif I[OC_HOLD, r, c]:
            I[OC_HOLD, r, c] -= 1
            I[OC_COUNT, r, c] += 1
            if I[OC_HOLD, r, c]:
                derating = True
            else:
                F[OC_SCALE, r, c] = 1.0
        elif I[OC_COUNT, r, c]:
            I[OC_COUNT, r, c] -= 1
        if I[OC_COUNT, r, c] >= 2 * RI[OC_TICKS, r]:
            state = _fault(r, FAULT_OVERCURRENT, c, state, F, I, RF, RI, FSM)
    RI[HAVE_SAMPLE, r] = 1
    foot_rows(r, r + 1, RI, FOOT)
    RI[LIVE, r] = ((WARN_SOFT_LIMIT if soft_limit else 0) | (WARN_THERMAL_FLAG if thermal_any else 0)
                   | (WARN_DERATING if derating else 0))
    board = RI[BOARD_TEMP_COUNTS, r]
    if board >= 0:
        volts = board * RF[ADC_REFERENCE_V, r] / 4096.0
        RF[TEMPERATURE_C, r] = (volts - RF[TEMP_V_AT_0C, r]) / RF[TEMP_V_PER_C, r]
    if state == ST_OPERATIONAL and t_ns - RI[LAST_FEED_NS, r] >= RI[WATCHDOG_NS, r]:
        state = _fault(r, FAULT_WATCHDOG, -1, state, F, I, RF, RI, FSM)
    if state != ST_OPERATIONAL:
        return
    _control_law(r, F, I, RF, RI, KX, KY)
    _write_outputs(r, F, I, RI)


@numba.njit(cache=True)
def control_isr_rows(r0, r1, t_ns, F, I, RF, RI, KX, KY, FOOT, FSM):
    """The control ISR of rows r0 .. r1 - 1 (not in BOOT: the face completes the boot) on their
    ADC registers ``I[POT_COUNTS]``, ``I[THERMAL_FLAG]``, ``RI[BOARD_TEMP_COUNTS]`` (-1: none),
    ``FOOT[:, FOOT_COUNTS]``.
    Returns the number of rows with a report (``RI[REPORT]``) for the face."""
    reports = 0
    for r in range(r0, r1):
        _control_isr_row(r, t_ns, F, I, RF, RI, KX, KY, FOOT, FSM)
        if RI[REPORT, r]:
            reports += 1
    return reports


@numba.njit(cache=True)
def apply_reports(r0, r1, RI, FSM):
    """The reported transitions of rows r0 .. r1 - 1 made from the table, for a batch without a
    face per row (the face makes them itself, with their Status frame: ``Firmware``).
    Returns the number of rows that changed state."""
    changed = 0
    for r in range(r0, r1):
        if RI[REPORT, r] & REPORT_FAULT_DETECTED:
            new = FSM[RI[STATE, r], EV_FAULT_DETECTED]
            if new != RI[STATE, r]:
                RI[STATE, r] = new
                changed += 1
        RI[REPORT, r] = 0
    return changed


@numba.njit(cache=True)
def setpoint_rows(r0, r1, pair, mode, raw, t_ns, F, RI, clamped):
    """The Setpoint frame handler's numerics for joint pair ``pair`` of rows r0 .. r1 - 1: raw
    values ``raw[r - r0, j]`` (joint j of the pair) in ``mode`` (the face has checked the frame's
    length and mode). A row not OPERATIONAL ignores it; else it feeds the watchdog, a new mode
    clears the pair's integrals, setpoints and duties, and each value is scaled (the DBC's factor
    for the mode) and clamped to the channel's limits (POSITION: the soft limits; DUTY: the duty
    limit; TORQUE: the torque limit; never beyond the DBC's span), ``clamped[r - r0]`` counting
    the values clamped."""
    scale, span = _SCALE_BY_MODE[mode], _SPAN_BY_MODE[mode]
    for r in range(r0, r1):
        if RI[STATE, r] != ST_OPERATIONAL:
            continue
        RI[LAST_FEED_NS, r] = t_ns
        n = RI[N_CHANNELS, r]
        if mode != RI[MODE0 + pair, r]:
            RI[MODE0 + pair, r] = mode
            for c in range(2 * pair, min(2 * pair + 2, n)):
                F[INTEGRAL, r, c] = 0.0
                F[CURRENT_INTEGRAL, r, c] = 0.0
                F[SETPOINT, r, c] = 0.0
                F[DUTY, r, c] = 0.0
        if mode == MODE_OFF:
            continue
        for j in range(raw.shape[1]):
            c = 2 * pair + j
            if c >= n:
                continue
            value = raw[r - r0, j] * scale
            if mode == MODE_POSITION:
                lo, hi = max(-span, F[T_POSITION_MIN, r, c]), min(span, F[T_POSITION_MAX, r, c])
            elif mode == MODE_DUTY:
                hi = min(span, F[T_DUTY_LIMIT, r, c])
                lo = -hi
            else:
                hi = min(span, F[T_TORQUE_LIMIT, r, c])
                lo = -hi
            if value < lo:
                value = lo
                clamped[r - r0] += 1
            elif value > hi:
                value = hi
                clamped[r - r0] += 1
            F[SETPOINT, r, c] = value


@numba.njit(cache=True)
def _current_isr_row(r, F, I, RF, RI):
    apc, derate = RF[AMPS_PER_COUNT, r], RF[OC_DERATE, r]
    n = RI[N_CHANNELS, r]
    changed = False
    for c in range(n):
        amps = I[CURRENT_COUNTS, r, c] * apc
        F[CURRENT_A, r, c] = amps if I[DIR, r, c] else -amps
        if amps > F[T_CURRENT_LIMIT, r, c]:
            I[OC_SEEN, r, c] = 1
            if F[OC_SCALE, r, c] != derate:
                F[OC_SCALE, r, c] = derate
                changed = True
    if RI[STATE, r] != ST_OPERATIONAL:
        return
    torque_loop = False
    for c in range(n):
        if RI[MODE0 + (c >> 1), r] == MODE_TORQUE:
            if not torque_loop:
                torque_loop = True
                RI[WRITTEN, r] += 1
            _current_loop_channel(r, c, F, I, RF)
    if changed:
        _write_outputs(r, F, I, RI)


@numba.njit(cache=True, inline="always")
def _current_loop_channel(r, c, F, I, RF):
    """Torque mode: the PI (``pid.pi_step``) on the sensed current, duty limit derated while the
    thermal flag is up, straight to the PWM registers."""
    limit = F[T_DUTY_LIMIT, r, c]
    if I[THERMAL_COUNT, r, c] > 0:
        limit *= RF[THERMAL_DERATE, r]
    u, F[CURRENT_INTEGRAL, r, c] = pi_step(F[CURRENT_TARGET, r, c] - F[CURRENT_A, r, c],
                                            F[CURRENT_INTEGRAL, r, c], F[T_CURRENT_KP, r, c],
                                            F[T_CURRENT_KI, r, c], RF[DT_CURRENT_S, r], limit)
    F[DUTY, r, c] = u
    _write_channel(r, c, u * F[OC_SCALE, r, c], F, I)


@numba.njit(cache=True)
def current_isr_rows(r0, r1, F, I, RF, RI):
    """The current ISR of rows r0 .. r1 - 1 on their current-sense registers ``I[CURRENT_COUNTS]``
    (12-bit codes, signed by the DIR output): cycle-by-cycle overcurrent derate in every state,
    the torque-mode PI loop and the PWM write when OPERATIONAL."""
    for r in range(r0, r1):
        _current_isr_row(r, F, I, RF, RI)
