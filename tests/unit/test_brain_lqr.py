"""The linearised posture plant and the LQR reference."""
import math

import numpy as np

from controllers import lqr
from controllers.fitness import draw_perturbations
from sim.posture import PostureParams

PARAMS = PostureParams()


def test_linearisation_open_loop_poles():
    a, b, c = lqr.linearise(PARAMS)
    poles = np.linalg.eigvals(a)
    unstable = np.sort(poles.real[poles.real > 0])
    # two unstable pendulum modes near sqrt(g / L) = 3.50 1/s (docs/posture_model.md: about +-3.5)
    assert unstable.size == 2
    np.testing.assert_allclose(unstable, math.sqrt(9.81 / 0.8), rtol=0.02)
    assert b.shape == (10, 2) and c.shape == (4, 10)


def test_lqr_closed_loop_is_stable_and_holds_the_posture():
    a, b, _c = lqr.linearise(PARAMS)
    k = lqr.lqr_gain(PARAMS)
    assert np.all(np.linalg.eigvals(a - b @ k).real < 0)
    sets = draw_perturbations(np.random.default_rng(0), 3, PARAMS)
    legs, fallen = lqr.run_full_state(k, sets, PARAMS, 2.0)
    assert not fallen.any()
    dev = np.degrees(np.abs(legs[..., 1] - math.radians(10.0)))
    assert dev.max() < 3.0


def test_leg_roll_is_unobservable_from_the_corner_forces():
    modes = lqr.mode_observability(PARAMS)
    roll = [m for m in modes if m["dominant_state"] == "a"]
    pitch = [m for m in modes if m["dominant_state"] == "b"]
    assert len(roll) == 2 and all(m["pbh_min_sv"] < 1e-9 for m in roll)
    assert all(m["pbh_min_sv"] > 1e-3 for m in pitch)
