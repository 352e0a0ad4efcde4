"""MCU firmware logic: state machine, PWM, position/torque loops, watchdog, CAN protocol.

Pure: frames are ``(can_id, data, t_ns)``; no python-can, no wall clock, no threads.
The numeric core (state arrays with a leading row axis, the ISRs as compiled kernels) is
``mcu_emulator.core``; its face on the bus, ``Firmware``, is described in ``mcu_emulator.firmware``.
"""
from mcu_emulator.config import (
    PARAMETERS, PWM_MAX_COUNTS, ChannelTunables, DifferentialPair, FirmwareConfig,
    FootSensorConfig, TorquePerAmp,
)
from mcu_emulator.firmware import Firmware, Inputs, Outputs
from mcu_emulator.state_machine import TRANSITIONS, Event, State, next_state

__all__ = [
    "PARAMETERS", "PWM_MAX_COUNTS", "ChannelTunables", "DifferentialPair", "FirmwareConfig",
    "FootSensorConfig", "TorquePerAmp", "Firmware", "Inputs", "Outputs", "TRANSITIONS", "Event",
    "State", "next_state",
]
