"""Firmware configuration: fixed build-time data (``FirmwareConfig``) and the tunable parameters
that live in EEPROM and can be read/written over CAN (``PARAMETERS``, ``ChannelTunables``).

Units are in the names. Joint angles in degrees; an actuator's "coordinate" q is in degrees too:
for a single joint q = theta; for a differential pair (pitch p, roll r) with lever a and roll
offset b (x1 = a*theta_p + b*theta_r, x2 = a*theta_p - b*theta_r; docs/biped_model.md) the firmware
works in pitch-equivalent degrees q1 = theta_p + k*theta_r, q2 = theta_p - k*theta_r, k = b/a.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numba
import numpy as np

from dbc.objects import PARAMETER_BY_NAME
from mcu_emulator.protocol import CONFIG_RESULTS

ADC_CHANNEL_BITS = 12
PWM_MAX_COUNTS = 1023  # 10-bit PWM (PIC18-class CCP at 19.53 kHz = 20 MHz / 1024; Microchip PIC18 data sheets, CCP PWM mode)
LMD18200_SENSE_A_PER_A = 377e-6  # LMD18200 datasheet (TI SNVS091): 377 uA/A typical, sourcing switches only


@dataclass(frozen=True)
class ChannelTunables:
    """Per-channel parameters (EEPROM, CAN-configurable). Position gains act on q in degrees."""
    # Position gains: a starting point for a ~100-200 deg/s lead-screw joint (see the toy-plant
    # test); a robot file tunes them for its actuators.
    position_kp: float = 20.0         # % duty per deg
    position_ki: float = 10.0         # % duty per (deg s)
    position_kd: float = 0.4          # % duty per (deg/s)
    integral_limit_pct: float = 40.0
    duty_limit_pct: float = 95.0
    position_min_deg: float = -60.0   # soft joint limits (joint angle of this slot)
    position_max_deg: float = 60.0
    current_limit_a: float = 6.0      # LMD18200: 3 A continuous, 6 A peak
    current_kp: float = 8.0           # % duty per A
    current_ki: float = 4000.0        # % duty per (A s)
    torque_limit_nm: float = 20.0     # joint torque setpoint limit
    pot_zero_counts: float = 2048.0   # pot reading at theta = 0
    pot_deg_per_count: float = 340.0 / 4096.0  # 340 deg electrical travel, ratiometric 12-bit ADC
    # Torque mode on a screw that the load can back-drive: when the joint moves against the torque
    # (back-driven) the thread friction adds to the motor, so the joint gets 1 / (eta_f eta_b)
    # times the driving torque per amp. ratio = eta_f eta_b scales the current down when
    # back-driven (1 = no compensation), blended in over +-friction_velocity_deg_s.
    back_drive_torque_ratio: float = 1.0
    friction_velocity_deg_s: float = 5.0


# Safety parameters (``Parameter.safety``): a write that could make the drive less safe is
# accepted only in PRE-OPERATIONAL, never while the bridges may be driven (or in FAULT).
SAFETY_NONE = ""                 # tunable at any time (gains, calibration)
SAFETY_ANY_WRITE = "any"         # every write (watchdog, current and torque limits)
SAFETY_LOWER_WIDENS = "lower"    # a lower value widens the range (soft minimum)
SAFETY_HIGHER_WIDENS = "higher"  # a higher value widens the range (soft maximum)


@dataclass(frozen=True)
class Parameter:
    index: int
    name: str
    field: str          # ChannelTunables field, or "watchdog_ms" for the node-wide one
    minimum: float
    maximum: float
    per_channel: bool = True
    safety: str = SAFETY_NONE

    def needs_pre_operational(self, value: float, present: float) -> bool:
        """True when writing ``value`` over ``present`` is a safety write (PRE-OPERATIONAL only):
        any write of a safety limit, or a soft limit moved outward; narrowing is always allowed."""
        if self.safety == SAFETY_ANY_WRITE:
            return True
        if self.safety == SAFETY_LOWER_WIDENS:
            return not value >= present
        if self.safety == SAFETY_HIGHER_WIDENS:
            return not value <= present
        return False


def _parameter(name: str, field_name: str, safety: str = SAFETY_NONE) -> Parameter:
    """The object dictionary's parameter ``name`` (dbc.objects: object 2000h + index, range,
    per channel or node-wide) and the field and safety class the firmware gives it."""
    p = PARAMETER_BY_NAME[name]
    return Parameter(p.number, name, field_name, p.minimum, p.maximum, p.per_channel, safety)


PARAMETERS: dict[int, Parameter] = {p.index: p for p in (
    _parameter("POSITION_KP", "position_kp"),
    _parameter("POSITION_KI", "position_ki"),
    _parameter("POSITION_KD", "position_kd"),
    _parameter("INTEGRAL_LIMIT_PCT", "integral_limit_pct"),
    _parameter("DUTY_LIMIT_PCT", "duty_limit_pct"),
    _parameter("POSITION_MIN_DEG", "position_min_deg", SAFETY_LOWER_WIDENS),
    _parameter("POSITION_MAX_DEG", "position_max_deg", SAFETY_HIGHER_WIDENS),
    _parameter("CURRENT_LIMIT_A", "current_limit_a", SAFETY_ANY_WRITE),
    _parameter("CURRENT_KP", "current_kp"),
    _parameter("CURRENT_KI", "current_ki"),
    _parameter("TORQUE_LIMIT_NM", "torque_limit_nm", SAFETY_ANY_WRITE),
    _parameter("POT_ZERO_COUNTS", "pot_zero_counts"),
    _parameter("POT_DEG_PER_COUNT", "pot_deg_per_count"),
    _parameter("BACK_DRIVE_TORQUE_RATIO", "back_drive_torque_ratio"),
    _parameter("FRICTION_VELOCITY_DEG_S", "friction_velocity_deg_s"),
    _parameter("WATCHDOG_MS", "watchdog_ms", SAFETY_ANY_WRITE),
)}
CHANNEL_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ChannelTunables))


@dataclass(frozen=True)
class DifferentialPair:
    """Two channels driving one pitch/roll joint pair: channel ``pitch_channel`` carries the
    pitch joint's pot and actuator 1, ``roll_channel`` the roll pot and actuator 2.
    ``roll_ratio`` is k = b/a (roll offset over pitch lever)."""
    pitch_channel: int
    roll_channel: int
    roll_ratio: float = 1.0


# The torque-per-amp table's interpolation, compiled: the firmware core's torque law calls it per tick.
@numba.njit(cache=True)
def interp_clamped(xs, ys, n, x):
    """Linear interpolation in the first ``n`` points of (xs, ys), xs strictly increasing; the end
    values outside [xs[0], xs[n-1]]. The segment is found as ``bisect.bisect_right`` finds it."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    lo, hi = 0, n
    while lo < hi:                   # bisect_right: first index with xs[i] > x
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    i = 1 if lo < 1 else (n - 1 if lo > n - 1 else lo)
    x0, x1 = xs[i - 1], xs[i]
    return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - x0) / (x1 - x0)


@dataclass(frozen=True)
class TorquePerAmp:
    """Generalised torque on the actuator coordinate q per motor ampere, vs q (deg).

    For a single joint: joint torque per motor amp (motor Kt x gear ratio x screw and linkage
    Jacobian x efficiency) at that angle; for a differential-pair actuator: a x screw force per
    amp. The wiring builds it from the drive-chain model. Linear interpolation, clamped ends.
    """
    q_deg: tuple[float, ...] = (0.0,)
    nm_per_a: tuple[float, ...] = (1.0,)

    def __post_init__(self):
        if len(self.q_deg) != len(self.nm_per_a) or not self.q_deg:
            raise ValueError("TorquePerAmp: q_deg and nm_per_a must be non-empty and of equal length")
        if any(b <= a for a, b in zip(self.q_deg, self.q_deg[1:])):
            raise ValueError("TorquePerAmp: q_deg must be strictly increasing")
        if any(not (math.isfinite(v) and v > 0) for v in self.nm_per_a):
            raise ValueError("TorquePerAmp: nm_per_a must be finite and > 0")

    def at(self, q_deg: float) -> float:
        """The table at ``q_deg`` (the compiled interpolation the firmware's torque law uses)."""
        return interp_clamped(np.array(self.q_deg, float), np.array(self.nm_per_a, float),
                              len(self.q_deg), float(q_deg))


@dataclass(frozen=True)
class FootSensorConfig:
    """Four corner strain-gauge channels read by this MCU (counts, ``adc_bits`` signed).

    Calibration (affine, the least-squares T of docs/foot_sensor.md): F = M @ counts + offset_n, M in
    N/count. Corners counter-clockwise from front-left, positions (x forward, y left) in m.
    """
    adc_bits: int = 16
    calibration_n_per_count: tuple[tuple[float, ...], ...] = (
        (0.02, 0.0, 0.0, 0.0), (0.0, 0.02, 0.0, 0.0), (0.0, 0.0, 0.02, 0.0), (0.0, 0.0, 0.0, 0.02))
    offset_n: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    corner_x_m: tuple[float, ...] = (0.15, -0.15, -0.15, 0.15)   # paper: 0.3 x 0.1 m foot plate
    corner_y_m: tuple[float, ...] = (0.05, 0.05, -0.05, -0.05)

    def __post_init__(self):
        if len(self.calibration_n_per_count) != 4 or any(len(r) != 4 for r in self.calibration_n_per_count):
            raise ValueError("FootSensorConfig: calibration_n_per_count must be 4x4")
        for name in ("offset_n", "corner_x_m", "corner_y_m"):
            if len(getattr(self, name)) != 4:
                raise ValueError(f"FootSensorConfig: {name} must have 4 entries")


@dataclass(frozen=True)
class FirmwareConfig:
    """Build-time configuration of one MCU (what a robot file describes)."""
    node_name: str = "MCU_LEFT_LEG"            # DBC node that this MCU is
    n_channels: int = 2                        # PDUs / joint slots, 1..16; slot c is in pair c // 2
    channel_defaults: tuple[ChannelTunables, ...] = ()   # () = ChannelTunables() for every channel
    differential_pairs: tuple[DifferentialPair, ...] = ()
    torque_per_amp: tuple[TorquePerAmp, ...] = ()        # () = TorquePerAmp() (1 Nm/A) everywhere
    watchdog_ms: float = 50.0
    control_period_ns: int = 1_000_000         # 1 kHz position loop
    current_loop_divider: int = 10             # current ISR at 10 kHz (motor-control MCUs run it at 10-20 kHz)
    # ADC front end (choice documented in the module docstring of firmware.py):
    adc_reference_v: float = 5.0
    current_sense_resistor_ohm: float = 2000.0  # 377 uA/A x 2 kOhm = 0.754 V/A -> 6.63 A full scale
    # Board temperature sensor (MCP9700-class: 500 mV at 0 degC, 10 mV/degC, Microchip DS20001942).
    temperature_v_at_0c: float = 0.5
    temperature_v_per_c: float = 0.010
    # Fault handling
    pot_rail_margin_counts: int = 8
    pot_rail_ms: int = 5
    pot_stuck_ms: int = 250                    # 0 disables the stuck-pot check
    pot_stuck_duty_pct: float = 60.0
    overcurrent_derate: float = 0.5
    overcurrent_fault_ms: int = 20
    thermal_derate: float = 0.5
    thermal_fault_ms: int = 500
    velocity_filter_hz: float = 40.0
    foot: FootSensorConfig | None = None
    tx_cycle_ms: dict = field(default_factory=dict)   # message name -> cycle time override (ms)
    tx_queue_len: int = 16

    def __post_init__(self):
        if not isinstance(self.n_channels, int) or not 1 <= self.n_channels <= 16:
            raise ValueError(f"n_channels must be an integer 1..16, got {self.n_channels!r}")
        if self.channel_defaults and len(self.channel_defaults) != self.n_channels:
            raise ValueError("channel_defaults must be empty or have n_channels entries")
        if self.torque_per_amp and len(self.torque_per_amp) != self.n_channels:
            raise ValueError("torque_per_amp must be empty or have n_channels entries")
        used: set[int] = set()
        for pair in self.differential_pairs:
            for c in (pair.pitch_channel, pair.roll_channel):
                if not 0 <= c < self.n_channels or c in used:
                    raise ValueError(f"differential_pairs: channel {c} out of range or used twice")
                used.add(c)
            if pair.pitch_channel // 2 != pair.roll_channel // 2:
                raise ValueError("differential_pairs: both channels must be in one frame pair (2j, 2j+1)")
            if not (math.isfinite(pair.roll_ratio) and pair.roll_ratio > 0):
                raise ValueError("differential_pairs: roll_ratio must be > 0")
        if not isinstance(self.control_period_ns, int) or self.control_period_ns <= 0:
            raise ValueError("control_period_ns must be a positive integer")
        if not isinstance(self.current_loop_divider, int) or self.current_loop_divider < 1:
            raise ValueError("current_loop_divider must be an integer >= 1")
        wd = PARAMETERS[PARAMETER_BY_NAME["WATCHDOG_MS"].number]
        if not wd.minimum <= self.watchdog_ms <= wd.maximum:
            raise ValueError(f"watchdog_ms must be in [{wd.minimum:g}, {wd.maximum:g}]")
        for name in ("adc_reference_v", "current_sense_resistor_ohm", "temperature_v_per_c",
                     "velocity_filter_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        for name in ("overcurrent_derate", "thermal_derate"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1]")
        for name in ("pot_rail_ms", "overcurrent_fault_ms", "thermal_fault_ms"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.pot_stuck_ms < 0:
            raise ValueError("pot_stuck_ms must be >= 0 (0 disables the check)")
        if not 0 <= self.pot_rail_margin_counts < 2048:
            raise ValueError("pot_rail_margin_counts must be in [0, 2048)")
        if self.tx_queue_len < 1:
            raise ValueError("tx_queue_len must be >= 1")

    @property
    def control_period_s(self) -> float:
        return self.control_period_ns * 1e-9

    @property
    def current_period_ns(self) -> int:
        return self.control_period_ns // self.current_loop_divider

    @property
    def amps_per_current_count(self) -> float:
        """Motor amps per count of the 12-bit current-sense ADC reading."""
        volts_per_count = self.adc_reference_v / (1 << ADC_CHANNEL_BITS)   # LSB = Vref / 2^N
        return volts_per_count / self.current_sense_resistor_ohm / LMD18200_SENSE_A_PER_A

    def defaults_for(self, channel: int) -> ChannelTunables:
        return self.channel_defaults[channel] if self.channel_defaults else ChannelTunables()

    def torque_per_amp_for(self, channel: int) -> TorquePerAmp:
        return self.torque_per_amp[channel] if self.torque_per_amp else TorquePerAmp()


def validate_value(param: Parameter, value: float, tunables: dict[str, float]) -> int:
    """Result code (DBC Counters.LastConfigResult) of writing ``value``: OK, OUT_OF_RANGE,
    NOT_A_NUMBER, INCONSISTENT. ``tunables`` are the channel's present values."""
    if not math.isfinite(value):
        return CONFIG_RESULTS["NOT_A_NUMBER"]
    if not param.minimum <= value <= param.maximum:
        return CONFIG_RESULTS["OUT_OF_RANGE"]
    if param.field == "position_min_deg" and value >= tunables["position_max_deg"]:
        return CONFIG_RESULTS["INCONSISTENT"]
    if param.field == "position_max_deg" and value <= tunables["position_min_deg"]:
        return CONFIG_RESULTS["INCONSISTENT"]
    if param.field == "pot_deg_per_count" and abs(value) < 1e-4:
        return CONFIG_RESULTS["INCONSISTENT"]
    return CONFIG_RESULTS["OK"]
