"""A lead-screw joint actuator: LMD18200 -> DC motor -> gearbox -> lead screw -> lever -> joint.

The plant owns the joint dynamics; the actuator is a rigid transmission. Each sub-step it takes
the bridge pins, the supply voltage and the present joint angle and velocity, and returns what it
exerts on the joint.

Kinematics (rigid): screw velocity v = (dx/dtheta) omega, motor speed w_m = N (2 pi / l) v, so the
back-EMF follows from the joint velocity. The motor, gear and screw inertias are reflected to the
joint (`reflected_inertia_kgm2`); the plant adds them to its own joint inertia. Lumping them on the
joint side means the rotor's inertial torque is not passed through the screw's efficiency (a small
error during hard accelerations) and dJ/dtheta omega^2 / 2 is neglected.

Friction and self-locking in a rigid transmission
------------------------------------------------
The screw's friction is proportional to the force it transmits, so it is not a fixed Coulomb force.
With the motor side massless (its inertia already reflected to the joint), the transmitted force
only depends on the motor's ideal nut force F_m = k_t i N 2 pi / l and on the direction of motion:

  screw moving +:  F = eta_f F_m           if F_m > 0   (motor drives the load)
                   F = F_m / eta_b         if F_m <= 0 and eta_b > 0   (load back-drives)
                   impossible (F -> -inf)  if F_m <= 0 and eta_b <= 0  (self-locking)
  screw moving -:  mirror image;          at rest: any F between the two.

with eta_f, eta_b the products of the gearbox and screw efficiencies (Shigley, see transmission.py).
The slide-bearing friction (Coulomb + Stribeck, static level at rest) widens this interval. So the
actuator is a set-valued friction element [F_pos, F_neg], F_pos <= F_neg, in the spirit of Karnopp's
model: the exact answer needs the other forces on the joint, which only the plant knows. Two ways
to use it, both stable at a fixed step:

1. Plants that resolve friction implicitly (sim/test_stand.py) read `torque_if_moving_positive_nm`
   / `torque_if_moving_negative_nm` (joint-referred ends of the interval, possibly +-inf) and solve
   the velocity update exactly: v+ = w + dt (tau_other + tau_pos)/J; if v+ > 0 take it, else if
   v- = w + dt (tau_other + tau_neg)/J < 0 take it, else the joint sticks (w = 0). This is
   implicit (backward Euler) Coulomb friction: unconditionally stable, exact sticking, and a
   self-locking screw never moves under any load.
2. Plants that only take a torque (sim/posture's PosturePlant) use `joint_torque_nm`: the interval
   is enforced by a reset-integrator stick spring (Haessig & Friedland 1991): an anchor x_a is kept
   in the state, the holding force is F = clip(-k (x - x_a) - c v, F_pos, F_neg), and when the clip
   is active the anchor moves so the spring never winds up. k = m_eq w_b^2, c = 2 m_eq w_b with
   m_eq the reflected mass at the nut and w_b `stick_bandwidth_rad_s`; since the plant's inertia
   is >= the reflected one, w_b * plant_step <= ~0.5 keeps this stable. Holding a load costs a
   deflection F/k (~0.02 deg for 7 Nm at the defaults), never a drift.

Viscous friction of the slides (-b v) is reported separately (`viscous_nms_per_rad`) and is
included in `joint_torque_nm`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .lmd18200 import BridgeStepOutput, Lmd18200Params, Lmd18200State, bridge_step
from .linkage import LeverLinkageParams
from .motor import DCMotorParams
from .transmission import GearboxParams, LeadScrewParams, SlideFrictionParams

__all__ = ["LeadScrewActuatorParams", "ActuatorState", "ActuatorOutput", "actuator_step",
           "LeadScrewActuator", "screw_force_interval_n"]


@dataclass(frozen=True)
class LeadScrewActuatorParams:
    bridge: Lmd18200Params = field(default_factory=Lmd18200Params)
    motor: DCMotorParams = field(default_factory=DCMotorParams)
    gearbox: GearboxParams = field(default_factory=GearboxParams)
    screw: LeadScrewParams = field(default_factory=LeadScrewParams)
    slide_friction: SlideFrictionParams = field(default_factory=SlideFrictionParams)
    linkage: LeverLinkageParams = field(default_factory=LeverLinkageParams)
    stick_bandwidth_rad_s: float = 200.0  # stick spring for torque-only plants (see module doc)
    motor_polarity: int = 1  # +1: positive current (OUT1 -> OUT2) extends the screw

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stick_bandwidth_rad_s) and self.stick_bandwidth_rad_s > 0):
            raise ValueError(f"stick_bandwidth_rad_s must be positive, got {self.stick_bandwidth_rad_s!r}")
        if self.motor_polarity not in (1, -1):
            raise ValueError(f"motor_polarity must be +1 or -1, got {self.motor_polarity!r}")

    @property
    def motor_rad_per_screw_m(self) -> float:
        """Motor rotation per metre of nut travel: N 2 pi / l."""
        return self.gearbox.ratio * self.screw.radians_per_metre

    @property
    def forward_efficiency(self) -> float:
        return self.gearbox.efficiency * self.screw.forward_efficiency

    @property
    def back_drive_efficiency(self) -> float:
        """<= 0 when the screw is self-locking (gearbox x screw)."""
        return self.gearbox.efficiency * self.screw.back_drive_efficiency

    @property
    def is_self_locking(self) -> bool:
        return self.screw.is_self_locking

    @property
    def screw_equivalent_mass_kg(self) -> float:
        """Rotor + gear + screw inertia and the nut carriage, as a mass at the nut."""
        g = self.motor_rad_per_screw_m
        s = self.screw.radians_per_metre
        return ((self.motor.rotor_inertia_kgm2 + self.gearbox.inertia_at_input_kgm2) * g * g
                + self.screw.screw_inertia_kgm2 * s * s + self.screw.nut_carriage_mass_kg)

    def reflected_inertia_kgm2(self, theta_rad: float) -> float:
        """Transmission inertia seen at the joint at angle theta: m_eq (dx/dtheta)^2."""
        j = self.linkage.jacobian_m_per_rad(theta_rad)
        return self.screw_equivalent_mass_kg * j * j

    def motor_per_joint_ratio(self, theta_rad: float) -> float:
        """Motor radians per joint radian at theta."""
        return self.motor_rad_per_screw_m * self.linkage.jacobian_m_per_rad(theta_rad)

    def joint_torque_from_current_nm(self, current_a: float, theta_rad: float) -> float:
        """Driving torque at the joint for a motor current, forward efficiency (for firmware)."""
        return (self.motor_polarity * self.motor.torque_constant_nm_per_a * current_a
                * self.motor_per_joint_ratio(theta_rad) * self.forward_efficiency)

    def no_load_joint_speed_rad_s(self, supply_v: float, theta_rad: float) -> float:
        return self.motor.no_load_speed_rad_s(supply_v) / abs(self.motor_per_joint_ratio(theta_rad))


@dataclass(frozen=True)
class ActuatorState:
    motor_current_a: float = 0.0
    bridge: Lmd18200State = field(default_factory=Lmd18200State)
    stick_anchor_m: float = math.nan  # nan: no anchor yet (set on the first step)

    @classmethod
    def initial(cls, params: LeadScrewActuatorParams) -> "ActuatorState":
        return cls(bridge=Lmd18200State.at_ambient(params.bridge))


@dataclass(frozen=True, slots=True)
class ActuatorOutput:
    joint_torque_nm: float  # single-valued torque for torque-only plants (stick spring, viscous)
    torque_if_moving_positive_nm: float  # interval ends for implicit-friction plants (may be -inf)
    torque_if_moving_negative_nm: float  # (may be +inf); viscous not included
    viscous_nms_per_rad: float  # slide viscous friction referred to the joint
    screw_force_n: float  # force on the nut behind joint_torque_nm (+ extends)
    motor_current_a: float  # mean over the sub-step
    motor_current_end_a: float
    motor_speed_rad_s: float
    sense_current_a: float  # mean current out of the LMD18200 sense pin
    junction_temperature_c: float
    thermal_flag: bool
    thermal_shutdown: bool
    overcurrent_tripped: bool
    undervoltage_lockout: bool
    bridge: BridgeStepOutput


def screw_force_interval_n(params: LeadScrewActuatorParams, motor_force_n: float,
                           screw_speed_m_s: float) -> tuple[float, float]:
    """(F if the screw moves +, F if it moves -) for an ideal motor force at the nut."""
    eta_f = params.forward_efficiency
    eta_b = params.back_drive_efficiency
    if motor_force_n > 0.0:
        f_pos = eta_f * motor_force_n
    elif eta_b > 0.0:
        f_pos = motor_force_n / eta_b
    else:
        f_pos = -math.inf
    if motor_force_n < 0.0:
        f_neg = eta_f * motor_force_n
    elif eta_b > 0.0:
        f_neg = motor_force_n / eta_b
    else:
        f_neg = math.inf
    dry = params.slide_friction.dry_friction_n(abs(screw_speed_m_s))
    return f_pos - dry, f_neg + dry


def actuator_step(params: LeadScrewActuatorParams, state: ActuatorState, pwm_duty: float,
                  dir_high: bool, brake_high: bool, supply_v: float, theta_rad: float,
                  omega_rad_s: float, dt_s: float) -> tuple[ActuatorState, ActuatorOutput]:
    """One sub-step with the pins held: pwm_duty in [0, 1] (per the bridge's PWM scheme)."""
    p = params
    lk = p.linkage
    x = lk.screw_length_m(theta_rad)
    jac = lk.jacobian_m_per_rad(theta_rad)
    v = jac * omega_rad_s
    g = p.motor_rad_per_screw_m
    motor_speed = p.motor_polarity * g * v
    kt = p.motor.torque_constant_nm_per_a
    bridge_state, b = bridge_step(
        p.bridge, state.bridge, state.motor_current_a, pwm_duty, dir_high, brake_high, supply_v,
        p.motor.winding_resistance_ohm, p.motor.winding_inductance_h, kt * motor_speed, dt_s)
    i_mean = b.current_mean_a
    f_motor = p.motor_polarity * kt * i_mean * g
    f_pos, f_neg = screw_force_interval_n(p, f_motor, v)

    # reset-integrator stick spring (torque-only plants)
    m_eq = p.screw_equivalent_mass_kg
    wb = p.stick_bandwidth_rad_s
    k = m_eq * wb * wb
    c = 2.0 * m_eq * wb
    anchor = state.stick_anchor_m
    if anchor != anchor:  # nan
        anchor = x
    f = -k * (x - anchor) - c * v
    if f < f_pos:
        f = f_pos
        anchor = x + (f + c * v) / k
    elif f > f_neg:
        f = f_neg
        anchor = x + (f + c * v) / k
    b_visc = p.slide_friction.viscous_n_s_per_m
    f_total = f - b_visc * v

    if jac >= 0.0:
        t_pos, t_neg = f_pos * jac, f_neg * jac
    else:
        t_pos, t_neg = f_neg * jac, f_pos * jac
    if jac == 0.0:
        t_pos = t_neg = 0.0
    new_state = ActuatorState(motor_current_a=b.current_end_a, bridge=bridge_state,
                              stick_anchor_m=anchor)
    out = ActuatorOutput(
        joint_torque_nm=f_total * jac, torque_if_moving_positive_nm=t_pos,
        torque_if_moving_negative_nm=t_neg, viscous_nms_per_rad=b_visc * jac * jac,
        screw_force_n=f_total, motor_current_a=i_mean, motor_current_end_a=b.current_end_a,
        motor_speed_rad_s=motor_speed, sense_current_a=b.sense_current_a,
        junction_temperature_c=bridge_state.junction_temperature_c,
        thermal_flag=b.thermal_flag, thermal_shutdown=b.thermal_shutdown,
        overcurrent_tripped=b.overcurrent_tripped, undervoltage_lockout=b.undervoltage_lockout,
        bridge=b)
    return new_state, out


class LeadScrewActuator:
    """Thin object face over `actuator_step` for callers that prefer one: holds params and state."""

    def __init__(self, params: LeadScrewActuatorParams | None = None) -> None:
        self.params = params if params is not None else LeadScrewActuatorParams()
        self.state = ActuatorState.initial(self.params)

    def reflected_inertia_kgm2(self, theta_rad: float) -> float:
        return self.params.reflected_inertia_kgm2(theta_rad)

    def step(self, pwm_duty: float, dir_high: bool, brake_high: bool, supply_v: float,
             theta_rad: float, omega_rad_s: float, dt_s: float) -> ActuatorOutput:
        self.state, out = actuator_step(self.params, self.state, pwm_duty, dir_high, brake_high,
                                        supply_v, theta_rad, omega_rad_s, dt_s)
        return out
