"""Joint test stand: one lead-screw actuator against an inertia, a gravity load and a spring.

The drive chain (pdu_model.actuator) without the whole robot: a rigid lever carrying a point mass
m at distance L, an extra inertia, an optional torsion spring, joint viscous friction and end
stops. Joint equation:

    (J_load + m L^2 + J_reflected(theta)) d omega/dt =
        tau_actuator - m g L sin(theta - theta_hang) - k_s (theta - theta_s) - b omega
        + tau_stop(theta, omega) + tau_external

Integrator: semi-implicit (symplectic) Euler, omega first, then theta with the new omega. The
velocity update is `pdu_model.actuator.rigid_joint_step`: motor side and load side of the screw
move together, the thread friction (load dependent, flank dependent, self-locking) and the slide
friction are solved implicitly with the viscous terms, so sticking and self-locking are exact at
any step. The step is meant to be the actuator's electrical sub-step (e.g. 1/8 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pdu_model.actuator import (ActuatorOutput, ActuatorState, LeadScrewActuatorParams,
                                actuator_step, rigid_joint_step)
from pdu_model.linkage import EndStopParams, end_stop_torque_nm

__all__ = ["TestStandParams", "TestStandState", "TestStandOutput", "stand_step", "TestStand"]


@dataclass(frozen=True)
class TestStandParams:
    __test__ = False  # not a pytest class

    actuator: LeadScrewActuatorParams = field(default_factory=LeadScrewActuatorParams)
    load_inertia_kgm2: float = 0.02  # lever and fixtures about the joint axis
    load_mass_kg: float = 2.0
    load_lever_m: float = 0.25
    hanging_angle_rad: float = -math.pi / 2  # joint angle at which the mass hangs straight down
    gravity_m_s2: float = 9.81
    spring_stiffness_nm_per_rad: float = 0.0  # 0: no spring
    spring_rest_angle_rad: float = 0.0
    joint_viscous_nms_per_rad: float = 0.05
    end_stops: EndStopParams = field(default_factory=EndStopParams)

    def __post_init__(self) -> None:
        for name in ("load_inertia_kgm2", "load_mass_kg", "load_lever_m", "gravity_m_s2",
                     "spring_stiffness_nm_per_rad", "joint_viscous_nms_per_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0 and finite, got {value!r}")
        lo, hi = self.actuator.linkage.joint_range_rad
        if not (lo < self.end_stops.lower_rad and self.end_stops.upper_rad < hi):
            raise ValueError("end_stops must lie inside the linkage's joint range")

    def gravity_torque_nm(self, theta_rad: float) -> float:
        return -self.load_mass_kg * self.gravity_m_s2 * self.load_lever_m * math.sin(
            theta_rad - self.hanging_angle_rad)

    def spring_torque_nm(self, theta_rad: float) -> float:
        return -self.spring_stiffness_nm_per_rad * (theta_rad - self.spring_rest_angle_rad)

    @property
    def load_side_inertia_kgm2(self) -> float:
        """The stand's own inertia about the joint (the actuator adds its reflected inertia)."""
        return self.load_inertia_kgm2 + self.load_mass_kg * self.load_lever_m ** 2

    def joint_inertia_kgm2(self, theta_rad: float) -> float:
        """Load inertia plus the actuator's reflected inertia."""
        return self.load_side_inertia_kgm2 + self.actuator.reflected_inertia_kgm2(theta_rad)


@dataclass(frozen=True)
class TestStandState:
    __test__ = False  # not a pytest class

    theta_rad: float = 0.0
    omega_rad_s: float = 0.0
    actuator: ActuatorState = field(default_factory=ActuatorState)

    @classmethod
    def initial(cls, params: TestStandParams, theta_rad: float = 0.0) -> "TestStandState":
        return cls(theta_rad=theta_rad, actuator=ActuatorState.initial(params.actuator))


@dataclass(frozen=True, slots=True)
class TestStandOutput:
    __test__ = False  # not a pytest class

    theta_rad: float
    omega_rad_s: float
    actuator_torque_nm: float  # torque the actuator actually exerted this step
    gravity_torque_nm: float
    end_stop_torque_nm: float
    stuck: bool  # the friction interval held the joint at rest
    actuator: ActuatorOutput


def stand_step(params: TestStandParams, state: TestStandState, pwm_duty: float,
                    dir_high: bool, brake_high: bool, supply_v: float, dt_s: float,
                    external_torque_nm: float = 0.0) -> tuple[TestStandState, TestStandOutput]:
    """Advance the stand by dt_s with the bridge pins held."""
    theta, omega = state.theta_rad, state.omega_rad_s
    a_state, a = actuator_step(params.actuator, state.actuator, pwm_duty, dir_high, brake_high,
                               supply_v, theta, omega, dt_s)
    tau_g = params.gravity_torque_nm(theta)
    tau_stop = end_stop_torque_nm(params.end_stops, theta, omega)
    tau_other = tau_g + params.spring_torque_nm(theta) + tau_stop + external_torque_nm
    upd = rigid_joint_step(params.actuator, a, params.load_side_inertia_kgm2, tau_other, omega,
                           dt_s, params.joint_viscous_nms_per_rad)
    omega_new, tau_act, stuck = upd.omega_rad_s, upd.actuator_torque_nm, upd.stuck
    new_state = TestStandState(theta_rad=theta + dt_s * omega_new, omega_rad_s=omega_new,
                               actuator=a_state)
    return new_state, TestStandOutput(
        theta_rad=new_state.theta_rad, omega_rad_s=omega_new, actuator_torque_nm=tau_act,
        gravity_torque_nm=tau_g, end_stop_torque_nm=tau_stop, stuck=stuck, actuator=a)


class TestStand:
    """Object face over `stand_step` holding params and state."""

    __test__ = False  # not a pytest class

    def __init__(self, params: TestStandParams | None = None, theta_rad: float = 0.0) -> None:
        self.params = params if params is not None else TestStandParams()
        self.state = TestStandState.initial(self.params, theta_rad)

    def step(self, pwm_duty: float, dir_high: bool, brake_high: bool, supply_v: float,
             dt_s: float, external_torque_nm: float = 0.0) -> TestStandOutput:
        self.state, out = stand_step(self.params, self.state, pwm_duty, dir_high,
                                          brake_high, supply_v, dt_s, external_torque_nm)
        return out
