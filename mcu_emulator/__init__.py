"""MCU firmware logic: state machine, PWM, position/torque loops, watchdog, CAN protocol.

Pure: frames are ``(can_id, data, t_ns)``; no python-can, no wall clock, no threads."""
