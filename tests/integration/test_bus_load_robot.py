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


def test_fd_robot_beside_the_classic_one(capsys):
    assert main(["bus-load", "--robot", "biped15_fd", "--json"]) == 0
    fd = json.loads(capsys.readouterr().out)
    assert main(["bus-load", "--robot", "biped15", "--json"]) == 0
    classic = json.loads(capsys.readouterr().out)
    assert fd["bitrate"] == classic["bitrate"] == 1_000_000 and fd["data_bitrate"] == 5_000_000
    assert round(classic["total_percent"], 2) == 46.88 and round(fd["total_percent"], 2) == 21.50
    assert (classic["max_latency_us"], fd["max_latency_us"]) == (3495.0, 2226.0)
    kinds = {m["name"]: m.get("is_fd", False) for m in fd["messages"]}
    assert sorted(n for n, is_fd in kinds.items() if is_fd) == sorted(
        f"{p}_{k}" for p in ("LeftLeg", "RightLeg", "Spine") for k in ("Setpoints", "JointStates"))
    assert main(["bus-load", "--robot", "biped15_fd"]) == 0
    text = capsys.readouterr().out
    assert "FD+BRS" in text and "data 5000000 bit/s" in text and "worst-case latency 2.226 ms" in text


def test_an_fd_profile_without_a_data_bit_rate_is_a_one_line_error(capsys):
    assert main(["bus-load", "--profile", "biped15_fd"]) == 2
    err = capsys.readouterr().err
    assert "LeftLeg_Setpoints is a CAN FD frame" in err and "--data-bitrate" in err and err.count("\n") == 1
    assert main(["bus-load", "--profile", "biped15_fd", "--data-bitrate", "5000000"]) == 0
