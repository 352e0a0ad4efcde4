"""The champion ``hil run`` ships with: it balances over the bus, and its recorded command makes it."""
import json


from controllers.champion import BUNDLED_HIL, bundled_champion_path, load_controller
from hil.cli import main


def test_hil_champion_reads_forces_and_ankle_pots_and_was_evolved_on_the_driven_plant():
    controller, doc = load_controller(bundled_champion_path(BUNDLED_HIL))
    assert controller.n_inputs == 6 and doc["inputs"] == ["corner_forces_n", "ankle_angles_rad"]
    assert "--plant driven" in doc["command"] and f"--seed {doc['seed']}" in doc["command"]


def test_hil_run_with_the_bundled_champion_holds_the_posture(capsys):
    assert main(["run", "--duration", "3", "--seed", "1", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["balanced"] and s["mean_abs_deviation_deg"] < 1.0
    assert s["brain"]["waiting_for_pots"] == 1            # it waited for the first JointState
    assert not s["ideal_plant"]["balanced"]               # evolved for the drive, not the ideal plant
