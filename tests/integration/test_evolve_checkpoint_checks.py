"""``hil evolve --resume`` on checkpoints that are valid JSON but wrong: one-line errors naming the
field (exit 2, no traceback); a content checksum catches hand edits; old checkpoints without one
are accepted with a warning."""
import json

import pytest

from controllers.checkpoint import CHECKSUM_FIELD, content_checksum
from hil.cli import main

SMALL = ["--population", "6", "--episode-s", "0.3", "--train-sets", "2", "--heldout-sets", "2", "--seed", "5",
         "--neurons", "6"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("evolve") / "run"
    assert main(["evolve", "--generations", "2", "--out", str(out), *SMALL]) == 0
    return out


def _edited(tmp_path, run_dir, edit, reseal=True):
    doc = json.loads((run_dir / "checkpoint.json").read_text())
    edit(doc)
    if reseal:        # a consistent checksum, so the field check itself is what refuses it
        doc[CHECKSUM_FIELD] = content_checksum(doc)
    out = tmp_path / "edited"
    out.mkdir()
    (out / "checkpoint.json").write_text(json.dumps(doc))
    return out


def _set(path, value):
    def edit(doc):
        *parents, last = path
        node = doc
        for key in parents:
            node = node[key]
        node[last] = value
    return edit


@pytest.mark.parametrize("edit, field", [
    (_set(["generation"], -1), "generation: expected an integer >= 0, got -1"),
    (_set(["generation"], 3), "generation: 3 is past the run's 2 generations"),
    (_set(["generation"], "2"), "generation: expected an integer >= 0"),
    (lambda doc: doc["population"].pop(), "population: 5 individuals"),
    (_set(["population"], [[1.0, "x"]]), "population: expected a list of equally long lists"),
    (lambda doc: doc["population"][0].__setitem__(0, float("nan")), "population: holds a non-finite number"),
    (_set(["best", "fitness"], float("nan")), "best.fitness: expected a finite number, got nan"),
    (_set(["history", 0, "mean"], float("nan")), "history[0].mean: expected a finite number"),
    (_set(["rng_state"], {"bit_generator": "PCG64", "state": "garbage"}), "rng_state: not a numpy PCG64"),
    (_set(["rng_state"], {"bit_generator": "MT19937", "state": {}}), "rng_state: not a numpy PCG64"),
    (_set(["best", "generation"], 7), "best.generation: 7 is not one of the 2 finished generations"),
    (lambda doc: doc["history"].pop(), "history: 1 rows for 2 finished generations"),
    (lambda doc: doc["population"][0].__setitem__(0, 5.0), "population: genomes: gene outside [-1, 1]"),
])
def test_wrong_fields_are_one_line_errors_naming_the_field(tmp_path, capsys, run_dir, edit, field):
    out = _edited(tmp_path, run_dir, edit)
    capsys.readouterr()
    assert main(["evolve", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    assert err.startswith("hil evolve: error: resume: bad checkpoint") and field in err, err


def test_a_hand_edit_is_caught_by_the_checksum(tmp_path, capsys, run_dir):
    doc = json.loads((run_dir / "checkpoint.json").read_text())
    assert doc[CHECKSUM_FIELD] == content_checksum(doc)
    out = _edited(tmp_path, run_dir, _set(["best", "fitness"], 0.99), reseal=False)   # plausible, but edited
    capsys.readouterr()
    assert main(["evolve", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "checksum: does not match the content (edited by hand or damaged)" in err and "\n" not in err


def test_a_checkpoint_without_checksum_resumes_with_a_warning(tmp_path, capsys, run_dir):
    out = _edited(tmp_path, run_dir, lambda doc: doc.pop(CHECKSUM_FIELD), reseal=False)
    capsys.readouterr()
    assert main(["evolve", "--resume", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert "hil evolve: warning:" in captured.err and "has no checksum" in captured.err
    assert json.loads(captured.out)["generations"] == 2
