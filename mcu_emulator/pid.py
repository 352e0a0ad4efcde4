"""PID with conditional-integration anti-windup and an output clamp, as the firmware runs it.

Pure functions on floats so the 1 kHz ISR can call them per channel without allocation.
The integral is stored as its contribution to the output (percent duty), so a gain change does
not make the output jump, and it is clamped to +/- ``integral_limit``.
"""
from __future__ import annotations


def pid_step(error: float, measured_rate: float, integral: float, kp: float, ki: float,
             kd: float, dt_s: float, integral_limit: float, output_limit: float) -> tuple[float, float]:
    """One step. Returns ``(output, integral)``.

    output = kp*e + I - kd*d(measurement)/dt (derivative on the measurement: no kick on a
    setpoint step). Anti-windup: the integral only grows while the unclamped output is inside
    the limit or the error drives it back (conditional integration, Astrom & Hagglund, "PID
    Controllers", 1995, sec. 3.5); then the integral is clamped to +/- integral_limit and the
    output to +/- output_limit.
    """
    proportional = kp * error
    derivative = kd * measured_rate
    candidate = integral + ki * error * dt_s
    if candidate > integral_limit:
        candidate = integral_limit
    elif candidate < -integral_limit:
        candidate = -integral_limit
    unclamped = proportional + candidate - derivative
    if (unclamped > output_limit and error > 0.0) or (unclamped < -output_limit and error < 0.0):
        candidate = integral if abs(integral) <= integral_limit else (
            integral_limit if integral > 0 else -integral_limit)
        unclamped = proportional + candidate - derivative
    if unclamped > output_limit:
        unclamped = output_limit
    elif unclamped < -output_limit:
        unclamped = -output_limit
    return unclamped, candidate


def pi_step(error: float, integral: float, kp: float, ki: float, dt_s: float,
            output_limit: float) -> tuple[float, float]:
    """The current loop's PI: ``pid_step`` without derivative, integral bounded by the output limit."""
    return pid_step(error, 0.0, integral, kp, ki, 0.0, dt_s, output_limit, output_limit)
