"""PID with conditional integration, integral clamp and output clamp."""
import pytest

from mcu_emulator.pid import pi_step, pid_step


def test_proportional_integral_and_derivative_terms():
    out, integral = pid_step(2.0, 10.0, 1.0, kp=3.0, ki=50.0, kd=0.1, dt_s=0.001,
                             integral_limit=100.0, output_limit=100.0)
    assert integral == pytest.approx(1.0 + 50.0 * 2.0 * 0.001)
    assert out == pytest.approx(3.0 * 2.0 + integral - 0.1 * 10.0)


def test_integral_is_clamped():
    out, integral = pid_step(1.0, 0.0, 9.99, kp=0.0, ki=1000.0, kd=0.0, dt_s=0.001,
                             integral_limit=10.0, output_limit=100.0)
    assert integral == 10.0 and out == 10.0


def test_output_is_clamped_and_integral_does_not_wind_up_while_saturated():
    integral = 0.0
    for _ in range(1000):
        out, integral = pid_step(50.0, 0.0, integral, kp=5.0, ki=100.0, kd=0.0, dt_s=0.001,
                                 integral_limit=80.0, output_limit=60.0)
    assert out == 60.0
    assert integral == 0.0  # kp*e alone saturates: conditional integration never integrates


def test_integration_resumes_when_the_error_drives_out_of_saturation():
    # saturated high by a large integral; a negative error must unwind it at once
    out, integral = pid_step(-0.1, 0.0, 70.0, kp=1.0, ki=1000.0, kd=0.0, dt_s=0.001,
                             integral_limit=80.0, output_limit=60.0)
    assert integral == pytest.approx(69.9) and out == 60.0
    # and while the error pushes further into saturation the integral is held
    out, integral = pid_step(-1.0, 0.0, 30.0, kp=100.0, ki=1000.0, kd=0.0, dt_s=0.001,
                             integral_limit=80.0, output_limit=60.0)
    assert integral == 30.0 and out == -60.0


def test_pi_step_bounds_integral_by_output_limit():
    integral = 0.0
    for _ in range(100):
        out, integral = pi_step(1.0, integral, kp=0.0, ki=1e5, dt_s=1e-4, output_limit=40.0)
    assert out == 40.0 and integral == 40.0
