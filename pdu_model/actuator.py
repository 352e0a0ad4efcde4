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
Thread friction is proportional to the force the screw transmits, so it is not a fixed Coulomb
force, and which flank carries the load matters. In nut coordinates (forces along the screw, +
extends) let F_m = k_t i N 2 pi / l be the motor's ideal force, F_in the force the motor side
pushes into the thread (F_m minus the rotor's inertial force m_r a), and F_t the force the nut puts
on the joint. Sliding in direction s, the massless inclined plane (Shigley) gives

    F_in = F_t / eta_f   if s F_t > 0   (nut pushes the load: the load resists the motion)
    F_in = eta_b F_t     if s F_t < 0   (load pulls in the direction of motion: overhauling)

with eta_f, eta_b the gearbox x screw efficiencies; eta_b <= 0 is a self-locking screw. At rest
F_in may lie anywhere between eta_b F_t and F_t / eta_f (the static cone); the Teflon slides add
Coulomb + Stribeck friction D (static level at rest) and viscous b on the load side.

The rotor matters for self-locking: its inertia sits on the motor side of the friction, and with
a massless motor the self-locking case has no unique solution (the inclined-plane paradox). So:

1. Plants that can solve their joint implicitly (sim/test_stand.py) call `rigid_joint_step`: the
   motor side (mass m_r = rotor + gear + screw inertia at the nut) and the load side (the plant's
   inertia + the nut) move together; for each direction s and flank the linear equations
   F_m - m_r a = F_in, M_L a = F_t + F_ext - s D - b v', F_in = r F_t, v' = v + h a
   are solved and checked for consistency (sign of v', flank of F_t); if none is consistent the
   joint sticks (v' = 0). This is implicit (backward Euler) friction: stable at any step, exact
   sticking, and with F_m = 0 a self-locking screw never moves from rest under any load (every
   flank then decelerates). The rotor is part of `reflected_inertia_kgm2`; such a plant must not
   add it again.
2. Plants that only take a torque (sim/posture's PosturePlant) use `joint_torque_nm` and add
   `reflected_inertia_kgm2` to their joint inertia. The actuator then estimates the transmitted
   force with a reset-integrator stick spring (Haessig & Friedland 1991): an anchor x_a in the
   state, F_s = -k (x - x_a) - c v with k = m_eq w_b^2, c = 2 m_eq w_b (m_eq the reflected mass at
   the nut, w_b `stick_bandwidth_rad_s`). Taking F_t ~ F_s (rotor inertial force neglected in the
   friction), the screw holds if F_s is in the hold set of F_m: an interval
   [min(eta_f F_m, F_m/eta_b) - D, max(...) + D] for a back-drivable screw, and for a
   self-locking one everything except the gap between eta_f F_m and F_m/eta_b (shrunk by D), in
   which the motor wins and the joint moves the motor's way with F = eta_f F_m -+ D. Otherwise F is
   projected onto the set and the anchor follows, so the spring never winds up. Since the plant's
   inertia is >= the reflected one, w_b * plant_step <= ~0.5 keeps this stable; holding a load
   costs a deflection F/k (~0.02 deg for 8 Nm at the defaults), never a drift. Lowering an
   overhauling load on a self-locking screw under low power becomes stop-and-go, which is what
   such screws do with a heavy inertial load.

Neglected: the rotor's inertial torque passing through the screw efficiency in path 2, and the
dJ/dtheta omega^2 / 2 term of the angle-dependent reflected inertia in both.
"""

from __future__ import annotations

import math
from functools import cached_property
from dataclasses import dataclass, field

from .lmd18200 import BridgeStepOutput, Lmd18200Params, Lmd18200State, bridge_step
from .linkage import LeverLinkageParams
from .motor import DCMotorParams
from .transmission import GearboxParams, LeadScrewParams, SlideFrictionParams

__all__ = ["LeadScrewActuatorParams", "ActuatorState", "ActuatorOutput", "actuator_step",
           "LeadScrewActuator", "hold_force_n", "rigid_joint_step", "RigidJointUpdate"]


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

    @cached_property  # derived once per frozen instance
    def motor_rad_per_screw_m(self) -> float:
        """Motor rotation per metre of nut travel: N 2 pi / l."""
        return self.gearbox.ratio * self.screw.radians_per_metre

    @cached_property  # derived once per frozen instance
    def forward_efficiency(self) -> float:
        return self.gearbox.efficiency * self.screw.forward_efficiency

    @cached_property  # derived once per frozen instance
    def back_drive_efficiency(self) -> float:
        """<= 0 when the screw is self-locking (gearbox x screw)."""
        return self.gearbox.efficiency * self.screw.back_drive_efficiency

    @cached_property  # derived once per frozen instance
    def is_self_locking(self) -> bool:
        return self.screw.is_self_locking

    @cached_property  # derived once per frozen instance
    def motor_side_mass_kg(self) -> float:
        """Rotor + gear + screw inertia as a mass at the nut (the motor side of the thread)."""
        g = self.motor_rad_per_screw_m
        s = self.screw.radians_per_metre
        return ((self.motor.rotor_inertia_kgm2 + self.gearbox.inertia_at_input_kgm2) * g * g
                + self.screw.screw_inertia_kgm2 * s * s)

    @cached_property  # derived once per frozen instance
    def screw_equivalent_mass_kg(self) -> float:
        """Everything that moves with the nut, as a mass at the nut (motor side + carriage)."""
        return self.motor_side_mass_kg + self.screw.nut_carriage_mass_kg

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
    joint_torque_nm: float  # torque for torque-only plants (stick spring, incl. slide viscous)
    screw_force_n: float  # the force behind joint_torque_nm, on the joint through the nut
    motor_force_n: float  # ideal motor force at the nut, k_t i_mean N 2 pi / l (for rigid_joint_step)
    dry_friction_n: float  # slide Coulomb/Stribeck level at the present speed
    jacobian_m_per_rad: float  # dx/dtheta at the present angle
    holding: bool  # torque-only path: the screw held the stick spring force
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


def hold_force_n(params: LeadScrewActuatorParams, motor_force_n: float, wanted_force_n: float,
                 dry_friction_n: float) -> tuple[float, bool]:
    """Force the screw puts on the joint when `wanted_force_n` would hold it (torque-only path).

    Returns (force, holding): the wanted force if it is in the hold set of `motor_force_n`,
    otherwise the force of the screw sliding (see the module docstring).
    """
    fm, f, dry = motor_force_n, wanted_force_n, dry_friction_n
    eta_f = params.forward_efficiency
    eta_b = params.back_drive_efficiency
    if eta_b > 0.0:  # back-drivable: a convex interval
        a, b = eta_f * fm, fm / eta_b
        lo, hi = (a, b) if a <= b else (b, a)
        lo -= dry
        hi += dry
        if f < lo:
            return lo, False
        if f > hi:
            return hi, False
        return f, True
    if fm == 0.0:
        return f, True
    # self-locking: holds everything outside the gap between eta_f F_m and F_m / eta_b
    drive = eta_f * fm  # same sign as fm
    lock = fm / eta_b if eta_b < 0.0 else -math.copysign(math.inf, fm)  # opposite sign
    if fm > 0.0:
        gap_lo, gap_hi = lock + dry, drive - dry
        if gap_lo < f < gap_hi:
            return gap_hi, False
    else:
        gap_lo, gap_hi = drive + dry, lock - dry
        if gap_lo < f < gap_hi:
            return gap_lo, False
    return f, True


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
    dry = p.slide_friction.dry_friction_n(abs(v))

    # reset-integrator stick spring (torque-only plants)
    m_eq = p.screw_equivalent_mass_kg
    wb = p.stick_bandwidth_rad_s
    k = m_eq * wb * wb
    c = 2.0 * m_eq * wb
    anchor = state.stick_anchor_m
    if anchor != anchor:  # nan: first step
        anchor = x
    f, holding = hold_force_n(p, f_motor, -k * (x - anchor) - c * v, dry)
    if not holding:
        anchor = x + (f + c * v) / k
    f_total = f - p.slide_friction.viscous_n_s_per_m * v

    new_state = ActuatorState(motor_current_a=b.current_end_a, bridge=bridge_state,
                              stick_anchor_m=anchor)
    out = ActuatorOutput(
        joint_torque_nm=f_total * jac, screw_force_n=f_total, motor_force_n=f_motor,
        dry_friction_n=dry, jacobian_m_per_rad=jac, holding=holding, motor_current_a=i_mean, motor_current_end_a=b.current_end_a,
        motor_speed_rad_s=motor_speed, sense_current_a=b.sense_current_a,
        junction_temperature_c=bridge_state.junction_temperature_c,
        thermal_flag=b.thermal_flag, thermal_shutdown=b.thermal_shutdown,
        overcurrent_tripped=b.overcurrent_tripped, undervoltage_lockout=b.undervoltage_lockout,
        bridge=b)
    return new_state, out


@dataclass(frozen=True, slots=True)
class RigidJointUpdate:
    omega_rad_s: float  # joint velocity at the end of the step
    actuator_torque_nm: float  # torque the actuator put on the joint (thread + slide friction)
    stuck: bool
    flank: str  # "push" (load resists), "pull" (load overhauls) or "stick"


def rigid_joint_step(params: LeadScrewActuatorParams, out: ActuatorOutput, load_inertia_kgm2: float,
                     external_torque_nm: float, omega_rad_s: float, dt_s: float,
                     joint_viscous_nms_per_rad: float = 0.0) -> RigidJointUpdate:
    """Implicit velocity update of a joint driven through the actuator (path 1 in the docstring).

    load_inertia_kgm2: the plant's joint inertia WITHOUT the actuator (the rotor and carriage are
    added here); external_torque_nm: every other torque on the joint at the start of the step
    (gravity, springs, end stops, disturbances). Integrate the angle with the returned velocity.
    """
    if not (load_inertia_kgm2 >= 0.0 and dt_s > 0.0):
        raise ValueError("load_inertia_kgm2 must be >= 0 and dt_s > 0")
    jac = out.jacobian_m_per_rad
    h = dt_s
    if jac == 0.0:  # singular lever: the screw cannot act on the joint
        inertia = max(load_inertia_kgm2, 1e-12)
        w = (omega_rad_s + h * external_torque_nm / inertia) / (1.0 + h * joint_viscous_nms_per_rad / inertia)
        return RigidJointUpdate(w, 0.0, False, "stick")
    p = params
    m_r = p.motor_side_mass_kg
    m_l = load_inertia_kgm2 / (jac * jac) + p.screw.nut_carriage_mass_kg
    f_ext = external_torque_nm / jac
    b_slide = p.slide_friction.viscous_n_s_per_m
    b = b_slide + joint_viscous_nms_per_rad / (jac * jac)
    v = jac * omega_rad_s
    dry = out.dry_friction_n
    fm = out.motor_force_n
    eta_f, eta_b = p.forward_efficiency, p.back_drive_efficiency
    best = None
    for s in (1.0, -1.0):
        for push in (True, False):
            r = 1.0 / eta_f if push else eta_b
            den = m_r + r * (m_l + b * h)
            if den <= 0.0:  # load inertia dominates a self-locking flank: no sliding solution
                continue
            acc = (fm - r * (-f_ext + s * dry + b * v)) / den
            v_new = v + h * acc
            if s * v_new <= 0.0:
                continue
            f_t = m_l * acc - f_ext + s * dry + b * v_new
            if (push and s * f_t < 0.0) or (not push and s * f_t > 0.0):
                continue
            if best is None or abs(v_new) < abs(best[0]):  # ambiguous: the more locked one
                best = (v_new, f_t - s * dry - b_slide * v_new, "push" if push else "pull")
    if best is None:
        f_act = m_l * (-v / h) - f_ext
        return RigidJointUpdate(0.0, f_act * jac, True, "stick")
    v_new, f_act, flank = best
    return RigidJointUpdate(v_new / jac, f_act * jac, False, flank)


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
