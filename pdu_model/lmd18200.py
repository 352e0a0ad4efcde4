"""LMD18200 3 A, 55 V H-bridge (TI/National SNVS091) driving an RL + back-EMF load.

What is modelled
----------------
* Logic truth table (SNVS091 Table 1, PWM/DIR/BRAKE) as data: `TRUTH_TABLE`, `bridge_mode`.
* Two PWM schemes (SNVS091 "Applications"): sign-magnitude (magnitude on PWM, sign on DIR) and
  locked anti-phase (PWM pin held high, the PWM waveform on DIR; 50 % = zero drive).
* Switches as resistors RDS(on) = 0.33 ohm each (SNVS091 typ, 25 C); every conducting path
  (drive or brake) passes two switches. With all four switches off the load current free-wheels
  through the clamp diodes (~1.2 V each, SNVS091) back into the supply, or stops.
* Current sense (SNVS091 pin 8): 377 uA per A through a *sourcing* switch carrying current out
  of the supply into the load. Brake / recirculation, all-off and regenerated current give 0.
* Protections: thermal flag at T_j >= 145 C, thermal shutdown at 170 C released after cooling by
  a hysteresis, overcurrent shutdown near 10 A that turns the switches off for a fixed time and
  then retries (cycling while the fault lasts), under-voltage lockout below ~9 V released above
  ~11 V (SNVS091 gives ~9-11 V; hysteresis and the overcurrent off-time are assumptions, named
  as such below).
* Thermal: two-node network, junction -> case (theta_JC = 1.0 C/W, SNVS091 TO-220) -> heatsink
  -> ambient; heated by the conduction loss 2 RDS i^2 (+ diode loss 2 V_D |i|, + quiescent
  supply current); integrated by backward Euler (stable at any step).

PWM averaging (documented approximation)
----------------------------------------
A sub-step (1/16 .. 1/4 ms) spans 1-5 PWM periods at ~19.5 kHz. When every phase of the PWM
pattern is a *linear* circuit (drive or brake: same resistance Rm + 2 RDS, only the source voltage
differs) the phases are replaced by their duty-weighted mean voltage and the RL equation is solved
exactly over the sub-step. Since the circuit is linear with the same time constant in both phases,
the averaged current equals the period-mean of the switched current up to O((T_pwm/tau_e)^2).
Neglected: the triangular ripple itself (peak-to-peak dI = |V1 - V2| d (1 - d) / (f_pwm L); for
sign-magnitude at 25 V, d = 0.5, L = 0.24 mH that is ~1.3 A pp, twice that in locked anti-phase).
Its RMS, dI^2/12, *is* added to the I^2 R heat in bridge and winding and to the supply energy, so
temperatures and energy balance see it; the current sense and overcurrent detection see the mean.
When a phase is all-off (BRAKE high with PWM low) the circuit is piecewise and the current may
stop (discontinuous conduction), so those patterns are resolved edge by edge: each PWM period
inside the sub-step is stepped phase by phase with the exact solutions.
"""

from __future__ import annotations

import enum
import math
from functools import cached_property
from dataclasses import dataclass

from .motor import rl_crossing_time_s, rl_step

__all__ = [
    "BridgeMode", "PwmScheme", "TRUTH_TABLE", "bridge_mode", "pwm_phases",
    "Lmd18200Params", "Lmd18200State", "BridgeStepOutput", "bridge_step", "duty_from_counts",
]


class BridgeMode(enum.IntEnum):
    ALL_OFF = 0
    SOURCE1_SINK2 = 1  # OUT1 to V_S, OUT2 to ground: motor voltage +V_S
    SINK1_SOURCE2 = 2  # OUT1 to ground, OUT2 to V_S: motor voltage -V_S
    BRAKE_SOURCES = 3  # both sourcing (upper) switches on: motor shorted at V_S
    BRAKE_SINKS = 4  # both sinking (lower) switches on: motor shorted at ground


class PwmScheme(str, enum.Enum):
    SIGN_MAGNITUDE = "sign_magnitude"
    LOCKED_ANTIPHASE = "locked_antiphase"


# SNVS091 Table 1, logic truth table: (PWM, DIR, BRAKE) -> active output switches.
TRUTH_TABLE: dict[tuple[int, int, int], BridgeMode] = {
    (1, 1, 0): BridgeMode.SOURCE1_SINK2,
    (1, 0, 0): BridgeMode.SINK1_SOURCE2,
    (0, 1, 0): BridgeMode.BRAKE_SOURCES,  # L, X, L
    (0, 0, 0): BridgeMode.BRAKE_SOURCES,
    (1, 1, 1): BridgeMode.BRAKE_SOURCES,
    (1, 0, 1): BridgeMode.BRAKE_SINKS,
    (0, 1, 1): BridgeMode.ALL_OFF,  # L, X, H
    (0, 0, 1): BridgeMode.ALL_OFF,
}

# Sign of the supply in the motor loop per linear mode (+V_S, -V_S, shorted). ALL_OFF is not linear.
MODE_SUPPLY_SIGN: dict[BridgeMode, int] = {
    BridgeMode.SOURCE1_SINK2: 1,
    BridgeMode.SINK1_SOURCE2: -1,
    BridgeMode.BRAKE_SOURCES: 0,
    BridgeMode.BRAKE_SINKS: 0,
}


def bridge_mode(pwm_high: bool, dir_high: bool, brake_high: bool) -> BridgeMode:
    """Output state for one set of logic levels (SNVS091 Table 1)."""
    return TRUTH_TABLE[(1 if pwm_high else 0, 1 if dir_high else 0, 1 if brake_high else 0)]


def pwm_phases(scheme: PwmScheme | str, duty: float, dir_high: bool, brake_high: bool
               ) -> tuple[tuple[float, BridgeMode], ...]:
    """The PWM period as (fraction of period, mode) phases; zero-length phases dropped.

    sign-magnitude: `duty` = fraction of the period the PWM pin is high; DIR and BRAKE static.
    locked anti-phase: PWM pin held high, `duty` = fraction of the period DIR is high.
    """
    if not (0.0 <= duty <= 1.0):
        raise ValueError(f"pwm_duty must be in [0, 1], got {duty!r}")
    if scheme == PwmScheme.SIGN_MAGNITUDE:
        on = bridge_mode(True, dir_high, brake_high)
        off = bridge_mode(False, dir_high, brake_high)
    elif scheme == PwmScheme.LOCKED_ANTIPHASE:
        on = bridge_mode(True, True, brake_high)
        off = bridge_mode(True, False, brake_high)
    else:
        raise ValueError(f"pwm_scheme must be 'sign_magnitude' or 'locked_antiphase', got {scheme!r}")
    phases = []
    if duty > 0.0:
        phases.append((duty, on))
    if duty < 1.0:
        phases.append((1.0 - duty, off))
    return tuple(phases)


def duty_from_counts(counts: int, full_scale_counts: int) -> float:
    """PWM compare value -> duty fraction (e.g. 10-bit PWM: full_scale_counts = 1023)."""
    if not (isinstance(full_scale_counts, int) and full_scale_counts > 0):
        raise ValueError(f"full_scale_counts must be a positive integer, got {full_scale_counts!r}")
    return min(max(counts, 0), full_scale_counts) / full_scale_counts


@dataclass(frozen=True)
class Lmd18200Params:
    """LMD18200 constants (SNVS091 typical values unless marked as an assumption)."""

    switch_on_resistance_ohm: float = 0.33  # SNVS091 RDS(on) typ per switch at 25 C (0.4 max)
    clamp_diode_drop_v: float = 1.2  # SNVS091 clamp diode forward drop
    sense_gain_a_per_a: float = 377e-6  # SNVS091 current sense output, 377 uA/A typ
    overcurrent_threshold_a: float = 10.0  # SNVS091 overcurrent shutdown near 10 A
    overcurrent_off_time_s: float = 50e-6  # assumption: off time before the bridge retries
    thermal_flag_c: float = 145.0  # SNVS091 thermal warning flag (pin 9)
    thermal_shutdown_c: float = 170.0  # SNVS091 thermal shutdown
    thermal_shutdown_hysteresis_c: float = 25.0  # assumption: re-enabled below 145 C
    undervoltage_lockout_v: float = 9.0  # SNVS091 UVLO ~9-11 V: outputs off below this
    undervoltage_release_v: float = 11.0  # ... and back on above this (hysteresis)
    quiescent_current_a: float = 0.013  # SNVS091 quiescent supply current, 13 mA typ
    thermal_resistance_junction_case_c_per_w: float = 1.0  # SNVS091 theta_JC, TO-220
    # assumption: grease 0.5 C/W + small clip-on heatsink 7.5 C/W
    thermal_resistance_case_ambient_c_per_w: float = 8.0
    junction_heat_capacity_j_per_c: float = 0.3  # assumption: die + tab near the die
    case_heat_capacity_j_per_c: float = 8.0  # assumption: package + ~9 g aluminium heatsink
    ambient_temperature_c: float = 25.0
    pwm_frequency_hz: float = 19_531.25  # 10-bit PWM at 20 MHz (PIC18 CCP PWM mode); set to the MCU's
    pwm_scheme: PwmScheme = PwmScheme.SIGN_MAGNITUDE
    # The paper's 75 W / 150 W = 25 V x 3 A / 6 A (TI SNVS091: 3 A continuous, 6 A peak)
    continuous_current_a: float = 3.0
    peak_current_a: float = 6.0
    rated_supply_v: float = 25.0

    def __post_init__(self) -> None:
        positive = ("switch_on_resistance_ohm", "sense_gain_a_per_a", "overcurrent_threshold_a",
                    "overcurrent_off_time_s", "thermal_resistance_junction_case_c_per_w",
                    "thermal_resistance_case_ambient_c_per_w", "junction_heat_capacity_j_per_c",
                    "case_heat_capacity_j_per_c", "pwm_frequency_hz")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if self.clamp_diode_drop_v < 0:
            raise ValueError(f"clamp_diode_drop_v must be >= 0, got {self.clamp_diode_drop_v!r}")
        if self.undervoltage_release_v < self.undervoltage_lockout_v:
            raise ValueError("undervoltage_release_v must be >= undervoltage_lockout_v")
        if not (0 <= self.thermal_shutdown_hysteresis_c < self.thermal_shutdown_c):
            raise ValueError("thermal_shutdown_hysteresis_c must be in [0, thermal_shutdown_c)")
        try:
            object.__setattr__(self, "pwm_scheme", PwmScheme(self.pwm_scheme))
        except ValueError:
            raise ValueError("pwm_scheme must be 'sign_magnitude' or 'locked_antiphase', "
                             f"got {self.pwm_scheme!r}") from None

    @classmethod
    def without_heatsink(cls, **overrides) -> "Lmd18200Params":
        """Free-standing TO-220: theta_JA = 30 C/W (SNVS091) = theta_JC 1 + 29 case-ambient."""
        values = dict(thermal_resistance_case_ambient_c_per_w=29.0, case_heat_capacity_j_per_c=1.5)
        values.update(overrides)
        return cls(**values)

    @cached_property  # derived once per frozen instance
    def bridge_resistance_ohm(self) -> float:
        """Resistance of any conducting path: two switches in series."""
        return 2.0 * self.switch_on_resistance_ohm

    @property
    def continuous_power_w(self) -> float:
        return self.rated_supply_v * self.continuous_current_a  # 75 W (paper)

    @property
    def peak_power_w(self) -> float:
        return self.rated_supply_v * self.peak_current_a  # 150 W (paper)

    @cached_property  # derived once per frozen instance
    def thermal_release_c(self) -> float:
        return self.thermal_shutdown_c - self.thermal_shutdown_hysteresis_c

    @property
    def junction_ambient_resistance_c_per_w(self) -> float:
        return (self.thermal_resistance_junction_case_c_per_w
                + self.thermal_resistance_case_ambient_c_per_w)


@dataclass(frozen=True)
class Lmd18200State:
    junction_temperature_c: float = 25.0
    case_temperature_c: float = 25.0
    thermal_shutdown: bool = False
    undervoltage_lockout: bool = False
    overcurrent_off_remaining_s: float = 0.0
    overcurrent_trip_count: int = 0

    @classmethod
    def at_ambient(cls, params: Lmd18200Params) -> "Lmd18200State":
        t = params.ambient_temperature_c
        return cls(junction_temperature_c=t, case_temperature_c=t)


@dataclass(frozen=True, slots=True)
class BridgeStepOutput:
    current_end_a: float  # load current at the end of the sub-step (OUT1 -> OUT2 positive)
    current_mean_a: float  # mean load current over the sub-step
    peak_current_a: float  # largest |current| at any segment boundary (the mean, no ripple)
    current_squared_mean_a2: float  # mean of i^2 (winding/bridge heating; ripple excluded)
    sense_current_a: float  # mean current out of the sense pin (377 uA/A x sourcing current)
    supply_energy_j: float  # energy taken from the supply (negative when regenerating)
    load_energy_j: float  # energy delivered into the motor terminals
    loss_energy_j: float  # bridge heat: switch conduction + clamp diodes + quiescent
    thermal_flag: bool  # SNVS091 pin 9 (active when T_j >= 145 C)
    thermal_shutdown: bool
    undervoltage_lockout: bool
    overcurrent_tripped: bool  # an overcurrent shutdown started during this sub-step
    outputs_enabled_fraction: float  # fraction of the step the switches followed the pins


class _Acc:
    """Accumulator for one bridge step (plain attributes: cheap)."""

    __slots__ = ("q", "q2", "supply_e", "load_e", "loss_e", "sense_q", "peak", "enabled_t")

    def __init__(self, i0: float) -> None:
        self.q = self.q2 = self.supply_e = self.load_e = self.loss_e = self.sense_q = 0.0
        self.enabled_t = 0.0
        self.peak = abs(i0)


def _all_off(acc: _Acc, i0: float, t: float, supply_v: float, diode_v: float, emf_v: float,
             r_load: float, l_load: float) -> float:
    """Switches off: current free-wheels through two clamp diodes into the supply, or stops."""
    clamp = supply_v + 2.0 * diode_v
    i = i0
    while t > 0.0:
        if i > 0.0:
            sign = 1.0
        elif i < 0.0:
            sign = -1.0
        elif emf_v < -clamp:  # from rest the back-EMF itself forward-biases the diodes
            sign = 1.0
        elif emf_v > clamp:
            sign = -1.0
        else:
            return 0.0
        src = -sign * clamp - emf_v
        t_run = t
        if i != 0.0 and src * sign < 0.0:  # decaying towards a reversal: stops at zero
            t_zero = rl_crossing_time_s(i, src, r_load, l_load, 0.0)
            if t_zero < t:
                t_run = t_zero
        i_end, q, q2 = rl_step(i, src, r_load, l_load, t_run)
        if t_run < t:
            i_end = 0.0
        qa = abs(q)
        acc.q += q
        acc.q2 += q2
        acc.supply_e -= supply_v * qa
        acc.load_e -= clamp * qa
        acc.loss_e += 2.0 * diode_v * qa
        i = i_end
        if abs(i) > acc.peak:
            acc.peak = abs(i)
        t -= t_run
    return i


def _linear(acc: _Acc, i0: float, t: float, v_eff: float, sense_weights: tuple,
            emf_v: float, r_load: float, r_bridge: float, l_load: float, i_limit: float,
            ripple_rms2: float) -> tuple[float, float, bool]:
    """Drive/brake circuit with mean source voltage v_eff over t; stops at the overcurrent limit.

    sense_weights: ((fraction, supply_sign), ...) of the pattern, for the sense output.
    Returns (i_end, time used, tripped).
    """
    r_tot = r_load + r_bridge
    src = v_eff - emf_v
    tripped = False
    if abs(i0) >= i_limit:
        return i0, 0.0, True
    i_end, q, q2 = rl_step(i0, src, r_tot, l_load, t)
    if abs(i_end) > i_limit:
        level = i_limit if i_end > 0 else -i_limit
        t_cross = rl_crossing_time_s(i0, src, r_tot, l_load, level)
        t = min(t_cross, t)
        i_end, q, q2 = rl_step(i0, src, r_tot, l_load, t)
        tripped = True
    acc.q += q
    acc.q2 += q2
    ripple_q2 = ripple_rms2 * t
    supply = v_eff * q + (r_tot * ripple_q2)
    loss = r_bridge * (q2 + ripple_q2)
    acc.supply_e += supply
    acc.loss_e += loss
    acc.load_e += supply - loss
    sense = 0.0
    for fraction, sign in sense_weights:
        sq = sign * q
        if sq > 0.0:
            sense += fraction * sq
    acc.sense_q += sense
    acc.enabled_t += t
    if abs(i_end) > acc.peak:
        acc.peak = abs(i_end)
    return i_end, t, tripped


def bridge_step(params: Lmd18200Params, state: Lmd18200State, current_a: float,
                pwm_duty: float, dir_high: bool, brake_high: bool, supply_v: float,
                load_resistance_ohm: float, load_inductance_h: float, back_emf_v: float,
                dt_s: float) -> tuple[Lmd18200State, BridgeStepOutput]:
    """Advance bridge + RL load by dt_s with the logic pins held (duty per `params.pwm_scheme`).

    current_a: load (motor) current OUT1 -> OUT2 at the start [A]; back_emf_v: motor EMF held
    over the step [V]; supply_v: V_S [V]. Returns the new bridge state and a BridgeStepOutput.
    """
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
    if not (supply_v >= 0.0 and math.isfinite(supply_v)):
        raise ValueError(f"supply_v must be >= 0 and finite, got {supply_v!r}")
    p = params
    phases = pwm_phases(p.pwm_scheme, pwm_duty, dir_high, brake_high)

    uvlo = state.undervoltage_lockout
    if supply_v < p.undervoltage_lockout_v:
        uvlo = True
    elif supply_v >= p.undervoltage_release_v:
        uvlo = False
    enabled = not (uvlo or state.thermal_shutdown)

    r_b = p.bridge_resistance_ohm
    diode = p.clamp_diode_drop_v
    i_lim = p.overcurrent_threshold_a
    acc = _Acc(current_a)
    i = current_a
    off_left = state.overcurrent_off_remaining_s
    trips = 0
    t_left = dt_s
    linear = all(mode != BridgeMode.ALL_OFF for _, mode in phases)
    while t_left > 1e-15:
        if not enabled:
            i = _all_off(acc, i, t_left, supply_v, diode, back_emf_v,
                         load_resistance_ohm, load_inductance_h)
            break
        if off_left > 0.0:
            t = min(off_left, t_left)
            i = _all_off(acc, i, t, supply_v, diode, back_emf_v,
                         load_resistance_ohm, load_inductance_h)
            off_left -= t
            if off_left < 1e-15:
                off_left = 0.0
            t_left -= t
            continue
        if linear:
            weights = tuple((f, MODE_SUPPLY_SIGN[m]) for f, m in phases)
            v_eff = supply_v * sum(f * s for f, s in weights)
            ripple2 = 0.0
            if len(phases) == 2:
                d = phases[0][0]
                dv = supply_v * abs(weights[0][1] - weights[1][1])
                ripple_pp = dv * d * (1.0 - d) / (p.pwm_frequency_hz * load_inductance_h)
                ripple2 = ripple_pp * ripple_pp / 12.0
            i, t_used, tripped = _linear(acc, i, t_left, v_eff, weights, back_emf_v,
                                         load_resistance_ohm, r_b, load_inductance_h, i_lim,
                                         ripple2)
            t_left -= t_used
            if tripped:
                trips += 1
                off_left = p.overcurrent_off_time_s
            else:
                t_left = 0.0
            continue
        # A pattern with an all-off phase: resolve each PWM edge inside the sub-step.
        n_periods = max(1, round(t_left * p.pwm_frequency_hz))
        period = t_left / n_periods
        tripped = False
        for _ in range(n_periods):
            for fraction, mode in phases:
                t = fraction * period
                if mode == BridgeMode.ALL_OFF:
                    i = _all_off(acc, i, t, supply_v, diode, back_emf_v,
                                 load_resistance_ohm, load_inductance_h)
                    acc.enabled_t += t
                    t_left -= t
                else:
                    sign = MODE_SUPPLY_SIGN[mode]
                    i, t_used, tripped = _linear(acc, i, t, sign * supply_v, ((1.0, sign),),
                                                 back_emf_v, load_resistance_ohm, r_b,
                                                 load_inductance_h, i_lim, 0.0)
                    t_left -= t_used
                    if tripped:
                        break
            if tripped:
                break
        if tripped:
            trips += 1
            off_left = p.overcurrent_off_time_s
        else:
            t_left = 0.0

    # Thermal network, backward Euler: C_j dTj = P - (Tj-Tc)/R_jc ; C_c dTc = (Tj-Tc)/R_jc - (Tc-Ta)/R_ca
    quiescent_e = p.quiescent_current_a * supply_v * dt_s
    power = (acc.loss_e + quiescent_e) / dt_s
    a = dt_s / (p.junction_heat_capacity_j_per_c * p.thermal_resistance_junction_case_c_per_w)
    b = dt_s / (p.case_heat_capacity_j_per_c * p.thermal_resistance_junction_case_c_per_w)
    c = dt_s / (p.case_heat_capacity_j_per_c * p.thermal_resistance_case_ambient_c_per_w)
    rhs_j = state.junction_temperature_c + dt_s * power / p.junction_heat_capacity_j_per_c
    rhs_c = state.case_temperature_c + c * p.ambient_temperature_c
    # [[1+a, -a], [-b, 1+b+c]] [Tj, Tc] = [rhs_j, rhs_c]
    det = (1.0 + a) * (1.0 + b + c) - a * b
    t_j = ((1.0 + b + c) * rhs_j + a * rhs_c) / det
    t_c = (b * rhs_j + (1.0 + a) * rhs_c) / det

    shutdown = state.thermal_shutdown
    if t_j >= p.thermal_shutdown_c:
        shutdown = True
    elif shutdown and t_j <= p.thermal_release_c:
        shutdown = False

    new_state = Lmd18200State(
        junction_temperature_c=t_j, case_temperature_c=t_c, thermal_shutdown=shutdown,
        undervoltage_lockout=uvlo, overcurrent_off_remaining_s=off_left,
        overcurrent_trip_count=state.overcurrent_trip_count + trips)
    out = BridgeStepOutput(
        current_end_a=i, current_mean_a=acc.q / dt_s, peak_current_a=acc.peak,
        current_squared_mean_a2=acc.q2 / dt_s,
        sense_current_a=p.sense_gain_a_per_a * acc.sense_q / dt_s,
        supply_energy_j=acc.supply_e + quiescent_e, load_energy_j=acc.load_e,
        loss_energy_j=acc.loss_e + quiescent_e, thermal_flag=t_j >= p.thermal_flag_c,
        thermal_shutdown=shutdown, undervoltage_lockout=uvlo, overcurrent_tripped=trips > 0,
        outputs_enabled_fraction=acc.enabled_t / dt_s)
    return new_state, out
