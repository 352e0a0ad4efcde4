"""Validation of the posture model against physics (issue 4): statics, heave frequency, energy,
fall rate, a tight-tolerance solve_ivp reference, and the step-size stability limit.

The plants step with the compiled kernel (``backend="numba"``, the one evolution runs; it agrees
with the numpy reference to 1e-9, test_posture_kernel, and gives the same bits over these runs),
about 12x faster per one-robot step than the numpy reference."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim.posture import PostureParams, PosturePlant
from sim.posture import dynamics as dyn

UNDAMPED = PostureParams(damper_coefficient_n_s_per_m=0.0)
BACKEND = "numba"
TEN_DEG = math.radians(10.0)


def run(plant, steps, torque_fn):
    """Step `plant` `steps` times with torques torque_fn(state); return the states (steps+1, n, 10)."""
    states = [plant.state.copy()]
    for _ in range(steps):
        plant.step(torque_fn(plant.state))
        states.append(plant.state.copy())
    return np.array(states)


def test_static_compression_under_6_kg():
    # Dropped from unloaded springs (z = 0), leg upright, damping on: settles to
    # (1 + 5) kg * 9.81 / (4 * 1000 N/m) = 14.715 mm and 14.715 N per corner.
    plant = PosturePlant(PostureParams(), n=1, perturbation=0, state=np.zeros((1, 10)), backend=BACKEND)
    run(plant, 5000, lambda s: np.zeros((1, 2)))
    assert plant.foot_z_m[0] == pytest.approx(-0.014715, abs=1e-7)
    np.testing.assert_allclose(plant.corner_forces_n[0], 14.715, atol=1e-4)
    assert plant.params.static_compression_m == pytest.approx(0.014715)


def zero_crossing_frequency_rad_s(signal, dt):
    up = np.where((signal[:-1] < 0) & (signal[1:] >= 0))[0]
    times = (up - signal[up] / (signal[up + 1] - signal[up])) * dt  # linear interpolation
    return 2 * math.pi / np.diff(times).mean()


def test_vertical_natural_frequency_is_sqrt_4k_over_m():
    params = UNDAMPED
    state = dyn.static_state(np.zeros((1, 2)), params)
    state[0, dyn.Z] += 0.005  # 5 mm above equilibrium: springs stay loaded (14.7 mm preload)
    plant = PosturePlant(params, n=1, perturbation=0, state=state, backend=BACKEND)
    z = run(plant, 5000, lambda s: np.zeros((1, 2)))[:, 0, dyn.Z] + params.static_compression_m
    expected = math.sqrt(4 * 1000.0 / 6.0)
    assert zero_crossing_frequency_rad_s(z, params.dt_s) == pytest.approx(expected, rel=0.02)
    # and with the paper's damping, the damped frequency sqrt(w0^2 - (4c / 2m)^2)
    params = PostureParams()
    plant = PosturePlant(params, n=1, perturbation=0, state=state, backend=BACKEND)
    z = run(plant, 1000, lambda s: np.zeros((1, 2)))[:, 0, dyn.Z] + params.static_compression_m
    damped = math.sqrt(expected**2 - (4 * 50.0 / (2 * 6.0)) ** 2)
    assert zero_crossing_frequency_rad_s(z, params.dt_s) == pytest.approx(damped, rel=0.02)


class JointSpring:
    """Conservative ankle torque tau = tau0 - K (ankle angle - rest), ankle angle = leg - foot.

    Its potential is -tau0 . r + K r^2 / 2 with r = ankle angle - rest."""

    def __init__(self, stiffness_nm_per_rad, tau0_nm, rest_rad):
        self.k = np.asarray(stiffness_nm_per_rad, dtype=float)
        self.tau0 = np.asarray(tau0_nm, dtype=float)
        self.rest = np.asarray(rest_rad, dtype=float)

    def relative(self, state):
        return state[:, 3:5] - state[:, 1:3] - self.rest

    def __call__(self, state):
        return self.tau0 - self.k * self.relative(state)

    def energy_j(self, state):
        r = self.relative(state)
        return (-self.tau0 * r + 0.5 * self.k * r * r).sum(axis=1)


def total_energy(states, params, spring):
    """Plant + joint-spring energy of states (T, n, 10), (T, n): all rows in one call (row by row,
    the same numbers)."""
    flat = states.reshape(-1, states.shape[-1])
    return (dyn.mechanical_energy_j(flat, params) + spring.energy_j(flat)).reshape(states.shape[:2])


def all_corner_forces(states, params):
    """Corner forces (T, n, 4) of states (T, n, 10)."""
    flat = states.reshape(-1, states.shape[-1])
    return dyn.corner_forces(flat, params.kernel_params).reshape(states.shape[:2] + (4,))


def energy_series(params, state0, spring, steps):
    """Total energy (plant + joint spring) per step, and the same with time-centred velocities
    (mean of successive semi-implicit Euler velocities: the integrator's velocity lives at half steps)."""
    plant = PosturePlant(params, n=state0.shape[0], perturbation=0, state=state0, backend=BACKEND)
    states = run(plant, steps, spring)
    energy = total_energy(states, params, spring)
    mid = states[:-1].copy()
    mid[:, :, 5:] = 0.5 * (states[:-1, :, 5:] + states[1:, :, 5:])
    centred = total_energy(mid, params, spring)
    return plant, states, energy, centred


def held_posture(params, spring_nm_per_rad):
    """The 10-degree posture held by a joint spring with the static torque as its offset."""
    rest = dyn.static_state(np.array([[0.0, TEN_DEG]]), params)
    hold = dyn.static_torques_nm(rest[:, 3:5], params)
    spring = JointSpring([0.0, spring_nm_per_rad], hold, rest[:, 3:5] - rest[:, 1:3])
    return rest, spring


def test_energy_conserved_over_10_s_without_damping():
    # Paper's plant, damping off, the 10-degree posture held by a conservative pitch joint spring
    # (200 Nm/rad in series with the foot's 90 Nm/rad pitch stiffness beats m g L = 39 Nm/rad);
    # foot heave, roll and pitch and the leg all excited, small enough that no spring unloads.
    params = UNDAMPED
    rest, spring = held_posture(params, 200.0)
    state0 = rest.copy()
    state0[0, [dyn.PHI, dyn.B, dyn.DZ, dyn.DTHETA]] += [0.005, 0.005, 0.01, 0.02]
    plant, states, energy, centred = energy_series(params, state0, spring, 10_000)
    forces = all_corner_forces(states, params)
    assert forces.min() > 1.0  # the springs never unload
    assert not plant.fallen.any()
    e0 = energy[0, 0]
    assert np.abs(energy[:, 0] - e0).max() / abs(e0) < 1e-3  # the criterion
    # Stronger: against the energy of the motion itself (above the rest state), the time-centred
    # energy stays within 2 % and does not drift (first second vs last second: < 0.1 %).
    rest_energy = dyn.mechanical_energy_j(rest, params)[0] + spring.energy_j(rest)[0]
    motion = centred[0, 0] - rest_energy
    assert np.ptp(centred[:, 0]) / motion < 0.02
    drift = centred[-1000:, 0].mean() - centred[:1000, 0].mean()
    assert abs(drift) / motion < 1e-3


def test_energy_error_is_the_integrators_and_shrinks_with_the_step():
    # If the equations of motion were inconsistent with the energy function, the error would not
    # shrink with dt. Semi-implicit Euler with time-centred velocities: second order.
    bands = []
    for dt in (1e-3, 5e-4):
        params = dataclasses.replace(UNDAMPED, dt_s=dt)
        rest, spring = held_posture(params, 200.0)
        state0 = rest.copy()
        state0[0, [dyn.PHI, dyn.B, dyn.DZ, dyn.DTHETA]] += [0.005, 0.005, 0.01, 0.02]
        _, _, _, centred = energy_series(params, state0, spring, int(round(2.0 / dt)))
        bands.append(np.ptp(centred[:, 0]))
    assert 3.0 < bands[0] / bands[1] < 5.0


def test_energy_conserved_in_3d_on_a_stiff_foot():
    # Full 3-D coupling (leg roll and pitch together, heave, foot roll and pitch). The roll of the
    # paper's foot cannot be held by a joint spring (its 10 Nm/rad roll stiffness in series with
    # any joint spring stays below m g L = 39 Nm/rad), so this one uses 10x stiffer corner springs
    # (roll 100 Nm/rad) and 300 Nm/rad joint springs about both axes; the ankle torque must stay
    # below the tipping moment m g w/2 = 2.9 Nm, so the angles stay small here.
    params = dataclasses.replace(UNDAMPED, spring_stiffness_n_per_m=10_000.0, dt_s=2.5e-4)
    rest = dyn.static_state(np.zeros((1, 2)), params)
    spring = JointSpring([300.0, 300.0], [0.0, 0.0], [0.0, 0.0])
    state0 = rest.copy()
    state0[0, [dyn.A, dyn.B, dyn.DA, dyn.DB, dyn.DZ]] = [0.004, -0.004, 0.02, 0.03, 0.01]
    plant, states, energy, centred = energy_series(params, state0, spring, 10_000)
    forces = all_corner_forces(states, params)
    assert forces.min() > 1.0
    for column in (dyn.PHI, dyn.THETA, dyn.A, dyn.B):
        assert np.abs(states[:, 0, column]).max() > 1e-3  # every rotation takes part
    motion = centred[0, 0] - (dyn.mechanical_energy_j(rest, params)[0] + spring.energy_j(rest)[0])
    assert np.ptp(centred[:, 0]) / motion < 0.005  # measured 0.23 % (foot mode at ~700 rad/s)


def spherical_pendulum_energy_drift(dt, seconds):
    params = dataclasses.replace(UNDAMPED, foot_fixed=True, dt_s=dt)
    spring = JointSpring([60.0, 60.0], [0.0, 0.0], [0.0, 0.0])
    state0 = np.zeros((1, 10))
    state0[0, [dyn.A, dyn.B, dyn.DA, dyn.DB]] = [0.5, 0.3, -1.0, 1.5]
    plant, states, energy, centred = energy_series(params, state0, spring, int(round(seconds / dt)))
    assert not plant.fallen.any()
    assert np.abs(states[:, 0, 3:5]).max(axis=0).min() > 0.5  # large angles in both axes
    motion = centred[0, 0] - dyn.mechanical_energy_j(np.zeros((1, 10)), params)[0]
    return np.ptp(centred[:, 0]) / motion


def test_energy_spherical_pendulum_on_a_held_foot_large_angles():
    # Foot held: a spherical pendulum swinging to ~35 deg about both axes at ~2 rad/s, held up by
    # absolute-angle springs (conservative because the foot does not move). The velocity-dependent
    # (Coriolis, centripetal) terms make semi-implicit Euler non-symplectic: the energy drifts, at
    # first order in the step (0.75 % of the motion energy per 5 s at 1 ms, half that at 0.5 ms).
    coarse = spherical_pendulum_energy_drift(1e-3, 5.0)
    fine = spherical_pendulum_energy_drift(5e-4, 5.0)
    assert coarse < 0.01
    assert 1.7 < coarse / fine < 2.3


def big_foot_energy_band(dt):
    """Large leg angles with every coupling active (heave, foot roll and pitch, both leg axes) and
    corner springs unloading and reloading (still conservative): a 1.2 m square, 10 kg foot."""
    params = dataclasses.replace(UNDAMPED, foot_length_m=1.2, foot_width_m=1.2, foot_mass_kg=10.0,
                                 spring_stiffness_n_per_m=5000.0, dt_s=dt)
    rest = dyn.static_state(np.zeros((1, 2)), params)
    spring = JointSpring([100.0, 100.0], [0.0, 0.0], [0.0, 0.0])
    state0 = rest.copy()
    state0[0, [dyn.A, dyn.B, dyn.DA, dyn.DB]] = [0.4, 0.3, -1.0, 1.2]
    plant, states, energy, centred = energy_series(params, state0, spring, int(round(3.0 / dt)))
    assert not plant.fallen.any()
    assert np.abs(states[:, 0, 3:5]).max(axis=0).min() > 0.4  # large angles about both axes
    forces = all_corner_forces(states, params)
    assert forces.min() == 0.0  # some corner lifted off at some time
    motion = centred[0, 0] - (dyn.mechanical_energy_j(rest, params)[0] + spring.energy_j(rest)[0])
    return np.ptp(centred[:, 0]) / motion


def test_energy_large_angles_all_couplings_first_order_in_the_step():
    coarse, fine = big_foot_energy_band(1e-3), big_foot_energy_band(5e-4)
    assert coarse < 0.01  # measured 0.46 % over 3 s
    assert 1.7 < coarse / fine < 2.3  # vanishes with the step: the equations conserve energy


def test_small_angle_fall_rate_with_the_foot_held():
    params = PostureParams(foot_fixed=True)
    state0 = np.zeros((2, 10))
    state0[0, dyn.B] = 1e-4  # falls forward about y
    state0[1, dyn.A] = -1e-4  # falls sideways about x
    plant = PosturePlant(params, n=2, perturbation=0, state=state0, backend=BACKEND)
    states = run(plant, 2000, lambda s: np.zeros((2, 2)))
    t = np.arange(states.shape[0]) * params.dt_s
    window = (t > 1.0) & (t <= 2.0)  # theta = theta0 cosh(r t): log slope -> r
    for robot, column in ((0, dyn.B), (1, dyn.A)):
        angle = np.abs(states[window, robot, column])
        assert angle.max() < 0.12  # still small-angle
        rate = np.polyfit(t[window], np.log(angle), 1)[0]
        assert rate == pytest.approx(math.sqrt(9.81 / 0.8), rel=0.01)
    assert params.fall_rate_s == pytest.approx(3.5018, abs=1e-3)


def pd_hold(state):
    """A continuous-time PD on the absolute leg angles around the 10-degree posture (test only)."""
    a, b, da, db = state[:, 3], state[:, 4], state[:, 8], state[:, 9]
    return np.stack([-60.0 * a - 8.0 * da, -60.0 * (b - TEN_DEG) - 8.0 * db - 6.81], axis=1)


@pytest.mark.slow
def test_agrees_with_a_tight_tolerance_solve_ivp_reference():
    # 2 s of the 10-degree posture under PD control and perturbation (up to 0.3 Nm per term: the
    # rear corners go down to 1.1 N, nothing falls). The reference integrates the same equations with
    # DOP853 (rtol 1e-10) over every 1 ms interval with the torque the plant got in it (zero-order
    # hold, as step() applies it), from the reference's own state: so it measures the integrator.
    params = PostureParams(perturbation_amplitude_max_nm=0.3)
    kp = params.kernel_params
    plant = PosturePlant(params, n=1, seed=11, leg_angle_noise_rad=0.005, backend=BACKEND)
    states, applied = [plant.state.copy()], []
    for _ in range(2000):
        torque = pd_hold(plant.state)
        applied.append(torque + plant.perturbation_torques_nm)
        plant.step(torque)
        states.append(plant.state.copy())
    assert not plant.fallen.any()
    y = states[0][0].copy()
    errors = []
    for k, torque in enumerate(applied):
        def rhs(_t, yy, torque=torque):
            s = yy.reshape(1, 10)
            return np.concatenate([s[0, 5:], dyn.accelerations(s, torque, kp)[0]])
        y = solve_ivp(rhs, (k * 1e-3, (k + 1) * 1e-3), y, method="DOP853", rtol=1e-10, atol=1e-12).y[:, -1]
        errors.append(np.abs(y - states[k + 1][0]))
    errors = np.array(errors)
    # All positions and angles (m, rad) and the leg and heave rates within 1e-3 over the 2 s.
    assert errors[:, [0, 1, 2, 3, 4, 5, 8, 9]].max() < 1e-3
    # The foot's roll and pitch rates carry the 1.7 ms foot mode (pole -579 1/s), which a 1 ms
    # explicit step resolves only roughly: after the torque step at t = 0 they are off by up to
    # ~0.1 rad/s for a few ms; after 50 ms the whole state agrees within 3e-3, after 0.2 s 1e-3.
    assert errors[:, [6, 7]].max() < 0.2
    assert errors[50:].max() < 3e-3


def test_step_size_stability_1_ms_stable_5_ms_not():
    # A 1 mrad foot roll and pitch disturbance under the held leg. The foot's rotational damping
    # rate d = c 4 (w/2)^2 / I_x = c 4 (l/2)^2 / I_y = 600 1/s; semi-implicit Euler's update matrix
    # has determinant 1 - h d, so it is stable for h < 2 / d = 3.3 ms. At 1 ms the disturbance decays;
    # at 5 ms it grows until the rear springs unload and the foot chatters in a limit cycle.
    final = {}
    for dt in (1e-3, 3e-3, 3.5e-3, 5e-3):
        params = PostureParams(dt_s=dt)
        rest = dyn.static_state(np.array([[0.0, TEN_DEG]]), params)
        hold = dyn.static_torques_nm(rest[:, 3:5], params)
        state0 = rest.copy()
        state0[0, [dyn.PHI, dyn.THETA]] += [1e-3, 1e-3]
        plant = PosturePlant(params, n=1, perturbation=0, state=state0, backend=BACKEND)
        states = run(plant, int(round(1.0 / dt)), lambda s: hold)
        final[dt] = np.abs(states[-20:, 0, [dyn.THETA, dyn.DTHETA]] - rest[0, [dyn.THETA, dyn.DTHETA]]).max()
    assert final[1e-3] < 1e-9 and final[3e-3] < 1e-9
    assert final[3.5e-3] > 1e-3 and final[5e-3] > 1e-3  # grew beyond the initial 1e-3
