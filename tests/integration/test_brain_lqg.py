"""The force-only LQG reference: the corner forces suffice for the pitch, not for the roll."""
import numpy as np

from controllers import ekf, lqg
from controllers.fitness import draw_perturbations
from sim.posture import PostureParams

PARAMS = PostureParams()


def test_filter_model_is_the_plants_linearised_step():
    ctl = lqg.ForceLqg(PARAMS)
    err = np.abs(np.linalg.eigvals(ctl._a_aug - ctl._gain @ ctl._c_aug @ ctl._a_aug))
    assert err.max() < 1.0  # the observer on the seen states + perturbations converges


def test_forces_plus_true_roll_balance_but_forces_alone_lose_the_roll():
    sets = draw_perturbations(np.random.default_rng([1, 2]), 3, PARAMS)
    seen = lqg.run_lqg(sets, PARAMS, 7.0, roll="true", delay_steps=2, quantum_n=0.02)
    assert seen["success_rate"] == 1.0 and seen["mean_abs_deviation_deg"] < 0.5
    blind = lqg.run_lqg(sets, PARAMS, 7.0, roll="model")
    falls = np.array(blind["fall_times_s"], dtype=float)
    assert np.all((falls > 2.0) & (falls < 7.0))


def test_ekf_on_the_exact_model_outlasts_the_linear_filter_but_not_20_s():
    sets = draw_perturbations(np.random.default_rng([1, 2]), 2, PARAMS)
    assert ekf.run_ekf(sets, PARAMS, 5.2)["success_rate"] == 1.0
    assert lqg.run_lqg(sets, PARAMS, 5.2, roll="model")["success_rate"] == 0.0
    quantized = ekf.run_ekf(sets, PARAMS, 8.0, force_noise_n=0.01, quantum_n=0.02)
    assert quantized["success_rate"] == 0.0
