"""The numba kernel agrees with the numpy step and can be fused into other njit code."""

import math

import numba
import numpy as np

from sim.posture import PostureParams, PosturePlant
from sim.posture import dynamics as dyn
from sim.posture.kernel import posture_step_inplace
from sim.posture.params import KP_DT

TEN_DEG = math.radians(10.0)


def pd_with_noise(state, rng):
    a, b, da, db = state[:, 3], state[:, 4], state[:, 8], state[:, 9]
    tau = np.stack([-60.0 * a - 8.0 * da, -60.0 * (b - TEN_DEG) - 8.0 * db - 6.81], axis=1)
    return tau + rng.normal(0.0, 1.0, tau.shape)


def test_numba_backend_matches_numpy_to_1e_9_over_3_s():
    # 200 robots, default perturbations, noisy PD torques: some fall, corners unload and reload.
    plants = {b: PosturePlant(PostureParams(), n=200, seed=4, backend=b, leg_angle_noise_rad=0.01)
              for b in ("numpy", "numba")}
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3000):
        torques = pd_with_noise(plants["numpy"].state, rng)
        for plant in plants.values():
            plant.step(torques)
        worst = max(worst, np.abs(plants["numpy"].state - plants["numba"].state).max())
    assert worst < 1e-9
    np.testing.assert_array_equal(plants["numpy"].fallen, plants["numba"].fallen)
    np.testing.assert_allclose(plants["numba"].corner_forces_n, plants["numpy"].corner_forces_n, atol=1e-9, rtol=0)
    assert 0 < plants["numpy"].fallen.sum() < 200  # the comparison covered both kinds of robot


def test_kernel_matches_numpy_with_the_foot_fixed():
    params = PostureParams(foot_fixed=True)
    kp = params.kernel_params
    rng = np.random.default_rng(1)
    state = np.zeros((50, 10))
    state[:, 3:5] = rng.normal(0.0, 0.1, (50, 2))
    pert = PosturePlant(params, n=50, seed=1).perturbation.copy()
    fallen = np.zeros(50, dtype=bool)
    forces = np.zeros((50, 4))
    s_np, f_np, fo_np = state.copy(), fallen.copy(), forces.copy()
    for k in range(1000):
        torques = rng.normal(0.0, 2.0, (50, 2))
        posture_step_inplace(state, torques, pert, kp, k * 1e-3, fallen, forces)
        dyn.step_numpy(s_np, torques, pert, kp, k * 1e-3, f_np, fo_np)
    assert np.abs(state - s_np).max() < 1e-9
    np.testing.assert_array_equal(fallen, f_np)
    assert not state[:, 0:3].any()  # the foot did not move


@numba.njit
def _fused_episode(state, perturbation, kp, steps, gain):
    """What the brain team does: controller and plant in one njit loop."""
    n = state.shape[0]
    fallen = np.zeros(n, dtype=np.bool_)
    forces = np.zeros((n, 4))
    torques = np.zeros((n, 2))
    h = kp[KP_DT]
    for k in range(steps):
        for i in range(n):
            torques[i, 0] = -gain * state[i, 3] - 8.0 * state[i, 8]
            torques[i, 1] = -gain * (state[i, 4] - 0.17453292519943295) - 8.0 * state[i, 9] - 6.81
        posture_step_inplace(state, torques, perturbation, kp, k * h, fallen, forces)
    return fallen, forces


def test_kernel_is_callable_from_other_njit_code():
    params = PostureParams(perturbation_amplitude_max_nm=0.2)
    plant = PosturePlant(params, n=8, seed=2)
    state = plant.state.copy()
    fallen, forces = _fused_episode(state, plant.perturbation.copy(), params.kernel_params, 1000, 60.0)
    # The same loop through the numpy plant gives the same result.
    for _ in range(1000):
        s = plant.state
        plant.step(np.stack([-60.0 * s[:, 3] - 8.0 * s[:, 8],
                             -60.0 * (s[:, 4] - TEN_DEG) - 8.0 * s[:, 9] - 6.81], axis=1))
    assert np.abs(state - plant.state).max() < 1e-9
    np.testing.assert_array_equal(fallen, plant.fallen)
    np.testing.assert_allclose(forces, plant.corner_forces_n, atol=1e-9, rtol=0)
    assert not fallen.any()


def test_pure_python_loop_is_the_same_code():
    # posture_step_inplace.py_func is the benchmark's per-robot pure-Python baseline.
    params = PostureParams()
    plant = PosturePlant(params, n=3, seed=5, leg_angle_noise_rad=0.01)
    state, fallen, forces = plant.state.copy(), plant.fallen.copy(), np.zeros((3, 4))
    pert = plant.perturbation.copy()
    torques = np.array([[0.1, -6.8], [0.0, -6.9], [-0.2, -6.7]])
    for k in range(20):
        posture_step_inplace.py_func(state, torques, pert, params.kernel_params, plant.t_s, fallen, forces)
        plant.step(torques)
    assert np.abs(state - plant.state).max() < 1e-12
