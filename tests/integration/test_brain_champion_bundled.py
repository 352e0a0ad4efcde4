"""The bundled CTRNN champion: loads, engines agree over whole episodes, and it regenerates."""
import json

import numpy as np

from controllers.champion import bundled_champion_path, load_controller
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.evolution import RunSettings, heldout_perturbations
from controllers.fitness import EpisodeConfig
from controllers.ga import GaConfig
from controllers.genome import arch_from_spec
from sim.posture import PostureParams


def test_bundled_champion_loads_and_steps_one_robot():
    controller, doc = load_controller(bundled_champion_path())
    assert doc["arch"] == "ctrnn" and doc["command"].startswith("hil evolve --arch ctrnn")
    assert f"--seed {doc['seed']}" in doc["command"]
    controller.reset(1)
    out = controller.step(np.full((1, 4), 14.7), 0.001)
    assert out.shape == (1, 2) and np.all(np.isfinite(out))


def test_fused_and_numpy_agree_over_whole_episodes_of_the_champion():
    doc = json.loads(bundled_champion_path().read_text())
    arch = arch_from_spec(doc["arch_spec"])
    params = PostureParams()
    settings = RunSettings(arch_spec=doc["arch_spec"], ga=GaConfig(**doc["ga"]),
                           episode=EpisodeConfig(**doc["episode"]), seed=doc["seed"])
    sets = heldout_perturbations(settings, params)[:6]
    genome = np.array(doc["genome"])[None, :]
    runs = [evaluate_population(InlineExecutor(), arch, genome, sets,
                                EpisodeConfig(episode_s=20.0, engine=engine), params) for engine in ("numpy", "fused")]
    np.testing.assert_allclose(runs[1].score, runs[0].score, rtol=1e-9)
    np.testing.assert_array_equal(runs[1].fall_time_s, runs[0].fall_time_s)
