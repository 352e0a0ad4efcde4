"""Active sensing: the force-only EKF + LQR with a roll-torque dither balances the paper's model.

Without the dither the filter loses the roll (docs/reproduction.md: 7.1 s mean time up); with
the bundled file's 2 Nm, 10 Hz dither it holds the sets through the bench's 0.02 N force steps."""
import numpy as np
import pytest

from controllers import ekf
from controllers.champion import bundled_champion_path, load_controller
from controllers.evolution import HELDOUT_STREAM
from controllers.fitness import draw_perturbations
from sim.posture import PostureParams

PARAMS = PostureParams()
BUNDLED = "posture_ekf_dither.json"


def test_the_bundled_file_loads_as_a_force_only_ekf_with_its_dither():
    controller, doc = load_controller(bundled_champion_path(BUNDLED))
    assert isinstance(controller, ekf.EkfLqr) and controller.n_inputs == 4
    assert controller.filter_params.dither_nm == doc["parameters"]["dither_nm"] == 2.0
    assert doc["fitness"]["heldout"]["success_rate"] == 1.0 and doc["command"].startswith("python -m hil.experiments.ekf_champion")


@pytest.mark.slow
def test_the_dither_keeps_the_roll_where_the_same_filter_without_it_falls():
    _, doc = load_controller(bundled_champion_path(BUNDLED))
    sets = draw_perturbations(np.random.default_rng([1, HELDOUT_STREAM]), 2, PARAMS)
    quantum = doc["fitness"]["heldout"]["quantum_n"]
    dithered = ekf.run_ekf(sets, PARAMS, 20.0, quantum_n=quantum, **doc["parameters"])
    assert dithered["success_rate"] == 1.0
    blind = ekf.run_ekf(sets, PARAMS, 20.0, quantum_n=quantum, **{**doc["parameters"], "dither_nm": 0.0})
    assert all(t is not None and t < 20.0 for t in blind["fall_times_s"])


def test_bad_parameters_are_refused_naming_the_field(tmp_path):
    with pytest.raises(ValueError, match="dither_hz"):
        ekf.controller_from_parameters({"dither_hz": -1.0})
    with pytest.raises(ValueError, match="unknown ekf-lqr parameter 'dithr_nm'"):
        ekf.controller_from_parameters({"dithr_nm": 1.0})
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "hil.controller", "schema_version": 2, "inputs": ["corner_forces_n"], '
                   '"arch": "ekf-lqr", "parameters": {"force_noise_n": "x"}}')
    with pytest.raises(ValueError, match="ekf-lqr parameters must be numbers"):
        load_controller(bad)


def test_degenerate_forces_never_raise_and_give_finite_torques():
    controller = ekf.EkfLqr(PARAMS, ekf.EkfLqrParams(dither_nm=2.0))
    controller.reset(3)
    forces = np.array([[0.0, 0.0, 0.0, 0.0], [np.nan, 1.0, 2.0, 3.0], [1e9, -1e9, 0.0, 5.0]])
    for _ in range(50):
        torques = controller.step(forces, PARAMS.dt_s)
        assert torques.shape == (3, 2) and np.all(np.isfinite(torques))
        assert np.all(np.abs(torques) <= ekf.TORQUE_LIMIT_NM)


def test_the_filter_does_not_model_latency_one_ms_late_forces_topple_it():
    """The bench's sensor path is more than the 0.02 N steps: forces 1 ms late (the filter
    assumes none) bring the dithered EKF down within 2 s where on-time forces hold."""
    _, doc = load_controller(bundled_champion_path(BUNDLED))
    sets = draw_perturbations(np.random.default_rng([1, HELDOUT_STREAM]), 2, PARAMS)
    on_time = ekf.run_ekf(sets, PARAMS, 2.0, quantum_n=0.02, **doc["parameters"])
    late = ekf.run_ekf(sets, PARAMS, 2.0, quantum_n=0.02, delay_steps=1, **doc["parameters"])
    assert on_time["success_rate"] == 1.0 and late["success_rate"] == 0.0
    with pytest.raises(ValueError, match="delay_steps"):
        ekf.run_ekf(sets, PARAMS, 0.1, delay_steps=-1)
