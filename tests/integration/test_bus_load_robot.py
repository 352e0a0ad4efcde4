"""``hil bus-load --robot``: the traffic a robot file declares, at or under half the bus."""
import json

import pytest

from hil.cli import main


@pytest.mark.parametrize("robot, messages", [("posture_leg", 8), ("biped15", None)])
def test_robot_traffic_fits_in_half_the_bus(robot, messages, capsys):
    assert main(["bus-load", "--robot", robot, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == robot and 30.0 < out["total_percent"] <= 50.0
    if messages is not None:          # posture_leg.toml: its eight periodic messages (with the heartbeat)
        assert len(out["messages"]) == messages
        corners = next(m for m in out["messages"] if m["name"] == "LeftFoot_Corners")
        assert corners["cycle_time_ms"] == 1.0


def test_unknown_robot_and_both_flags_are_one_line_errors(capsys):
    assert main(["bus-load", "--robot", "hexapod"]) == 2
    assert main(["bus-load", "--robot", "biped15", "--profile", "biped15"]) == 2
    err = capsys.readouterr().err
    assert "robot 'hexapod'" in err and "not both" in err and err.count("\n") == 2
