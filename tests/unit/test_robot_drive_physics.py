"""The wiring's physics pieces: in-place bank step, the reflected-inertia solve of the posture plant."""
import dataclasses

import numpy as np
import pytest

from hil.robot.plants import PosturePlantAdapter
from pdu_model import ActuatorBank, LeadScrewActuatorParams
from pdu_model.bank import BankState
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


def _step_args(rng, n):
    duty = rng.uniform(0, 1, n)
    dr, br = rng.random(n) < 0.5, rng.random(n) < 0.1
    theta, omega = rng.uniform(-0.5, 0.5, n), rng.uniform(-2, 2, n)
    return duty, dr, br, np.full(n, 24.0), theta, omega


def test_substep_constants_follow_the_step_length():
    """The bank keeps its dt-dependent constants between steps: a step of another length must
    give what a bank that never saw the first length gives."""
    pytest.importorskip("numba")
    from pdu_model.linkage import LeverLinkageParams
    rng = np.random.default_rng(2)
    params = [LeadScrewActuatorParams(), LeadScrewActuatorParams(motor_polarity=-1),
              LeadScrewActuatorParams(linkage=LeverLinkageParams(lever_arm_m=0.04))]
    bank = ActuatorBank(params, backend="numba")
    state = bank.initial_state()
    buf, bbuf = bank.new_buffers()
    for k in range(60):
        dt = (1e-4, 5e-5, 2e-4)[k % 3]
        args = _step_args(rng, 3)
        fresh = ActuatorBank(params, backend="numba")
        ref = BankState(*(np.copy(getattr(state, f.name)) for f in dataclasses.fields(BankState)))
        rbuf, rbbuf = fresh.new_buffers()
        fresh.step_inplace(ref, *args, dt, rbuf, rbbuf)
        bank.step_inplace(state, *args, dt, buf, bbuf)
        np.testing.assert_array_equal(buf, rbuf)
        np.testing.assert_array_equal(state.motor_current_a, ref.motor_current_a)
        np.testing.assert_array_equal(state.junction_temperature_c, ref.junction_temperature_c)


def test_actuators_share_parameter_columns_only_when_bit_identical():
    pytest.importorskip("numba")
    from pdu_model.lmd18200 import Lmd18200Params
    a, b = LeadScrewActuatorParams(), LeadScrewActuatorParams(motor_polarity=-1)
    plus0 = LeadScrewActuatorParams(bridge=Lmd18200Params(ambient_temperature_c=0.0))
    minus0 = LeadScrewActuatorParams(bridge=Lmd18200Params(ambient_temperature_c=-0.0))
    bank = ActuatorBank([a, b, a, plus0, minus0, b], backend="numba")
    assert bank.param_columns.tolist() == [0, 1, 0, 2, 3, 1]
    assert bank.packed_params.shape[1] == 4
    # the shared columns step as separate banks do
    rng = np.random.default_rng(4)
    singles = [ActuatorBank([p], backend="numba") for p in bank.params]
    state, s_states = bank.initial_state(), [x.initial_state() for x in singles]
    buf, bbuf = bank.new_buffers()
    for _ in range(50):
        args = _step_args(rng, 6)
        bank.step_inplace(state, *args, 1e-4, buf, bbuf)
        for i, (single, st) in enumerate(zip(singles, s_states)):
            sbuf, sbbuf = single.new_buffers()
            single.step_inplace(st, *(x[i:i + 1] for x in args), 1e-4, sbuf, sbbuf)
            np.testing.assert_array_equal(buf[:, i], sbuf[:, 0])
            assert st.motor_current_a[0] == state.motor_current_a[i]
