"""Power drive unit and actuator physics: LMD18200 H-bridge, DC motor, gearbox, lead screw,
linkage, differential pair, potentiometer/ADC. Pure numpy models: Params, State, step."""

from .actuator import (ActuatorOutput, ActuatorState, LeadScrewActuator, LeadScrewActuatorParams,
                       RigidJointUpdate, actuator_step, hold_force_n, rigid_joint_step)
from .bank import ActuatorBank, BankOutput, BankState
from .linkage import DifferentialPairParams, EndStopParams, LeverLinkageParams, end_stop_torque_nm
from .lmd18200 import (TRUTH_TABLE, BridgeMode, BridgeStepOutput, Lmd18200Params, Lmd18200State,
                       PwmScheme, bridge_mode, bridge_step, duty_from_counts, pwm_phases)
from .motor import DCMotorParams, rl_step, rl_step_array
from .sensors import AdcParams, CurrentSenseParams, PotentiometerParams, adc_code, adc_codes
from .transmission import GearboxParams, LeadScrewParams, SlideFrictionParams

__all__ = [
    "ActuatorOutput", "ActuatorState", "LeadScrewActuator", "LeadScrewActuatorParams",
    "RigidJointUpdate", "actuator_step", "hold_force_n", "rigid_joint_step", "ActuatorBank", "BankOutput", "BankState",
    "DifferentialPairParams", "EndStopParams", "LeverLinkageParams", "end_stop_torque_nm",
    "TRUTH_TABLE", "BridgeMode", "BridgeStepOutput", "Lmd18200Params", "Lmd18200State",
    "PwmScheme", "bridge_mode", "bridge_step", "duty_from_counts", "pwm_phases",
    "DCMotorParams", "rl_step", "rl_step_array", "AdcParams", "CurrentSenseParams",
    "PotentiometerParams", "adc_code", "adc_codes", "GearboxParams", "LeadScrewParams",
    "SlideFrictionParams",
]
