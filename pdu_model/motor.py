"""Brushed DC motor: constants and the exact solution of its RL winding over one sub-step.

Armature equation (any DC-motor text, e.g. maxon "Formulae" handbook):

    L di/dt = v - R i - k_e w,        tau = k_t i,        k_e = k_t  (SI units)

Over a sub-step the terminal voltage v and the back-EMF k_e w are held constant (the rotor's
mechanical time constant is milliseconds, the electrical one L/R ~ 0.1-0.3 ms), so the winding is
a first-order linear ODE whose solution is exact for any step length:

    i(t) = i_inf + (i0 - i_inf) exp(-t/tau_e),    i_inf = (v - e)/R,  tau_e = L/R

`rl_step` returns the end current together with the exact integrals of i and i^2 over the step,
which the bridge needs for charge, energy and I^2 R heat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DCMotorParams", "rl_step", "rl_step_array", "rl_crossing_time_s"]


@dataclass(frozen=True)
class DCMotorParams:
    """Constants of a brushed DC motor. Defaults: maxon RE25 20 W, 24 V winding (maxon catalogue data sheet)."""

    winding_resistance_ohm: float = 2.32  # maxon RE25 24 V winding, terminal resistance
    winding_inductance_h: float = 0.24e-3  # maxon RE25, terminal inductance
    torque_constant_nm_per_a: float = 23.4e-3  # maxon RE25, torque constant
    rotor_inertia_kgm2: float = 1.03e-6  # maxon RE25, 10.3 g cm^2

    def __post_init__(self) -> None:
        for name in ("winding_resistance_ohm", "winding_inductance_h",
                     "torque_constant_nm_per_a", "rotor_inertia_kgm2"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @classmethod
    def re25(cls) -> "DCMotorParams":
        """maxon RE25 20 W, 24 V winding: R 2.32 ohm, L 0.24 mH, kt 23.4 mNm/A, 10.3 g cm^2."""
        return cls()

    @classmethod
    def re35(cls) -> "DCMotorParams":
        """maxon RE35 90 W, 30 V winding: R 1.2 ohm, L 0.34 mH, kt 38.9 mNm/A, 68.1 g cm^2."""
        return cls(winding_resistance_ohm=1.2, winding_inductance_h=0.34e-3,
                   torque_constant_nm_per_a=38.9e-3, rotor_inertia_kgm2=6.81e-6)

    @property
    def back_emf_constant_v_s_per_rad(self) -> float:
        """k_e = k_t in SI units (energy conservation in the air gap)."""
        return self.torque_constant_nm_per_a

    @property
    def electrical_time_constant_s(self) -> float:
        return self.winding_inductance_h / self.winding_resistance_ohm

    def back_emf_v(self, rotor_speed_rad_s: float) -> float:
        return self.torque_constant_nm_per_a * rotor_speed_rad_s

    def stall_current_a(self, terminal_voltage_v: float) -> float:
        return terminal_voltage_v / self.winding_resistance_ohm

    def no_load_speed_rad_s(self, terminal_voltage_v: float) -> float:
        return terminal_voltage_v / self.torque_constant_nm_per_a


def rl_step(i0_a: float, source_v: float, resistance_ohm: float, inductance_h: float,
            dt_s: float) -> tuple[float, float, float]:
    """Exact solution of L di/dt = source_v - R i over dt_s (source_v already includes -EMF).

    Returns (i_end, integral i dt, integral i^2 dt). Scalar, `math` only (fast path).
    """
    if dt_s <= 0.0:
        return i0_a, 0.0, 0.0
    tau = inductance_h / resistance_ohm
    i_inf = source_v / resistance_ohm
    d = i0_a - i_inf
    x = dt_s / tau
    e1 = math.exp(-x)
    one_m_e1 = -math.expm1(-x)  # 1 - exp(-x), accurate for small x
    one_m_e2 = -math.expm1(-2.0 * x)
    i_end = i_inf + d * e1
    q = i_inf * dt_s + d * tau * one_m_e1
    q2 = i_inf * i_inf * dt_s + 2.0 * i_inf * d * tau * one_m_e1 + d * d * 0.5 * tau * one_m_e2
    return i_end, q, max(q2, 0.0)


def rl_step_array(i0_a, source_v, resistance_ohm, inductance_h, dt_s):
    """Vectorised `rl_step` (numpy arrays broadcast together; dt_s may be an array, >= 0)."""
    tau = inductance_h / resistance_ohm
    i_inf = source_v / resistance_ohm
    d = i0_a - i_inf
    x = dt_s / tau
    one_m_e1 = -np.expm1(-x)
    one_m_e2 = -np.expm1(-2.0 * x)
    i_end = i_inf + d * (1.0 - one_m_e1)
    q = i_inf * dt_s + d * tau * one_m_e1
    q2 = i_inf * i_inf * dt_s + 2.0 * i_inf * d * tau * one_m_e1 + d * d * 0.5 * tau * one_m_e2
    return i_end, q, np.maximum(q2, 0.0)


def rl_crossing_time_s(i0_a: float, source_v: float, resistance_ohm: float, inductance_h: float,
                       level_a: float) -> float:
    """Time at which the RL current starting at i0 reaches `level_a` (inf if it never does)."""
    i_inf = source_v / resistance_ohm
    num = level_a - i_inf
    den = i0_a - i_inf
    if den == 0.0:
        return math.inf
    ratio = num / den
    if not (0.0 < ratio <= 1.0):
        return math.inf
    return -(inductance_h / resistance_ohm) * math.log(ratio)
