"""Screw-to-joint geometry: the lever triangle, the differential pair, and end stops.

Lever linkage (a triangle). The screw housing swings on a fixed pivot P at distance d from the
joint axis O; the nut drives a lever arm of length r, fixed to the joint, at point A. With
phi = theta + phi_0 the angle between OP and OA, the law of cosines gives the screw length

    x(theta) = sqrt(d^2 + r^2 - 2 d r cos(phi))

and the Jacobian (virtual work: tau dtheta = F dx)

    dx/dtheta = d r sin(phi) / x,        tau = F dx/dtheta,        v = dx/dtheta * omega.

The inverse is phi = acos((d^2 + r^2 - x^2) / (2 d r)) on the branch phi in (0, pi).

Differential pair (foot, leg sagittal/frontal; docs/biped_model.md): two screws on one joint pair,
x1 = a theta_p + b theta_r, x2 = a theta_p - b theta_r (about their nominal lengths), so
tau_p = a (F1 + F2), tau_r = b (F1 - F2).

End stops: unilateral spring-damper contacts that only push back into the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LeverLinkageParams", "DifferentialPairParams", "EndStopParams", "end_stop_torque_nm"]


@dataclass(frozen=True)
class LeverLinkageParams:
    """Lever triangle. Default: pivot 150 mm from the joint, 50 mm lever, right angle at theta=0."""

    pivot_distance_m: float = 0.150  # d = |OP|
    lever_arm_m: float = 0.050  # r = |OA|
    angle_offset_rad: float = math.pi / 2  # phi_0: angle POA at theta = 0

    def __post_init__(self) -> None:
        for name in ("pivot_distance_m", "lever_arm_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not (0.0 < self.angle_offset_rad < math.pi):
            raise ValueError(f"angle_offset_rad must be in (0, pi), got {self.angle_offset_rad!r}")

    @property
    def joint_range_rad(self) -> tuple[float, float]:
        """Angles for which the triangle is proper (phi in (0, pi))."""
        return (-self.angle_offset_rad, math.pi - self.angle_offset_rad)

    def screw_length_m(self, theta_rad: float) -> float:
        d, r = self.pivot_distance_m, self.lever_arm_m
        return math.sqrt(d * d + r * r - 2.0 * d * r * math.cos(theta_rad + self.angle_offset_rad))

    def jacobian_m_per_rad(self, theta_rad: float) -> float:
        """dx/dtheta: screw extension per joint radian, also the lever for tau = F dx/dtheta."""
        d, r = self.pivot_distance_m, self.lever_arm_m
        phi = theta_rad + self.angle_offset_rad
        x = math.sqrt(d * d + r * r - 2.0 * d * r * math.cos(phi))
        return d * r * math.sin(phi) / x

    def joint_angle_rad(self, screw_length_m: float) -> float:
        d, r = self.pivot_distance_m, self.lever_arm_m
        if not (abs(d - r) < screw_length_m < d + r):
            raise ValueError(f"screw_length_m must be in ({abs(d - r)}, {d + r}), got {screw_length_m!r}")
        c = (d * d + r * r - screw_length_m * screw_length_m) / (2.0 * d * r)
        return math.acos(c) - self.angle_offset_rad

    # numpy versions for banks of actuators -------------------------------------------------
    def screw_length_array_m(self, theta_rad):
        d, r = self.pivot_distance_m, self.lever_arm_m
        return np.sqrt(d * d + r * r - 2.0 * d * r * np.cos(theta_rad + self.angle_offset_rad))

    def jacobian_array_m_per_rad(self, theta_rad):
        d, r = self.pivot_distance_m, self.lever_arm_m
        phi = theta_rad + self.angle_offset_rad
        return d * r * np.sin(phi) / np.sqrt(d * d + r * r - 2.0 * d * r * np.cos(phi))


@dataclass(frozen=True)
class DifferentialPairParams:
    """Two screws driving pitch and roll: x1 = a theta_p + b theta_r, x2 = a theta_p - b theta_r."""

    pitch_lever_m: float = 0.047  # a: ~ the lever Jacobian of the default triangle
    roll_offset_m: float = 0.030  # b: half the lateral spacing of the two screw attachments
    nominal_length_m: float = 0.158  # screw length at theta_p = theta_r = 0

    def __post_init__(self) -> None:
        for name in ("pitch_lever_m", "roll_offset_m", "nominal_length_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")

    def screw_lengths_m(self, pitch_rad: float, roll_rad: float) -> tuple[float, float]:
        a, b, x0 = self.pitch_lever_m, self.roll_offset_m, self.nominal_length_m
        return x0 + a * pitch_rad + b * roll_rad, x0 + a * pitch_rad - b * roll_rad

    def screw_velocities_m_s(self, pitch_rate: float, roll_rate: float) -> tuple[float, float]:
        a, b = self.pitch_lever_m, self.roll_offset_m
        return a * pitch_rate + b * roll_rate, a * pitch_rate - b * roll_rate

    def joint_angles_rad(self, x1_m: float, x2_m: float) -> tuple[float, float]:
        a, b, x0 = self.pitch_lever_m, self.roll_offset_m, self.nominal_length_m
        return ((x1_m + x2_m - 2.0 * x0) / (2.0 * a), (x1_m - x2_m) / (2.0 * b))

    def joint_torques_nm(self, f1_n: float, f2_n: float) -> tuple[float, float]:
        """tau_p = a (F1 + F2), tau_r = b (F1 - F2): the transpose of the Jacobian."""
        return self.pitch_lever_m * (f1_n + f2_n), self.roll_offset_m * (f1_n - f2_n)

    def reflected_inertia_kgm2(self, screw_mass_kg: float) -> np.ndarray:
        """J^T diag(m, m) J for two identical screws of equivalent mass m at the nut: (2, 2)."""
        a, b = self.pitch_lever_m, self.roll_offset_m
        return np.array([[2.0 * a * a * screw_mass_kg, 0.0], [0.0, 2.0 * b * b * screw_mass_kg]])


@dataclass(frozen=True)
class EndStopParams:
    """Unilateral joint end stops (rubber buffers): stiffness and damping while in contact."""

    lower_rad: float = math.radians(-30.0)
    upper_rad: float = math.radians(30.0)
    stiffness_nm_per_rad: float = 2000.0
    damping_nms_per_rad: float = 20.0

    def __post_init__(self) -> None:
        if not (self.lower_rad < self.upper_rad):
            raise ValueError("lower_rad must be < upper_rad")
        if self.stiffness_nm_per_rad < 0 or self.damping_nms_per_rad < 0:
            raise ValueError("stiffness_nm_per_rad and damping_nms_per_rad must be >= 0")


def end_stop_torque_nm(params: EndStopParams, theta_rad: float, omega_rad_s: float) -> float:
    """Contact torque of the end stops: k * penetration + c * penetration rate, never pulling."""
    if theta_rad > params.upper_rad:
        tau = -params.stiffness_nm_per_rad * (theta_rad - params.upper_rad) \
            - params.damping_nms_per_rad * omega_rad_s
        return min(tau, 0.0)
    if theta_rad < params.lower_rad:
        tau = params.stiffness_nm_per_rad * (params.lower_rad - theta_rad) \
            - params.damping_nms_per_rad * omega_rad_s
        return max(tau, 0.0)
    return 0.0
