"""Controller files: round trip, schema and version checks, one-line errors."""
import json

import numpy as np
import pytest

from controllers.champion import champion_document, dumps_champion, load_controller
from controllers.genome import CtrnnArch, FfnnArch


def _doc(arch, seed=0):
    genome = arch.random(np.random.default_rng(seed), 1)[0]
    return genome, champion_document(arch, genome, seed=seed, fitness={"train": 0.5, "heldout": None},
                                     ga={}, episode={}, command="hil evolve ...")


@pytest.mark.parametrize("arch", [FfnnArch(0), FfnnArch(3), CtrnnArch(8), CtrnnArch(10, variable=True)])
def test_round_trip_gives_the_same_controller(tmp_path, arch):
    genome, doc = _doc(arch)
    path = tmp_path / "c.json"
    path.write_text(dumps_champion(doc))
    loaded, read = load_controller(path)
    direct = arch.controller(genome[None, :])
    loaded.reset(1)
    direct.reset(1)
    rng = np.random.default_rng(1)
    for _ in range(20):
        f = rng.uniform(0, 30, (1, 4))
        np.testing.assert_array_equal(loaded.step(f, 0.001), direct.step(f, 0.001))
    for key in ("schema", "schema_version", "arch", "sizes", "weights", "parameters", "seed", "fitness", "command"):
        assert key in read


def test_wrong_schema_or_version_is_a_one_line_error(tmp_path):
    _genome, doc = _doc(CtrnnArch(6))
    cases = {"schema": dict(doc, schema="something.else"), "version": dict(doc, schema_version=99)}
    for name, bad in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError) as err:
            load_controller(path)
        assert "\n" not in str(err.value) and str(err.value).startswith("controller:")
    path = tmp_path / "junk.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not a JSON controller file"):
        load_controller(path)
    with pytest.raises(ValueError, match="no such file"):
        load_controller(tmp_path / "missing.json")
    broken = dict(doc, weights={"w": [[1.0, 2.0]]})
    path.write_text(json.dumps(broken))
    with pytest.raises(ValueError, match="controller:"):
        load_controller(path)
