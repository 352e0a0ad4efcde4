"""The wiring's physics pieces: in-place bank step, the reflected-inertia solve of the posture plant."""
import numpy as np
import pytest

from hil.robot.plants import PosturePlantAdapter
from pdu_model import ActuatorBank, LeadScrewActuatorParams
from sim.posture import dynamics


def test_step_inplace_equals_step():
    pytest.importorskip("numba")
    rng = np.random.default_rng(1)
    params = [LeadScrewActuatorParams(), LeadScrewActuatorParams(motor_polarity=-1)]
    bank = ActuatorBank(params, backend="numba")
    ref, fast = bank.initial_state(), bank.initial_state()
    buf, bbuf = bank.new_buffers()
    for _ in range(400):
        duty = rng.uniform(0, 1, 2)
        dr, br = rng.random(2) < 0.5, rng.random(2) < 0.1
        theta, omega = rng.uniform(-0.5, 0.5, 2), rng.uniform(-2, 2, 2)
        vs = np.array([24.0, 24.0])
        ref, out = bank.step(ref, duty, dr, br, vs, theta, omega, 1e-4)
        bank.step_inplace(fast, duty, dr, br, vs, theta, omega, 1e-4, buf, bbuf)
        np.testing.assert_array_equal(buf[11], out.joint_torque_nm)
        np.testing.assert_array_equal(buf[7], out.sense_current_a)
        np.testing.assert_array_equal(fast.motor_current_a, ref.motor_current_a)
        np.testing.assert_array_equal(fast.stick_anchor_m, ref.stick_anchor_m)


def test_drive_inertia_solve_matches_the_equations_of_motion():
    plant = PosturePlantAdapter({"perturbation": "random"}, 1e-3, seed=3)
    for _ in range(50):
        plant.plant.step(np.array([[0.3, -6.5]]))
    state, kp = plant.plant.state, plant.plant.params.kernel_params
    eps = dynamics.perturbation_torques(plant.plant.perturbation, plant.plant.t_s)
    j_r = np.array([[0.3, 0.05], [0.05, 0.9]])
    plant.reflected_inertia_kgm2 = j_r
    drive = np.array([1.0, -7.0])
    tau = np.array(plant._through_drive_inertia(drive))
    acc = dynamics.accelerations(state, (tau + eps[0])[None, :], kp)[0]
    rel = np.array([acc[3] - acc[1], acc[4] - acc[2]])
    # the joint gets the drive torque minus what accelerates the rotors: tau = drive - J_r r''
    np.testing.assert_allclose(tau, drive - j_r @ rel, rtol=1e-9, atol=1e-9)
