"""The bundled forces + ankle-angle CTRNN champion (beyond the paper): it reads six inputs, both
engines agree over whole 20 s episodes, it balances, and its recorded command regenerates it."""
import json

import numpy as np

from controllers.champion import bundled_champion_path, load_controller
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.evolution import RunSettings, heldout_perturbations
from controllers.fitness import EpisodeConfig
from controllers.ga import GaConfig
from controllers.genome import arch_from_spec
from sim.posture import PostureParams, PosturePlant

NAME = "posture_ctrnn_ankle.json"


def test_ankle_champion_reads_forces_then_ankle_angles_and_holds_one_robot():
    controller, doc = load_controller(bundled_champion_path(NAME))
    assert doc["schema_version"] == 2 and doc["inputs"] == ["corner_forces_n", "ankle_angles_rad"]
    assert controller.n_inputs == 6 and controller.input_names[4:] == ("ankle_angle_x_rad", "ankle_angle_y_rad")
    assert doc["command"].startswith("hil evolve --arch ctrnn") and f"--seed {doc['seed']}" in doc["command"]
    params = PostureParams()
    plant = PosturePlant(params, n=1, perturbation=0)
    controller.reset(1)
    for _ in range(2000):   # 2 s, the one-robot controller API, no perturbation
        x = np.concatenate([plant.corner_forces_n, plant.ankle_angles_rad], axis=1)
        plant.step(controller.step(x, params.dt_s))
    assert not plant.fallen[0]
    assert np.all(np.abs(np.degrees(plant.leg_angles_rad[0]) - [0.0, 10.0]) < 0.5)


def test_engines_agree_over_whole_episodes_of_the_ankle_champion():
    doc = json.loads(bundled_champion_path(NAME).read_text())
    arch = arch_from_spec(doc["arch_spec"])
    params = PostureParams()
    settings = RunSettings(arch_spec=doc["arch_spec"], ga=GaConfig(**doc["ga"]),
                           episode=EpisodeConfig(**doc["episode"]), seed=doc["seed"])
    sets = heldout_perturbations(settings, params)[:2]
    genome = np.array(doc["genome"])[None, :]
    runs = [evaluate_population(InlineExecutor(), arch, genome, sets, EpisodeConfig(episode_s=20.0, engine=engine),
                                params) for engine in ("numpy", "fused")]
    np.testing.assert_allclose(runs[1].score, runs[0].score, rtol=1e-9)
    np.testing.assert_array_equal(runs[1].fall_time_s, runs[0].fall_time_s)
    assert runs[0].survived.all()
    # Through the sensor path a rounding-level difference between the engines (einsum vs loop
    # sums) now and then lands a reading on the other side of a 0.02 N / 0.05 deg step, so the
    # two 20 s runs are close, not equal (they agree to 1e-9 over short episodes: unit tests).
    path = [evaluate_population(InlineExecutor(), arch, genome, sets,
                                EpisodeConfig(**dict(doc["episode"], engine=engine)), params)
            for engine in ("numpy", "fused")]
    np.testing.assert_allclose(path[1].score, path[0].score, rtol=1e-2)
    assert path[0].survived.all() and path[1].survived.all()
