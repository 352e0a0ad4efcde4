"""``hil evolve --robot biped15 --plant driven``: a tiny evolution on the batched biped15 twin
(MuJoCo, one model per robot) writes its run folder like a posture run, its champion loads and
scores on the biped task what the run recorded, and the same seed gives the same run."""
import json

import numpy as np

from controllers.champion import load_controller
from controllers.checkpoint import CHECKPOINT_NAME, load_checkpoint
from controllers.driven import evaluate_driven
from controllers.evolution import RunSettings, generation_digest, training_perturbations
from controllers.genome import arch_from_spec
from hil.cli import main
from sim.posture import PostureParams

ARGV = ["evolve", "--robot", "biped15", "--plant", "driven", "--population", "4", "--generations", "1",
        "--train-sets", "1", "--heldout-sets", "1", "--episode-s", "0.2", "--seed", "3", "--json"]


def _run(out, capsys):
    assert main([*ARGV, "--out", str(out)]) == 0
    return json.loads(capsys.readouterr().out)


def test_biped15_evolves_on_its_twin_and_the_same_seed_repeats_it(tmp_path, capsys):
    first = _run(tmp_path / "a", capsys)
    for name in (CHECKPOINT_NAME, "champion.json", "fitness.png"):
        assert (tmp_path / "a" / name).stat().st_size > 0, name
    state = load_checkpoint(tmp_path / "a")
    assert state.generation == 1 and state.population.shape[0] == 4
    controller, doc = load_controller(tmp_path / "a" / "champion.json")
    assert doc["episode"]["robot"] == "biped15" and doc["episode"]["plant"] == "driven"
    assert "--robot biped15" in doc["command"]
    controller.reset(1)
    assert controller.step(np.array([doc["parameters"]["force_offset_n"]]), 1e-3).shape == (1, 2)
    # the offsets are the biped's rest load (both feet carry about a quarter of its weight each
    # corner pair), not the posture leg's 26.07 / 3.36 N
    assert all(20.0 < f < 35.0 for f in doc["parameters"]["force_offset_n"])
    assert 0.0 < first["fitness_train"] <= 1.0 and first["robot_steps"] > 0
    # the population scores on the biped task what the run recorded (a robot's sensor noise
    # depends on its place in the batch, so the whole population, in the run's order)
    settings = RunSettings.from_json(state.run)
    arch = arch_from_spec(settings.arch_spec)
    again = evaluate_driven(arch, state.population, training_perturbations(settings, PostureParams()),
                            settings.episode)
    assert generation_digest(state.population, again.fitness) == doc["history"][0]["digest"]
    assert again.fitness.max() == doc["fitness"]["train"]
    assert doc["genome"] == state.population[int(np.argmax(again.fitness))].tolist()
    second = _run(tmp_path / "b", capsys)
    doc_b = json.loads((tmp_path / "b" / "champion.json").read_text())
    assert doc_b["genome"] == doc["genome"] and doc_b["fitness"] == doc["fitness"]
    assert [r["digest"] for r in doc_b["history"]] == [r["digest"] for r in doc["history"]]
    assert second["robot_steps"] == first["robot_steps"]


def test_robots_that_fall_leave_the_batch_without_changing_anyone_s_score(monkeypatch):
    """Without sensor noise a robot's episode does not depend on the batch: cutting the fallen out
    (controllers.fitness.record_falls) scores every robot as keeping them all does."""
    import hil  # noqa: F401  (registers the twin)
    from controllers import fitness
    from controllers.fitness import EpisodeConfig, draw_perturbations
    from controllers.genome import make_arch
    arch = make_arch("ctrnn", inputs="share", force_scale_n=30.0)
    genomes = arch.random(np.random.default_rng(5), 3)
    sets = draw_perturbations(np.random.default_rng(6), 2, PostureParams())
    episode = EpisodeConfig(episode_s=1.5, plant="driven", robot="biped15")
    cut = evaluate_driven(arch, genomes, sets, episode, sensor_noise=False)
    assert 2 <= (~cut.survived).sum() < cut.survived.size    # enough fell to cut the batch (a quarter), some stayed up
    monkeypatch.setattr(fitness, "COMPACT_FRACTION", 2.0)    # never cut the batch down
    kept = evaluate_driven(arch, genomes, sets, episode, sensor_noise=False)
    assert kept.score.tolist() == cut.score.tolist()
    assert kept.fall_time_s.tolist() == cut.fall_time_s.tolist()
    assert kept.robot_steps == cut.robot_steps
