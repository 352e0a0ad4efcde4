"""Public surface of sim.posture: shapes, read-only outputs, seeding, resets, bad input."""

import math

import numpy as np
import pytest

from sim.posture import PostureParams, PosturePlant
from sim.posture.dynamics import STATE_SIZE, static_state, static_torques_nm


def test_defaults_are_the_papers_values():
    p = PostureParams()
    assert (p.foot_length_m, p.foot_width_m, p.foot_mass_kg) == (0.3, 0.1, 1.0)
    assert (p.leg_mass_kg, p.leg_length_m) == (5.0, 0.8)
    assert (p.spring_stiffness_n_per_m, p.damper_coefficient_n_s_per_m) == (1000.0, 50.0)
    assert p.dt_s == 1e-3
    assert p.target_leg_angles_rad == (0.0, math.radians(10.0))
    assert p.perturbation_amplitude_max_nm == 1.0


def test_output_shapes_and_initial_posture():
    plant = PosturePlant(PostureParams(), n=7, seed=0)
    assert plant.corner_forces_n.shape == (7, 4)
    assert plant.leg_angles_rad.shape == (7, 2)
    assert plant.foot_z_m.shape == (7,)
    assert plant.fallen.shape == (7,) and plant.fallen.dtype == bool
    assert plant.t_s == 0.0
    np.testing.assert_allclose(plant.leg_angles_rad, [[0.0, math.radians(10.0)]] * 7)
    # At rest the four springs carry the whole weight.
    np.testing.assert_allclose(plant.corner_forces_n.sum(axis=1), 6.0 * 9.81)
    plant.step(np.zeros((7, 2)))
    assert plant.t_s == pytest.approx(1e-3)


def test_outputs_are_read_only():
    plant = PosturePlant(n=2, seed=0)
    for name in ("corner_forces_n", "leg_angles_rad", "foot_z_m", "fallen", "state", "perturbation"):
        with pytest.raises(ValueError):
            getattr(plant, name)[0] = 1.0
    with pytest.raises(AttributeError):
        plant.t_s = 3.0


def test_holding_torque_keeps_the_posture_still():
    params = PostureParams()
    plant = PosturePlant(params, n=3, seed=0, perturbation=0)
    hold = static_torques_nm(plant.leg_angles_rad, params)
    assert hold[0, 1] == pytest.approx(-6.81, abs=0.01)  # m g L sin 10 deg
    start = plant.state.copy()
    for _ in range(1000):
        plant.step(hold)
    np.testing.assert_allclose(plant.state, start, atol=1e-12)


def test_same_seed_same_result_byte_for_byte():
    def run(seed):
        plant = PosturePlant(n=4, seed=seed, leg_angle_noise_rad=0.01)
        for _ in range(300):
            plant.step(np.full((4, 2), [0.0, -6.81]))
        return plant.state.tobytes(), plant.perturbation.tobytes()

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_reset_with_explicit_perturbation_and_state():
    params = PostureParams()
    plant = PosturePlant(params, n=2, seed=1)
    pert = np.array([[0.5, 1.0, -0.2, 2.0, 0.1, 3.0, 0.3, 0.7]] * 2)
    state = static_state(np.array([[0.01, 0.1], [0.0, 0.2]]), params)
    plant.reset(perturbation=pert, state=state)
    np.testing.assert_array_equal(plant.perturbation, pert)
    np.testing.assert_array_equal(plant.state, state)
    # eq. 4-5 at t = 0: eps = alpha
    np.testing.assert_allclose(plant.perturbation_torques_nm, [[0.5, 0.1]] * 2)
    plant.reset(perturbation=0, leg_angles_rad=(0.0, 0.05))
    assert not plant.perturbation.any()
    np.testing.assert_allclose(plant.leg_angles_rad[:, 1], 0.05)
    plant.reset(seed=3)
    first = plant.perturbation.copy()
    plant.reset(seed=3)
    np.testing.assert_array_equal(plant.perturbation, first)


def test_perturbation_draws_stay_in_the_configured_ranges():
    params = PostureParams()
    pert = PosturePlant(params, n=500, seed=2).perturbation.reshape(500, 2, 4)
    amps, freqs = pert[:, :, [0, 2]], pert[:, :, [1, 3]]
    assert np.abs(amps).max() <= params.perturbation_amplitude_max_nm
    assert freqs.min() >= params.perturbation_frequency_min_rad_s
    assert freqs.max() <= params.perturbation_frequency_max_rad_s


def test_unbalanced_leg_falls_and_is_frozen():
    plant = PosturePlant(n=2, seed=0, perturbation=0)
    hold = static_torques_nm(plant.leg_angles_rad, plant.params)
    torques = np.zeros((2, 2))
    torques[1] = hold[1]  # robot 1 is held, robot 0 gets no torque and falls forward (+x)
    for _ in range(3000):
        plant.step(torques)
    assert plant.fallen.tolist() == [True, False]
    frozen = plant.state[0].copy()
    plant.step(torques)
    np.testing.assert_array_equal(plant.state[0], frozen)
    assert plant.leg_angles_rad[0, 1] > math.radians(30.0)


@pytest.mark.parametrize("bad, name", [
    (np.zeros((3, 2)), "torques_nm"),
    (np.zeros(2), "torques_nm"),
    (np.array([[np.nan, 0.0], [0.0, 0.0]]), "torques_nm"),
    (np.array([[np.inf, 0.0], [0.0, 0.0]]), "torques_nm"),
    ("abc", "torques_nm"),
])
def test_bad_torques_name_the_argument(bad, name):
    plant = PosturePlant(n=2, seed=0)
    with pytest.raises(ValueError, match=name):
        plant.step(bad)


@pytest.mark.parametrize("field, value", [
    ("foot_mass_kg", -1.0), ("leg_mass_kg", 0.0), ("dt_s", -1e-3), ("dt_s", float("nan")),
    ("leg_length_m", float("inf")), ("spring_stiffness_n_per_m", -5.0),
    ("damper_coefficient_n_s_per_m", -1.0), ("leg_fall_angle_rad", 2.0),
])
def test_bad_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PostureParams(**{field: value})


def test_bad_plant_arguments():
    with pytest.raises(ValueError, match="n must"):
        PosturePlant(n=0)
    with pytest.raises(ValueError, match="backend"):
        PosturePlant(backend="fortran")
    with pytest.raises(ValueError, match="state"):
        PosturePlant(n=2, state=np.zeros((2, STATE_SIZE - 1)))
    with pytest.raises(ValueError, match="perturbation"):
        PosturePlant(n=2, perturbation=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="leg_angles_rad"):
        PosturePlant(n=2, leg_angles_rad=[0.0, np.nan])


def test_sign_conventions_documented_for_the_controller():
    params = PostureParams()
    # Leaning forward (b > 0, toward +x) loads the front corners 0 and 3 (x = +l/2).
    forward = PosturePlant(params, n=1, perturbation=0, leg_angles_rad=(0.0, 0.1)).corner_forces_n[0]
    assert forward[0] > forward[1] and forward[3] > forward[2]
    assert forward[0] == pytest.approx(forward[3])
    # Leaning about +x (a > 0) moves the mass toward -y and loads the right corners 2 and 3.
    side = PosturePlant(params, n=1, perturbation=0, leg_angles_rad=(0.02, 0.0)).corner_forces_n[0]
    assert side[2] > side[1] and side[3] > side[0]
    # Positive tau_y drives b up, and its reaction pitches the foot the other way (theta down).
    plant = PosturePlant(params, n=1, perturbation=0, leg_angles_rad=(0.0, 0.0))
    for _ in range(20):
        plant.step([[0.0, 1.0]])
    assert plant.leg_angles_rad[0, 1] > 0.0 and plant.foot_angles_rad[0, 1] < 0.0
    plant = PosturePlant(params, n=1, perturbation=0, leg_angles_rad=(0.0, 0.0))
    for _ in range(20):
        plant.step([[1.0, 0.0]])
    assert plant.leg_angles_rad[0, 0] > 0.0 and plant.foot_angles_rad[0, 0] < 0.0
    np.testing.assert_allclose(plant.ankle_angles_rad, plant.leg_angles_rad - plant.foot_angles_rad)
    np.testing.assert_allclose(params.corner_positions_m,
                               [[0.15, 0.05], [-0.15, 0.05], [-0.15, -0.05], [0.15, -0.05]])


def test_numba_backend_through_the_plant():
    a = PosturePlant(n=5, seed=9, leg_angle_noise_rad=0.01)
    b = PosturePlant(n=5, seed=9, leg_angle_noise_rad=0.01, backend="numba")
    for _ in range(500):
        torques = np.full((5, 2), [0.0, -6.8])
        a.step(torques)
        b.step(torques)
    assert np.abs(a.state - b.state).max() < 1e-9
    assert a.t_s == b.t_s == pytest.approx(0.5)
