"""``hil evolve --plant driven``: the GA scores individuals on the HIL's drive and sensor model."""
import json

import pytest

from controllers.fitness import EpisodeConfig
from hil.cli import main


def test_evolve_on_the_driven_plant_records_it_and_is_deterministic(tmp_path, capsys):
    docs = []
    for name in ("a", "b"):
        argv = ["evolve", "--population", "6", "--generations", "2", "--seed", "3", "--episode-s", "0.5",
                "--heldout-sets", "2", "--plant", "driven", "--out", str(tmp_path / name), "--json"]
        assert main(argv) == 0
        capsys.readouterr()
        docs.append(json.loads((tmp_path / name / "champion.json").read_text()))
    assert "--plant driven" in docs[0]["command"] and docs[0]["episode"]["plant"] == "driven"
    docs[1]["command"] = docs[0]["command"]
    assert docs[0] == docs[1]


def test_driven_plant_refuses_the_ideal_plants_sensor_options():
    with pytest.raises(ValueError, match="own sensor path"):
        EpisodeConfig(plant="driven", input_delay_steps=2)
    with pytest.raises(ValueError, match="plant: expected one of"):
        EpisodeConfig(plant="mujoco")
    assert "plant" not in EpisodeConfig().to_dict()      # documents of ideal-plant runs unchanged
