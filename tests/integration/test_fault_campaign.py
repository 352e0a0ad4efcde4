"""The fault campaign (``hil.fault_campaign``, ``hil faults``): every scenario of the library on
both bundled robots is a test (a scenario added to ``SCENARIOS`` is tested here without more
code), in lockstep on simulated time; and the campaign fails when the firmware does not react."""
import json
import tomllib

import pytest

from hil.cli import main
from hil.fault_campaign import SCENARIOS, run_scenario, scenario
from hil.robot import parse_robot, robot_path

ROBOTS = ("posture_leg", "biped15")


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("item", SCENARIOS, ids=lambda s: s.name)
def test_scenario(item, robot):
    result = run_scenario(item, robot)
    assert result.skipped is None, result.skipped      # every scenario applies to both bundled robots
    outcome = result.outcome
    assert result.passed, json.dumps(result.as_dict(), indent=1)
    assert outcome.after_ms is not None and outcome.after_ms >= 0.0
    if outcome.bound_ms is not None:
        assert outcome.after_ms <= outcome.bound_ms


def test_the_same_seed_measures_the_same_reaction():
    first, again = (run_scenario(scenario("bus_off"), "posture_leg", seed=3).as_dict() for _ in range(2))
    assert first == again


def test_a_robot_without_a_foot_says_the_load_cell_scenario_does_not_apply():
    doc = tomllib.loads(robot_path("biped15").read_text())
    doc["mcu"] = [m for m in doc["mcu"] if m["node"] == "MCU_SPINE"]
    doc["name"] = "spine_only"
    result = run_scenario(scenario("foot_load_cell_saturated"), parse_robot(doc, "spine_only.toml"))
    assert result.verdict == "n/a" and result.skipped == "no MCU of spine_only reads a foot"
    assert result.passed and result.outcome is None


def test_a_firmware_that_ignores_the_estop_fails_the_campaign(monkeypatch, capsys):
    from mcu_emulator.firmware import Firmware
    monkeypatch.setattr(Firmware, "_rx_estop", lambda self, can_id, data, t_ns: None)
    assert main(["faults", "--only", "estop", "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["result"] == "FAIL" and result["after_ms"] is None
    assert result["reaction"] == "no LeftLeg_Status State=FAULT Fault_EStop=ACTIVE"


def test_cli_json_one_object_per_scenario_and_exit_codes(capsys):
    assert main(["faults", "--robot", "biped15", "--only", "estop", "--only", "config_out_of_range", "--json"]) == 0
    out, err = capsys.readouterr()
    lines = [json.loads(line) for line in out.splitlines()]
    assert [r["scenario"] for r in lines] == ["estop", "config_out_of_range"]
    assert all(r["robot"] == "biped15" and r["result"] == "pass" for r in lines)
    assert lines[1]["reaction"] == "LeftLeg_SdoResponse ABORT VALUE_OUT_OF_RANGE (06090030h)"
    assert "hil faults biped15: estop pass" in err
    assert main(["faults", "--only", "no_such"]) == 2
    assert capsys.readouterr().err.startswith("hil faults: error: --only no_such: no such scenario (scenarios: ")
    assert main(["faults", "--robot", "no_such"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hil faults: error: --robot no_such:") and err.count("\n") == 1
