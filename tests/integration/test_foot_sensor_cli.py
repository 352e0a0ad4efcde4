"""``hil foot``: calibrate, make-calibration-data and step, through the real entry point."""
import json

import numpy as np
import pytest

from hil.cli import main


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_make_data_then_calibrate_json(tmp_path, capsys):
    path = tmp_path / "cal.csv"
    rc, out, _ = run(capsys, "foot", "make-calibration-data", str(path), "--seed", "5")
    assert rc == 0 and "calibration samples" in out
    rc, out, _ = run(capsys, "foot", "calibrate", str(path), "--json")
    assert rc == 0
    d = json.loads(out)
    assert np.array(d["T"]).shape == (3, 3) and len(d["offset"]) == 3
    assert d["rank"] == 4 and d["n_samples"] == 46
    assert d["residual_rms"]["Fz_N"] < 10.0 and d["condition_number"] > 1


def test_calibrate_text_output(tmp_path, capsys):
    path = tmp_path / "cal.csv"
    run(capsys, "foot", "make-calibration-data", str(path), "--ideal-sensor")
    rc, out, _ = run(capsys, "foot", "calibrate", str(path))
    assert rc == 0
    assert "Fz_N" in out and "condition number" in out and "residual rms" in out


def test_step_json_and_plot(tmp_path, capsys):
    png = tmp_path / "fig6.png"
    rc, out, _ = run(capsys, "foot", "step", "--json", "--seed", "2", "--plot", str(png), "--mounting-artifact")
    assert rc == 0
    d = json.loads(out)
    assert 1.05 <= d["peak_fz_bw"] <= 1.25
    assert d["peak_abs_mx_nm"] < 0.1 * d["peak_abs_my_nm"]
    assert d["mounting_artifact"] is True and d["post_step_mean_fz_n"] > 40
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_step_text(capsys):
    rc, out, _ = run(capsys, "foot", "step")
    assert rc == 0 and "peak |My|" in out


@pytest.mark.parametrize(
    "content, needle",
    [(None, "no such file"), ("a,b\n1,2\n", "missing column"), ("Fz_N,Mx_Nm,My_Nm,s1,s2,s3\n1,0,0,1,2,3\n", "too few"),
     (b"\xff\xfe\x00binary", "not a text CSV")],
)
def test_bad_calibration_file_is_one_line_exit_2(tmp_path, capsys, content, needle):
    path = tmp_path / "data.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    rc, out, err = run(capsys, "foot", "calibrate", str(path))
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err and err.startswith("hil foot: error:")


def test_degenerate_calibration_file_names_rank(tmp_path, capsys):
    path = tmp_path / "flat.csv"
    rows = ["Fz_N,Mx_Nm,My_Nm,s1,s2,s3"] + [f"{10 * i},0,0,{i},{i},{i}" for i in range(10)]
    path.write_text("\n".join(rows) + "\n")
    rc, _, err = run(capsys, "foot", "calibrate", str(path))
    assert rc == 2 and "rank" in err and "condition number" in err and err.count("\n") == 1


def test_bad_cutoff_exit_2(capsys):
    rc, _, err = run(capsys, "foot", "step", "--cutoff-hz", "900")
    assert rc == 2 and "cutoff" in err and err.count("\n") == 1
