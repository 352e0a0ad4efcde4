"""Properties of the posture step for random parameters, states and torques (hypothesis)."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sim.posture import PostureParams, PosturePlant
from sim.posture import dynamics as dyn
from sim.posture.kernel import posture_step_inplace

params_strategy = st.builds(
    PostureParams,
    foot_mass_kg=st.floats(0.5, 3.0),
    leg_mass_kg=st.floats(1.0, 10.0),
    leg_length_m=st.floats(0.4, 1.2),
    spring_stiffness_n_per_m=st.floats(500.0, 3000.0),
    damper_coefficient_n_s_per_m=st.floats(0.0, 80.0),
)


@settings(max_examples=25, deadline=None)
@given(params=params_strategy, seed=st.integers(0, 2**32 - 1),
       torque_scale=st.floats(0.0, 5.0), steps=st.integers(1, 200))
def test_numba_equals_numpy_and_forces_are_unilateral(params, seed, torque_scale, steps):
    rng = np.random.default_rng(seed)
    n = 16
    plant = PosturePlant(params, n=n, seed=seed, leg_angle_noise_rad=0.05)
    state, fallen, forces = plant.state.copy(), plant.fallen.copy(), np.zeros((n, 4))
    pert, kp = plant.perturbation.copy(), params.kernel_params
    for _ in range(steps):
        torques = dyn.static_torques_nm(plant.leg_angles_rad, params) + rng.normal(0, torque_scale, (n, 2))
        was_fallen, before = plant.fallen.copy(), plant.state.copy()
        posture_step_inplace(state, torques, pert, kp, plant.t_s, fallen, forces)
        plant.step(torques)
        np.testing.assert_array_equal(plant.state[was_fallen], before[was_fallen])
        assert (plant.corner_forces_n >= 0.0).all()
    assert np.abs(state - plant.state).max() < 1e-9
    np.testing.assert_array_equal(fallen, plant.fallen)


@settings(max_examples=25, deadline=None)
@given(params=params_strategy, a=st.floats(-0.03, 0.03), b=st.floats(-0.15, 0.15))
def test_static_state_is_an_equilibrium(params, a, b):
    rest = dyn.static_state(np.array([[a, b]]), params)
    forces = dyn.corner_forces(rest, params.kernel_params)
    assume(forces.min() > 0.0)  # the linear equilibrium assumes all four corners loaded
    hold = dyn.static_torques_nm(rest[:, 3:5], params)
    acc = dyn.accelerations(rest, hold, params.kernel_params)
    np.testing.assert_allclose(acc, 0.0, atol=1e-9)
    np.testing.assert_allclose(forces.sum(), params.total_mass_kg * params.gravity_m_s2, rtol=1e-12)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_fallen_robots_stay_frozen(seed):
    plant = PosturePlant(n=8, seed=seed, leg_angle_noise_rad=0.05)
    rng = np.random.default_rng(seed)
    for _ in range(800):
        before_state, before_fallen = plant.state.copy(), plant.fallen.copy()
        plant.step(rng.normal(0.0, 3.0, (8, 2)))
        np.testing.assert_array_equal(plant.state[before_fallen], before_state[before_fallen])
        assert plant.fallen[before_fallen].all()
    assert plant.fallen.any()
