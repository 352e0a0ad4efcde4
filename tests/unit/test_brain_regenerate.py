"""Generation digests and the regeneration comparisons (hil.cli.regenerate)."""
import numpy as np

from controllers.evolution import generation_digest
from hil.cli.regenerate import FITNESS_TOLERANCE, close_parting, first_parting


def test_digest_sees_one_ulp_in_any_gene_or_fitness():
    rng = np.random.default_rng(3)
    pop, fitness = rng.uniform(-1, 1, (6, 5)), rng.uniform(0, 1, 6)
    d = generation_digest(pop, fitness)
    assert len(d) == 16 and d == generation_digest(pop.copy(), fitness.copy())
    nudged = pop.copy()
    nudged[4, 2] = np.nextafter(nudged[4, 2], 2.0)
    assert generation_digest(nudged, fitness) != d
    assert generation_digest(pop, np.nextafter(fitness, 2.0)) != d


def _rows(n):
    return [{"generation": g, "best": 0.5 + g / 100, "mean": 0.2, "median": 0.1, "survived_all": 0,
             "robot_steps": 1000, "digest": f"{g:016x}"} for g in range(n)]


def test_first_parting_names_the_first_generation_and_field_that_differ():
    recorded = _rows(5)
    assert first_parting(recorded, _rows(3)) is None
    again = _rows(3)
    again[1]["mean"] = 0.2000000001
    again[2]["digest"] = "x"
    message = first_parting(recorded, again)
    assert message.startswith("generation 1 parts:") and "mean 0.2 -> 0.2000000001" in message
    assert first_parting(_rows(2), _rows(6)) == "generation 2: the recorded run has only 2 generations"


def test_close_parting_holds_within_the_tolerances_and_breaks_beyond():
    recorded = _rows(1)[0]
    near = dict(recorded, best=recorded["best"] + 0.5 * FITNESS_TOLERANCE, robot_steps=1005, digest="other")
    assert close_parting(recorded, near) is None
    far = dict(recorded, mean=recorded["mean"] - 2 * FITNESS_TOLERANCE)
    assert "mean" in close_parting(recorded, far)
    assert "robot_steps" in close_parting(recorded, dict(recorded, robot_steps=1020))


def test_regenerate_cli_checks_the_first_generation_and_refuses_bad_input(capsys):
    from hil.cli.regenerate import main
    assert main(["posture_ctrnn.json", "--generations", "1"]) == 0
    assert capsys.readouterr().out.startswith("posture_ctrnn.json: first 1 generations: as recorded")
    assert main(["nope.json", "--generations", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("regenerate: no bundled champion 'nope.json'") and "\n" not in err
