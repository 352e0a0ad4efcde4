"""Gearbox, lead screw with a plastic nut, and slide-bearing friction.

Lead screw (Shigley's Mechanical Engineering Design, "Power screws", eqs. 8-1..8-4 with the
thread-angle correction 8-5/8-6):

    lead angle        lambda = atan(l / (pi d_m))
    friction          mu' = mu / cos(alpha)         (alpha = 15 deg for a trapezoidal/Acme thread)
    raise torque      T_R = F d_m/2 (l + pi mu' d_m) / (pi d_m - mu' l)
    lower torque      T_L = F d_m/2 (pi mu' d_m - l) / (pi d_m + mu' l)
    forward eff.      eta_f = F l / (2 pi T_R) = tan(lambda) / tan(lambda + phi')
    back-drive eff.   eta_b = tan(lambda - phi') / tan(lambda)
    self-locking      mu' >= tan(lambda)   <=>   T_L >= 0   <=>   eta_b <= 0

with phi' = atan(mu'). A plastic (acetal/PTFE) nut on steel has mu ~ 0.08-0.15, so a Tr10x2 screw
is self-locking with eta_f ~ 0.3-0.46 (Shigley's Mechanical Engineering Design, power screws). Collar friction is not modelled: the screw is
carried on rolling bearings at its ends.

Slide bearings (Teflon coated, the paper §2.1-2.2): Coulomb + viscous + Stribeck friction,
F(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2) + b |v|, low static friction (F_s close to F_c).
"""

from __future__ import annotations

import math
from functools import cached_property
from dataclasses import dataclass

__all__ = ["GearboxParams", "LeadScrewParams", "SlideFrictionParams"]


def _positive(obj, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class GearboxParams:
    """Planetary gearhead. Default: maxon GP 26 A-class single stage, 4.4:1, max. efficiency 0.9."""

    ratio: float = 4.4  # motor revolutions per output revolution
    efficiency: float = 0.9  # maxon catalog, 1-stage planetary (same both directions, assumed)
    inertia_at_input_kgm2: float = 0.05e-6  # maxon GP 26 A 1-stage mass inertia ~0.5 g cm^2

    def __post_init__(self) -> None:
        _positive(self, "ratio", "inertia_at_input_kgm2")
        if not (0.0 < self.efficiency <= 1.0):
            raise ValueError(f"efficiency must be in (0, 1], got {self.efficiency!r}")


@dataclass(frozen=True)
class LeadScrewParams:
    """Trapezoidal lead screw with a plastic nut. Default: Tr10x2, single start, acetal nut."""

    major_diameter_m: float = 0.010  # Tr10x2 (ISO 2904)
    pitch_m: float = 0.002
    starts: int = 1
    thread_half_angle_rad: float = math.radians(15.0)  # ISO trapezoidal, 30 deg included
    nut_friction_coefficient: float = 0.10  # acetal/PTFE nut on steel: 0.08-0.15 (Shigley, power screws)
    screw_inertia_kgm2: float = 5.0e-7  # steel rod d 10 mm x 0.1 m: m r^2/2 = 0.062 kg x 2.5e-5 / 2
    nut_carriage_mass_kg: float = 0.05  # nut + slide carriage

    def __post_init__(self) -> None:
        _positive(self, "major_diameter_m", "pitch_m", "nut_carriage_mass_kg", "screw_inertia_kgm2")
        if not (isinstance(self.starts, int) and self.starts >= 1):
            raise ValueError(f"starts must be a positive integer, got {self.starts!r}")
        if not (0.0 <= self.thread_half_angle_rad < math.pi / 2):
            raise ValueError(f"thread_half_angle_rad must be in [0, pi/2), got {self.thread_half_angle_rad!r}")
        if not (0.0 <= self.nut_friction_coefficient < 1.0):
            raise ValueError(f"nut_friction_coefficient must be in [0, 1), got {self.nut_friction_coefficient!r}")
        if self.pitch_m >= self.major_diameter_m:
            raise ValueError("pitch_m must be smaller than major_diameter_m")

    @cached_property  # derived once per frozen instance
    def lead_m(self) -> float:
        return self.pitch_m * self.starts

    @cached_property  # derived once per frozen instance
    def mean_diameter_m(self) -> float:
        return self.major_diameter_m - 0.5 * self.pitch_m  # Shigley: d_m = d - p/2

    @cached_property  # derived once per frozen instance
    def lead_angle_rad(self) -> float:
        return math.atan(self.lead_m / (math.pi * self.mean_diameter_m))

    @cached_property  # derived once per frozen instance
    def effective_friction_coefficient(self) -> float:
        return self.nut_friction_coefficient / math.cos(self.thread_half_angle_rad)

    @cached_property  # derived once per frozen instance
    def friction_angle_rad(self) -> float:
        return math.atan(self.effective_friction_coefficient)

    @cached_property  # derived once per frozen instance
    def radians_per_metre(self) -> float:
        """Screw rotation per nut travel, 2 pi / l."""
        return 2.0 * math.pi / self.lead_m

    @cached_property  # derived once per frozen instance
    def is_self_locking(self) -> bool:
        # Shigley: self-locking when pi mu' d_m >= l, i.e. mu' >= tan(lambda)
        return self.effective_friction_coefficient >= math.tan(self.lead_angle_rad)

    @cached_property  # derived once per frozen instance
    def forward_efficiency(self) -> float:
        lam = self.lead_angle_rad
        return math.tan(lam) / math.tan(lam + self.friction_angle_rad)

    @cached_property  # derived once per frozen instance
    def back_drive_efficiency(self) -> float:
        """tan(lambda - phi') / tan(lambda); <= 0 means the screw cannot be back-driven."""
        lam = self.lead_angle_rad
        return math.tan(lam - self.friction_angle_rad) / math.tan(lam)

    def raise_torque_nm(self, axial_load_n: float) -> float:
        """Torque to move the nut against `axial_load_n` (Shigley T_R)."""
        dm, lead, mu = self.mean_diameter_m, self.lead_m, self.effective_friction_coefficient
        return axial_load_n * dm / 2.0 * (lead + math.pi * mu * dm) / (math.pi * dm - mu * lead)

    def lower_torque_nm(self, axial_load_n: float) -> float:
        """Torque to move the nut with `axial_load_n` (Shigley T_L; negative: the load back-drives)."""
        dm, lead, mu = self.mean_diameter_m, self.lead_m, self.effective_friction_coefficient
        return axial_load_n * dm / 2.0 * (math.pi * mu * dm - lead) / (math.pi * dm + mu * lead)


@dataclass(frozen=True)
class SlideFrictionParams:
    """Teflon-coated slide bearing friction, referred to the nut (axial force, N).

    Defaults are an assumption: PTFE on steel mu ~ 0.04-0.1 with static ~ kinetic (its known low
    stick-slip), on a bearing preload of ~40 N -> F_c 2 N, F_s 2.4 N.
    """

    coulomb_force_n: float = 2.0
    static_force_n: float = 2.4
    stribeck_velocity_m_s: float = 1.0e-3
    viscous_n_s_per_m: float = 20.0

    def __post_init__(self) -> None:
        _positive(self, "stribeck_velocity_m_s")
        for name in ("coulomb_force_n", "static_force_n", "viscous_n_s_per_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0 and finite, got {value!r}")
        if self.static_force_n < self.coulomb_force_n:
            raise ValueError("static_force_n must be >= coulomb_force_n")

    def dry_friction_n(self, speed_m_s: float) -> float:
        """Coulomb + Stribeck level at |v| (the static level at rest)."""
        x = speed_m_s / self.stribeck_velocity_m_s
        return self.coulomb_force_n + (self.static_force_n - self.coulomb_force_n) * math.exp(-x * x)
