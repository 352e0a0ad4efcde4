"""Parameters of the paper's one-leg posture model (Wahde, Pettersson et al. 2002, §3.1).

All values are the paper's where the paper gives one; the rest (fall thresholds, perturbation
frequency range, initial posture) are our choices and say so. Derived values (inertias, static
compression, the flat parameter vector for the numba kernel) are properties, not stored fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Positions of the flat kernel parameter vector (PostureParams.kernel_params).
KP_FOOT_MASS = 0
KP_LEG_MASS = 1
KP_LEG_LENGTH = 2
KP_GRAVITY = 3
KP_SPRING = 4
KP_DAMPER = 5
KP_HALF_LENGTH = 6
KP_HALF_WIDTH = 7
KP_FOOT_INERTIA_X = 8
KP_FOOT_INERTIA_Y = 9
KP_DT = 10
KP_LEG_FALL = 11
KP_FOOT_FALL = 12
KP_FOOT_FIXED = 13
KERNEL_PARAMS_SIZE = 14


@dataclass(frozen=True)
class PostureParams:
    """The posture experiment of §3.1 (Fig. 4), SI units in every field name."""

    # Foot plate, §3.1 "the dimensions of the foot plate were 0.3 m (length) and 0.1 m (width).
    # The weight of the foot plate was set to 1 kg". Length along x, width along y.
    foot_length_m: float = 0.3
    foot_width_m: float = 0.1
    foot_mass_kg: float = 1.0
    # Leg: massless pole with a point mass, §3.1 "weight and length of the leg ... 5 kg and 0.80 m".
    leg_mass_kg: float = 5.0
    leg_length_m: float = 0.8
    # Corner spring-dampers, eq. 3: "spring constants and damping coefficients were 1000 N/m and
    # 50 Ns/m". Unilateral: negative forces are set to zero.
    spring_stiffness_n_per_m: float = 1000.0
    damper_coefficient_n_s_per_m: float = 50.0
    gravity_m_s2: float = 9.81
    # Integrator step (semi-implicit Euler). 1 ms is stable, 5 ms is not (docs/posture_model.md).
    dt_s: float = 1e-3
    # Fall detection (our choice): a leg angle (about x or y, from vertical) or a foot angle
    # (roll or pitch) beyond these. Per axis: no extra trigonometry in the step.
    leg_fall_angle_rad: float = math.radians(45.0)
    foot_fall_angle_rad: float = math.radians(15.0)
    # Perturbations, eq. 4-5: eps = alpha cos(beta t) + gamma sin(delta sqrt(2) t) per axis,
    # "of order 1 Nm". alpha, gamma uniform in [-max, max]; beta, delta uniform in [min, max].
    perturbation_amplitude_max_nm: float = 1.0
    perturbation_frequency_min_rad_s: float = 0.5
    perturbation_frequency_max_rad_s: float = 5.0
    # Desired posture, §3.1: "a 10 degree rotation around the y-axis". Default initial state.
    target_leg_angles_rad: tuple[float, float] = (0.0, math.radians(10.0))
    # Test/analysis switch: hold the foot plate still (no heave, roll or pitch).
    foot_fixed: bool = False

    def __post_init__(self) -> None:
        positive = (
            "foot_length_m", "foot_width_m", "foot_mass_kg", "leg_mass_kg", "leg_length_m",
            "spring_stiffness_n_per_m", "dt_s", "leg_fall_angle_rad", "foot_fall_angle_rad",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")
        non_negative = (
            "damper_coefficient_n_s_per_m", "gravity_m_s2", "perturbation_amplitude_max_nm",
            "perturbation_frequency_min_rad_s",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")
        fmax = self.perturbation_frequency_max_rad_s
        if not (math.isfinite(fmax) and fmax >= self.perturbation_frequency_min_rad_s):
            raise ValueError(
                "perturbation_frequency_max_rad_s must be finite and >= "
                f"perturbation_frequency_min_rad_s, got {fmax!r}"
            )
        if self.leg_fall_angle_rad >= math.pi / 2:
            raise ValueError(
                f"leg_fall_angle_rad must be below pi/2 (gimbal limit), got {self.leg_fall_angle_rad!r}"
            )
        target = tuple(self.target_leg_angles_rad)
        if len(target) != 2 or not all(math.isfinite(v) for v in target):
            raise ValueError(f"target_leg_angles_rad must be two finite angles, got {target!r}")

    # --- derived values -------------------------------------------------------------------
    @property
    def total_mass_kg(self) -> float:
        return self.foot_mass_kg + self.leg_mass_kg

    @property
    def foot_inertia_x_kg_m2(self) -> float:
        """Thin rectangular plate about its x axis (roll): m w^2 / 12."""
        return self.foot_mass_kg * self.foot_width_m**2 / 12.0

    @property
    def foot_inertia_y_kg_m2(self) -> float:
        """Thin rectangular plate about its y axis (pitch): m l^2 / 12."""
        return self.foot_mass_kg * self.foot_length_m**2 / 12.0

    @property
    def corner_positions_m(self) -> np.ndarray:
        """(4, 2) corner (x, y) in the foot frame, counter-clockwise from (+x, +y): quadrants I-IV."""
        hl, hw = self.foot_length_m / 2.0, self.foot_width_m / 2.0
        return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])

    @property
    def static_compression_m(self) -> float:
        """Spring compression with the leg upright at rest: (m_foot + m_leg) g / (4 k)."""
        return self.total_mass_kg * self.gravity_m_s2 / (4.0 * self.spring_stiffness_n_per_m)

    @property
    def heave_natural_frequency_rad_s(self) -> float:
        """Undamped vertical natural frequency with the leg upright: sqrt(4 k / (m_foot + m_leg))."""
        return math.sqrt(4.0 * self.spring_stiffness_n_per_m / self.total_mass_kg)

    @property
    def fall_rate_s(self) -> float:
        """Small-angle divergence rate of the inverted pendulum on a held foot: sqrt(g / L)."""
        return math.sqrt(self.gravity_m_s2 / self.leg_length_m)

    @property
    def kernel_params(self) -> np.ndarray:
        """Flat float64 vector for `posture_step_inplace` (positions KP_* in this module)."""
        out = np.zeros(KERNEL_PARAMS_SIZE)
        out[KP_FOOT_MASS] = self.foot_mass_kg
        out[KP_LEG_MASS] = self.leg_mass_kg
        out[KP_LEG_LENGTH] = self.leg_length_m
        out[KP_GRAVITY] = self.gravity_m_s2
        out[KP_SPRING] = self.spring_stiffness_n_per_m
        out[KP_DAMPER] = self.damper_coefficient_n_s_per_m
        out[KP_HALF_LENGTH] = self.foot_length_m / 2.0
        out[KP_HALF_WIDTH] = self.foot_width_m / 2.0
        out[KP_FOOT_INERTIA_X] = self.foot_inertia_x_kg_m2
        out[KP_FOOT_INERTIA_Y] = self.foot_inertia_y_kg_m2
        out[KP_DT] = self.dt_s
        out[KP_LEG_FALL] = self.leg_fall_angle_rad
        out[KP_FOOT_FALL] = self.foot_fall_angle_rad
        out[KP_FOOT_FIXED] = 1.0 if self.foot_fixed else 0.0
        return out
