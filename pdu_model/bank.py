"""Vectorised lead-screw actuators: the same physics as `actuator_step`, numpy over actuators.

`ActuatorBank` steps n actuators (each with its own LeadScrewActuatorParams) in one call. The
common case — outputs enabled, no overcurrent off-time running, a PWM pattern of linear phases
(drive/brake), no overcurrent trip inside the sub-step — is computed with array operations. Any
actuator outside it (all-off phases, lockout, shutdown, an overcurrent event) is handed to the
scalar reference `bridge_step` for that sub-step, so both paths give the same numbers
(tests/unit/test_pdu_bank.py checks this against `actuator_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .actuator import LeadScrewActuatorParams
from .lmd18200 import Lmd18200State, PwmScheme, bridge_step
from .motor import rl_step_array

__all__ = ["ActuatorBank", "BankState", "BankOutput"]


@dataclass(frozen=True)
class BankState:
    motor_current_a: np.ndarray
    junction_temperature_c: np.ndarray
    case_temperature_c: np.ndarray
    thermal_shutdown: np.ndarray  # bool
    undervoltage_lockout: np.ndarray  # bool
    overcurrent_off_remaining_s: np.ndarray
    overcurrent_trip_count: np.ndarray  # int64
    stick_anchor_m: np.ndarray  # nan until set


@dataclass(frozen=True)
class BankOutput:
    joint_torque_nm: np.ndarray
    screw_force_n: np.ndarray
    motor_force_n: np.ndarray
    dry_friction_n: np.ndarray
    jacobian_m_per_rad: np.ndarray
    holding: np.ndarray
    motor_current_a: np.ndarray
    motor_current_end_a: np.ndarray
    motor_speed_rad_s: np.ndarray
    sense_current_a: np.ndarray
    junction_temperature_c: np.ndarray
    thermal_flag: np.ndarray
    thermal_shutdown: np.ndarray
    overcurrent_tripped: np.ndarray
    undervoltage_lockout: np.ndarray
    supply_energy_j: np.ndarray
    scalar_fallbacks: int  # how many actuators took the scalar path this step


# Rows of `step_inplace`'s work arrays (the order _bank_numba writes them).
BANK_ROWS = ("screw_length_m", "jacobian_m_per_rad", "screw_speed_m_s", "motor_speed_rad_s", "emf_v",
             "motor_current_end_a", "motor_current_a", "sense_current_a", "supply_energy_j",
             "junction_temperature_c", "case_temperature_c", "joint_torque_nm", "screw_force_n",
             "motor_force_n", "dry_friction_n", "stick_anchor_m")
BANK_FLAG_ROWS = ("thermal_shutdown", "undervoltage_lockout", "fast_path", "holding")


class ActuatorBank:
    """n actuators stepped together. Parameters are frozen at construction (arrays derived once)."""

    def __init__(self, params: Sequence[LeadScrewActuatorParams], backend: str = "numpy") -> None:
        """backend: "numpy" (array operations) or "numba" (compiled loops, pdu_model/_bank_numba.py;
        needs numba, compiles on first use and caches the machine code)."""
        if len(params) == 0:
            raise ValueError("params must hold at least one LeadScrewActuatorParams")
        if backend not in ("numpy", "numba"):
            raise ValueError(f"backend must be 'numpy' or 'numba', got {backend!r}")
        self.backend = backend
        self._kernels = None
        if backend == "numba":
            from . import _bank_numba
            self._kernels = _bank_numba
        self.params = tuple(params)
        P = self.params

        def arr(f):
            return np.array([f(p) for p in P], dtype=float)

        self.n = len(P)
        self._r_m = arr(lambda p: p.motor.winding_resistance_ohm)
        self._l = arr(lambda p: p.motor.winding_inductance_h)
        self._kt = arr(lambda p: p.motor.torque_constant_nm_per_a)
        self._g = arr(lambda p: p.motor_rad_per_screw_m)
        self._pol = arr(lambda p: p.motor_polarity)
        self._eta_f = arr(lambda p: p.forward_efficiency)
        self._eta_b = arr(lambda p: p.back_drive_efficiency)
        self._m_eq = arr(lambda p: p.screw_equivalent_mass_kg)
        wb = arr(lambda p: p.stick_bandwidth_rad_s)
        self._k = self._m_eq * wb * wb
        self._c = 2.0 * self._m_eq * wb
        self._visc = arr(lambda p: p.slide_friction.viscous_n_s_per_m)
        self._fc = arr(lambda p: p.slide_friction.coulomb_force_n)
        self._fs = arr(lambda p: p.slide_friction.static_force_n)
        self._vs = arr(lambda p: p.slide_friction.stribeck_velocity_m_s)
        self._d = arr(lambda p: p.linkage.pivot_distance_m)
        self._r = arr(lambda p: p.linkage.lever_arm_m)
        self._phi0 = arr(lambda p: p.linkage.angle_offset_rad)
        b = [p.bridge for p in P]
        self._r_b = np.array([x.bridge_resistance_ohm for x in b])
        self._i_lim = np.array([x.overcurrent_threshold_a for x in b])
        self._k_sense = np.array([x.sense_gain_a_per_a for x in b])
        self._f_pwm = np.array([x.pwm_frequency_hz for x in b])
        self._lap = np.array([x.pwm_scheme == PwmScheme.LOCKED_ANTIPHASE for x in b])
        self._uv_lo = np.array([x.undervoltage_lockout_v for x in b])
        self._uv_rel = np.array([x.undervoltage_release_v for x in b])
        self._t_flag = np.array([x.thermal_flag_c for x in b])
        self._t_sd = np.array([x.thermal_shutdown_c for x in b])
        self._t_rel = np.array([x.thermal_release_c for x in b])
        self._i_q = np.array([x.quiescent_current_a for x in b])
        self._t_amb = np.array([x.ambient_temperature_c for x in b])
        self._c_j = np.array([x.junction_heat_capacity_j_per_c for x in b])
        self._c_c = np.array([x.case_heat_capacity_j_per_c for x in b])
        self._r_jc = np.array([x.thermal_resistance_junction_case_c_per_w for x in b])
        self._r_ca = np.array([x.thermal_resistance_case_ambient_c_per_w for x in b])
        self._lap_b = self._lap.astype(bool)
        if self._kernels is not None:
            names = {"vstr": "_vs", "k_st": "_k", "c_st": "_c"}
            full = np.stack([getattr(self, names.get(row, "_" + row)).astype(float)
                             for row in self._kernels.PARAM_ROWS])
            # one column per distinct parameter set, matched bit for bit (0.0 is not -0.0)
            columns: dict[bytes, int] = {}
            self._PI = np.array([columns.setdefault(full[:, k].tobytes(), len(columns))
                                 for k in range(self.n)], np.int64)
            first = np.unique(self._PI, return_index=True)[1]
            self._P = np.ascontiguousarray(full[:, first])
            self._S = self._kernels.new_substep_constants(self._P.shape[1])

    def initial_state(self) -> BankState:
        n = self.n
        return BankState(
            motor_current_a=np.zeros(n), junction_temperature_c=self._t_amb.copy(),
            case_temperature_c=self._t_amb.copy(), thermal_shutdown=np.zeros(n, bool),
            undervoltage_lockout=np.zeros(n, bool), overcurrent_off_remaining_s=np.zeros(n),
            overcurrent_trip_count=np.zeros(n, np.int64), stick_anchor_m=np.full(n, np.nan))

    def reflected_inertia_kgm2(self, theta_rad) -> np.ndarray:
        j, _ = self._jacobian(np.asarray(theta_rad, float))
        return self._m_eq * j * j

    def _jacobian(self, theta):
        phi = theta + self._phi0
        x = np.sqrt(self._d ** 2 + self._r ** 2 - 2.0 * self._d * self._r * np.cos(phi))
        return self._d * self._r * np.sin(phi) / x, x

    def step(self, state: BankState, pwm_duty, dir_high, brake_high, supply_v, theta_rad,
             omega_rad_s, dt_s: float) -> tuple[BankState, BankOutput]:
        """Arrays of shape (n,) (supply_v may be a scalar); semantics as `actuator_step`."""
        if not (dt_s > 0.0 and dt_s < math.inf):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
        n = self.n
        duty = np.asarray(pwm_duty, float)
        if duty.shape != (n,) or not (duty.min() >= 0.0 and duty.max() <= 1.0):
            raise ValueError(f"pwm_duty must be {n} values in [0, 1]")
        dir_b = np.asarray(dir_high, bool)
        brake = np.asarray(brake_high, bool)
        if np.ndim(supply_v) == 0:
            if not (supply_v >= 0.0):
                raise ValueError("supply_v must be >= 0")
            vs = np.full(n, float(supply_v))
        else:
            vs = np.asarray(supply_v, float)
            if vs.shape != (n,) or not (vs.min() >= 0.0):
                raise ValueError("supply_v must be >= 0")
        theta = np.asarray(theta_rad, float)
        omega = np.asarray(omega_rad_s, float)
        if self._kernels is not None:
            return self._step_numba(state, duty, dir_b, brake, vs, theta, omega, dt_s)

        phi = theta + self._phi0
        dd, rr = self._d, self._r
        x = np.sqrt(dd * dd + rr * rr - 2.0 * dd * rr * np.cos(phi))
        jac = dd * rr * np.sin(phi) / x
        v = jac * omega
        motor_speed = self._pol * self._g * v
        emf = self._kt * motor_speed

        uvlo = np.where(vs < self._uv_lo, True,
                        np.where(vs >= self._uv_rel, False, state.undervoltage_lockout))
        enabled = ~(uvlo | state.thermal_shutdown)

        lap = self._lap
        s_on = np.where(brake, 0.0, np.where(lap | dir_b, 1.0, -1.0))
        s_off = np.where(lap & ~brake, -1.0, 0.0)
        linear = lap | ~brake | (duty >= 1.0)
        v_eff = vs * (duty * s_on + (1.0 - duty) * s_off)
        dv = vs * np.abs(s_on - s_off)
        ripple_pp = dv * duty * (1.0 - duty) / (self._f_pwm * self._l)
        ripple2 = ripple_pp * ripple_pp / 12.0

        i0 = state.motor_current_a
        r_tot = self._r_m + self._r_b
        i_end, q, q2 = rl_step_array(i0, v_eff - emf, r_tot, self._l, dt_s)
        fast = (enabled & (state.overcurrent_off_remaining_s == 0.0) & linear
                & (np.abs(i0) < self._i_lim) & (np.abs(i_end) <= self._i_lim))

        ripple_q2 = ripple2 * dt_s
        quiescent_e = self._i_q * vs * dt_s
        supply_e = v_eff * q + r_tot * ripple_q2 + quiescent_e
        loss_e = self._r_b * (q2 + ripple_q2) + quiescent_e
        sense = self._k_sense * (duty * np.maximum(s_on * q, 0.0)
                                 + (1.0 - duty) * np.maximum(s_off * q, 0.0)) / dt_s
        i_mean = q / dt_s

        power = loss_e / dt_s
        a = dt_s / (self._c_j * self._r_jc)
        b = dt_s / (self._c_c * self._r_jc)
        c = dt_s / (self._c_c * self._r_ca)
        rhs_j = state.junction_temperature_c + dt_s * power / self._c_j
        rhs_c = state.case_temperature_c + c * self._t_amb
        det = (1.0 + a) * (1.0 + b + c) - a * b
        t_j = ((1.0 + b + c) * rhs_j + a * rhs_c) / det
        t_c = (b * rhs_j + (1.0 + a) * rhs_c) / det
        shutdown = np.where(t_j >= self._t_sd, True,
                            np.where(state.thermal_shutdown & (t_j <= self._t_rel), False,
                                     state.thermal_shutdown))
        oc_off = state.overcurrent_off_remaining_s.copy()
        trips = state.overcurrent_trip_count.copy()
        tripped = np.zeros(n, bool)

        slow = np.flatnonzero(~fast)
        self._scalar_fallback(slow, state, i0, duty, dir_b, brake, vs, emf, dt_s, i_end, i_mean,
                              sense, supply_e, t_j, t_c, shutdown, uvlo, oc_off, trips, tripped)

        # transmission: hold set of the motor force, stick spring (see actuator.py, hold_force_n)
        fm = self._pol * self._kt * i_mean * self._g
        xs = np.abs(v) / self._vs
        dry = self._fc + (self._fs - self._fc) * np.exp(-xs * xs)
        anchor = np.where(np.isnan(state.stick_anchor_m), x, state.stick_anchor_m)
        want = -self._k * (x - anchor) - self._c * v
        eta_f, eta_b = self._eta_f, self._eta_b
        drive = eta_f * fm
        with np.errstate(divide="ignore", invalid="ignore"):
            back = fm / eta_b  # the back-drive / lock end of the cone
        # back-drivable screws: clip into [min, max] -+ dry
        lo = np.minimum(drive, back) - dry
        hi = np.maximum(drive, back) + dry
        f_free = np.minimum(np.maximum(want, lo), hi)
        # self-locking screws: the gap between drive and lock, shrunk by dry, is where the motor wins
        lock = np.where(eta_b < 0.0, back, -np.copysign(np.inf, fm))
        pos = fm > 0.0
        gap_lo = np.where(pos, lock + dry, drive + dry)
        gap_hi = np.where(pos, drive - dry, lock - dry)
        in_gap = (fm != 0.0) & (want > gap_lo) & (want < gap_hi)
        f_lock = np.where(in_gap, np.where(pos, gap_hi, gap_lo), want)
        locking = eta_b <= 0.0
        f = np.where(locking, f_lock, f_free)
        holding = f == want
        anchor = np.where(holding, anchor, x + (f + self._c * v) / self._k)
        f_total = f - self._visc * v

        new_state = BankState(
            motor_current_a=i_end, junction_temperature_c=t_j, case_temperature_c=t_c,
            thermal_shutdown=shutdown, undervoltage_lockout=uvlo,
            overcurrent_off_remaining_s=oc_off, overcurrent_trip_count=trips,
            stick_anchor_m=anchor)
        out = BankOutput(
            joint_torque_nm=f_total * jac, screw_force_n=f_total, motor_force_n=fm,
            dry_friction_n=dry, jacobian_m_per_rad=jac, holding=holding, motor_current_a=i_mean, motor_current_end_a=i_end,
            motor_speed_rad_s=motor_speed, sense_current_a=sense, junction_temperature_c=t_j,
            thermal_flag=t_j >= self._t_flag, thermal_shutdown=shutdown,
            overcurrent_tripped=tripped, undervoltage_lockout=uvlo, supply_energy_j=supply_e,
            scalar_fallbacks=int(slow.size))
        return new_state, out

    @property
    def packed_params(self) -> np.ndarray | None:
        """The (len(PARAM_ROWS), m) parameter matrix of the numba kernels, one column per distinct
        parameter set (None for numpy); ``param_columns`` maps the actuators onto it."""
        return self._P if self._kernels is not None else None

    @property
    def param_columns(self) -> np.ndarray | None:
        """(n,) the column of ``packed_params`` (and ``substep_constants``) of each actuator."""
        return self._PI if self._kernels is not None else None

    @property
    def substep_constants(self) -> np.ndarray | None:
        """The (S_ROWS, m) dt-dependent constants of the numba kernels (refreshed by the kernels
        for the dt they are given; None for numpy)."""
        return self._S if self._kernels is not None else None

    @property
    def thermal_flag_c(self) -> np.ndarray:
        """(n,) junction temperature at which each bridge raises its thermal flag."""
        return self._t_flag

    def new_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """Work arrays for `step_inplace`: (16, n) floats and (4, n) bools (rows as BANK_ROWS)."""
        return np.zeros((16, self.n)), np.zeros((4, self.n), bool)

    def step_inplace(self, state: BankState, duty: np.ndarray, dir_high: np.ndarray,
                     brake_high: np.ndarray, supply_v: np.ndarray, theta_rad: np.ndarray,
                     omega_rad_s: np.ndarray, dt_s: float, buf: np.ndarray, bbuf: np.ndarray) -> None:
        """`step` without allocation or input checks, for a hot loop that owns its inputs (float
        arrays of shape (n,), duty in [0, 1]): the state arrays are updated in place and the
        outputs left in ``buf``/``bbuf`` rows (BANK_ROWS / BANK_FLAG_ROWS). numba backend only."""
        kern = self._kernels
        if kern is None:
            raise ValueError("step_inplace needs backend='numba'")
        if kern.step_inplace(duty, dir_high, brake_high, supply_v, theta_rad, omega_rad_s, dt_s,
                             state.motor_current_a, state.junction_temperature_c,
                             state.case_temperature_c, state.thermal_shutdown,
                             state.undervoltage_lockout, state.overcurrent_off_remaining_s,
                             state.stick_anchor_m, self._P, self._PI, self._S, buf, bbuf):
            return
        # the rare path: finish through the scalar reference, then commit (as _step_numba)
        emf, i_end, i_mean, sense, supply_e, t_j, t_c = buf[4], buf[5], buf[6], buf[7], buf[8], buf[9], buf[10]
        shutdown, uvlo, fast = bbuf[0], bbuf[1], bbuf[2]
        oc_off = state.overcurrent_off_remaining_s.copy()
        trips = state.overcurrent_trip_count.copy()
        tripped = np.zeros(self.n, bool)
        self._scalar_fallback(np.flatnonzero(~fast), state, state.motor_current_a, duty, dir_high,
                              brake_high, supply_v, emf, dt_s, i_end, i_mean, sense, supply_e, t_j,
                              t_c, shutdown, uvlo, oc_off, trips, tripped)
        kern.mechanics(state.stick_anchor_m, self._P, self._PI, buf, bbuf)
        state.motor_current_a[:] = i_end
        state.junction_temperature_c[:] = t_j
        state.case_temperature_c[:] = t_c
        state.thermal_shutdown[:] = shutdown
        state.undervoltage_lockout[:] = uvlo
        state.overcurrent_off_remaining_s[:] = oc_off
        state.overcurrent_trip_count[:] = trips
        state.stick_anchor_m[:] = buf[15]

    def _scalar_fallback(self, slow, state, i0, duty, dir_b, brake, vs, emf, dt_s, i_end, i_mean,
                         sense, supply_e, t_j, t_c, shutdown, uvlo, oc_off, trips, tripped):
        for k in slow:  # rare path: the scalar reference, element by element
            bs = Lmd18200State(
                junction_temperature_c=float(state.junction_temperature_c[k]),
                case_temperature_c=float(state.case_temperature_c[k]),
                thermal_shutdown=bool(state.thermal_shutdown[k]),
                undervoltage_lockout=bool(state.undervoltage_lockout[k]),
                overcurrent_off_remaining_s=float(state.overcurrent_off_remaining_s[k]),
                overcurrent_trip_count=int(state.overcurrent_trip_count[k]))
            ns, out = bridge_step(self.params[k].bridge, bs, float(i0[k]), float(duty[k]),
                                  bool(dir_b[k]), bool(brake[k]), float(vs[k]),
                                  float(self._r_m[k]), float(self._l[k]), float(emf[k]), dt_s)
            i_end[k] = out.current_end_a
            i_mean[k] = out.current_mean_a
            sense[k] = out.sense_current_a
            supply_e[k] = out.supply_energy_j
            t_j[k] = ns.junction_temperature_c
            t_c[k] = ns.case_temperature_c
            shutdown[k] = ns.thermal_shutdown
            uvlo[k] = ns.undervoltage_lockout
            oc_off[k] = ns.overcurrent_off_remaining_s
            trips[k] = ns.overcurrent_trip_count
            tripped[k] = out.overcurrent_tripped

    def _step_numba(self, state, duty, dir_b, brake, vs, theta, omega, dt_s):
        kern = self._kernels
        n = self.n
        buf = np.empty((16, n))
        bbuf = np.empty((4, n), bool)
        i0 = state.motor_current_a
        kern.electrical(duty, dir_b, brake, vs, theta, omega, dt_s, i0,
                        state.junction_temperature_c, state.case_temperature_c,
                        state.thermal_shutdown, state.undervoltage_lockout,
                        state.overcurrent_off_remaining_s, self._P, self._PI, self._S, buf, bbuf)
        x, jac, v, ms, emf, i_end, i_mean, sense, supply_e, t_j, t_c, torque, force, fm, dry, \
            anchor = buf
        shutdown, uvlo, fast, holding = bbuf
        oc_off = state.overcurrent_off_remaining_s.copy()
        trips = state.overcurrent_trip_count.copy()
        tripped = np.zeros(n, bool)
        slow = np.flatnonzero(~fast)
        if slow.size:
            self._scalar_fallback(slow, state, i0, duty, dir_b, brake, vs, emf, dt_s, i_end,
                                  i_mean, sense, supply_e, t_j, t_c, shutdown, uvlo, oc_off,
                                  trips, tripped)
        kern.mechanics(state.stick_anchor_m, self._P, self._PI, buf, bbuf)
        new_state = BankState(
            motor_current_a=i_end, junction_temperature_c=t_j, case_temperature_c=t_c,
            thermal_shutdown=shutdown, undervoltage_lockout=uvlo,
            overcurrent_off_remaining_s=oc_off, overcurrent_trip_count=trips,
            stick_anchor_m=anchor)
        out = BankOutput(
            joint_torque_nm=torque, screw_force_n=force, motor_force_n=fm, dry_friction_n=dry,
            jacobian_m_per_rad=jac, holding=holding, motor_current_a=i_mean,
            motor_current_end_a=i_end, motor_speed_rad_s=ms, sense_current_a=sense,
            junction_temperature_c=t_j, thermal_flag=t_j >= self._t_flag, thermal_shutdown=shutdown,
            overcurrent_tripped=tripped, undervoltage_lockout=uvlo, supply_energy_j=supply_e,
            scalar_fallbacks=int(slow.size))
        return new_state, out
