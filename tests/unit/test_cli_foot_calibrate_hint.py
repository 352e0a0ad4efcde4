"""``hil foot calibrate`` needs a CSV that only ``hil foot make-calibration-data`` makes: its help and
its errors say so."""
from hil.cli import main


def test_a_missing_or_bad_csv_points_to_make_calibration_data(tmp_path, capsys):
    assert main(["foot", "calibrate", str(tmp_path / "nope.csv")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "hil foot make-calibration-data" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["foot", "calibrate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "missing column" in err and "hil foot make-calibration-data" in err


def test_the_hint_works_as_printed(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["foot", "make-calibration-data", "cal.csv"]) == 0
    assert main(["foot", "calibrate", "cal.csv"]) == 0
    assert "residual rms" in capsys.readouterr().out


def test_calibrate_help_names_where_the_csv_comes_from(capsys):
    import pytest
    with pytest.raises(SystemExit):
        main(["foot", "calibrate", "--help"])
    assert "hil foot make-calibration-data" in capsys.readouterr().out
