"""Every bundled champion is regenerated, byte for byte, by the ``hil evolve`` command it records."""
import json
import shlex

import pytest

from hil.brain.champion import BUNDLED_CTRNN, BUNDLED_HIL, bundled_champion_path
from hil.cli import main


@pytest.mark.slow
# the --plant driven evolution takes 240-310 s of one core on the 2-core CI machine (it varies by the hour):
# the suite's 300 s default would fail it on a slow hour
@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", [BUNDLED_CTRNN, "posture_ctrnn_ankle.json", BUNDLED_HIL])
def test_recorded_command_regenerates_the_bundled_champion(name, tmp_path, monkeypatch):
    bundled = bundled_champion_path(name)
    doc = json.loads(bundled.read_text())
    argv = shlex.split(doc["command"])
    assert argv[:2] == ["hil", "evolve"] and f"--seed {doc['seed']}" in doc["command"]
    monkeypatch.chdir(tmp_path)
    assert main(argv[1:]) == 0
    again = tmp_path / argv[argv.index("--out") + 1] / "champion.json"
    assert again.read_bytes() == bundled.read_bytes()
