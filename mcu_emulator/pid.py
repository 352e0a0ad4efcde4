"""PID with conditional-integration anti-windup and an output clamp, as the firmware runs it.

The laws are compiled with the ISRs in ``mcu_emulator.core`` (one home); they are callable from
Python as well, and ``.py_func`` is their uncompiled reference.

``pid_step(error, measured_rate, integral, kp, ki, kd, dt_s, integral_limit, output_limit)``
returns ``(output, integral)``: output = kp*e + I - kd*d(measurement)/dt (derivative on the
measurement: no kick on a setpoint step). The integral is stored as its contribution to the
output (percent duty), so a gain change does not make the output jump, and it is clamped to
+/- ``integral_limit``. Anti-windup: the integral only grows while the unclamped output is inside
the limit or the error drives it back (conditional integration, Astrom & Hagglund, "PID
Controllers", 1995, sec. 3.5).

``pi_step(error, integral, kp, ki, dt_s, output_limit)``: the current loop's PI, ``pid_step``
without derivative, the integral bounded by the output limit.
"""
from mcu_emulator.core import pi_step, pid_step

__all__ = ["pi_step", "pid_step"]
