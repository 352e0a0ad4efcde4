"""The default posture task is feasible: a full-state LQR on the linearization keeps every robot
up under the paper's "order 1 Nm" perturbations, and the linearization has the documented poles."""

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from sim.posture import PostureParams, PosturePlant
from sim.posture.dynamics import linearize


def test_linearized_poles_match_the_documented_ones():
    _, _, a, _ = linearize(PostureParams())
    poles = np.linalg.eigvals(a)
    real = np.sort(poles.real)
    assert real[0] == pytest.approx(-579.3, abs=0.5) and real[1] == pytest.approx(-579.3, abs=0.5)
    assert np.sort(np.abs(poles[poles.real > 0].real)) == pytest.approx([3.48, 3.53], abs=0.01)
    heave = poles[np.abs(poles.imag) > 1.0]
    assert heave.real == pytest.approx([-17.1, -17.1], abs=0.1)
    assert np.abs(heave.imag) == pytest.approx([19.78, 19.78], abs=0.05)


def test_full_state_lqr_balances_the_default_perturbations_for_10_s():
    params = PostureParams()
    state0, torque0, a, b = linearize(params)
    q = np.diag([1.0, 10.0, 10.0, 100.0, 100.0, 0.1, 0.1, 0.1, 1.0, 1.0])
    r = 0.1 * np.eye(2)
    gain = np.linalg.solve(r, b.T @ solve_continuous_are(a, b, q, r))
    plant = PosturePlant(params, n=200, seed=0, backend="numba")
    worst = 0.0
    for _ in range(10_000):
        plant.step(torque0 - (plant.state - state0) @ gain.T)
        worst = max(worst, np.abs(plant.leg_angles_rad[:, 1] - math.radians(10.0)).max())
    assert not plant.fallen.any()
    assert worst < math.radians(3.0)
