"""``hil bus-load`` end to end through ``hil.cli.main``."""
import json

from hil.cli import main


def test_bus_load_json_full_robot(capsys):
    assert main(["bus-load", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["bitrate"] == 1_000_000 and out["profile"] is None
    assert abs(out["total_percent"] - sum(m["percent"] for m in out["messages"])) < 1e-9
    assert out["total_percent"] <= 50.0
    names = [m["name"] for m in out["messages"]]
    assert "Sync" in names and "EStop" not in names and "LeftLeg_SdoRequest" not in names


def test_bus_load_profile_text(capsys):
    assert main(["bus-load", "--profile", "posture_leg"]) == 0
    out = capsys.readouterr().out
    assert "LeftLeg_JointState0" in out and "RightLeg" not in out
    assert out.strip().splitlines()[-1].startswith("total (profile posture_leg")


def test_bus_load_bad_input_is_one_line_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.dbc"
    bad.write_text('VERSION ""\nBO_ x\n')
    assert main(["bus-load", "--dbc", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and "line 2" in err
    assert main(["bus-load", "--bitrate", "-5"]) == 2
