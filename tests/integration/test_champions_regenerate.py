"""Every bundled champion is regenerated, byte for byte, by the ``hil evolve`` command it records."""
import json
import shlex

import pytest

from hil.brain.champion import BUNDLED_CTRNN, BUNDLED_HIL, bundled_champion_path
from hil.cli import main


@pytest.mark.slow
# the --plant driven evolution takes ~430 s of one core here (2026-12-16; its robots stand longer than
# the champion's before, 240-310 s): over the suite's 300 s default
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
