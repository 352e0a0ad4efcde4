"""Properties of the biped plant under arbitrary (bounded) torque sequences."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.biped import BipedPlant

_PLANT = BipedPlant()


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale_nm=st.floats(0.0, 200.0), n_steps=st.integers(1, 150))
def test_any_finite_torques_give_finite_state_and_non_negative_corner_forces(seed, scale_nm, n_steps):
    torques = np.random.default_rng(seed).uniform(-scale_nm, scale_nm, size=(n_steps, 15))
    _PLANT.reset()
    for tau in torques:
        _PLANT.step(tau)
        forces = _PLANT.corner_forces_n
        assert np.all(forces >= 0.0) and np.all(np.isfinite(forces))
    assert np.all(np.isfinite(_PLANT.joint_angles_rad)) and np.all(np.isfinite(_PLANT.joint_velocities_rad_s))
    lo, hi = _PLANT.joint_limits_rad.T
    # joint limits are soft constraints in MuJoCo: allow a small overshoot, never a runaway
    assert np.all(_PLANT.joint_angles_rad > lo - 0.1) and np.all(_PLANT.joint_angles_rad < hi + 0.1)
    assert _PLANT.t_s == n_steps * _PLANT.params.dt_s


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_reset_then_the_same_torques_replays_byte_for_byte(seed):
    torques = np.random.default_rng(seed).uniform(-30.0, 30.0, size=(60, 15))
    finals = []
    for _ in range(2):
        _PLANT.reset(seed=seed)
        for tau in torques:
            _PLANT.step(tau)
        finals.append(_PLANT.joint_angles_rad.tobytes() + _PLANT.corner_forces_n.tobytes())
    assert finals[0] == finals[1]
