"""The GA's driven plant (controllers.driven on the batched twin) against the full HIL (a
python-can Brain, the firmware over the simulated CAN bus, PDUs, actuators, ADCs, load cells,
posture plant): a controller scores there exactly what its run on the bench scores."""
import numpy as np
import pytest

from controllers.champion import BUNDLED_CTRNN, BUNDLED_HIL, bundled_champion_path, load_controller
from controllers.driven import run_episodes_driven
from controllers.evaluate import EpisodeConfig
from controllers.fitness import deviation_rad
from sim.posture import PostureParams

from _driven_hil import _run

PERT = np.array([0.3, 2.0, -0.2, 3.0, 0.4, 1.5, 0.3, 2.5])


def hil_score(legs, fell, episode, params):
    """The fitness integrand of controllers.evaluate over the bench's leg angles, up to the fall."""
    dt = params.dt_s
    steps = len(legs) if fell is None else int(round(fell / dt)) - 1
    d_ref = np.radians(episode.deviation_ref_deg)
    score = np.zeros(1)
    for leg in legs[:steps]:     # accumulated step by step, as the evaluation does
        score += dt * d_ref / (d_ref + deviation_rad(leg[None], params.target_leg_angles_rad))
    return float(score[0] / episode.episode_s)


@pytest.mark.parametrize("name", [BUNDLED_HIL, BUNDLED_CTRNN])
def test_the_driven_plant_scores_what_the_bench_does(name):
    """The HIL champion reads forces and pots (it skips the boot Corners frame: no JointState yet);
    the ideal-plant champion reads the forces alone and falls on the bench."""
    params, episode = PostureParams(), EpisodeConfig(episode_s=0.6, plant="driven")
    controller, _ = load_controller(bundled_champion_path(name))
    legs, fell, stats = _run(controller, PERT, episode.steps(params), 0)
    controller, _ = load_controller(bundled_champion_path(name))
    score, fall, _steps = run_episodes_driven(controller, PERT[None], params, episode, seed=0)
    assert score[0] == hil_score(legs, fell, episode, params)
    assert fall[0] == (np.inf if fell is None else fell)
    assert stats.waiting_for_pots == (1 if controller.n_inputs == 6 else 0)
