"""``python -m hil.experiments.reality_gap`` (minutes) says each finished run on stderr; stdout is the table."""
from hil.experiments import reality_gap


def test_each_finished_run_is_one_line_on_stderr(capsys):
    assert reality_gap.main(["--seeds", "0", "1", "--duration", "0.5"]) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert [line.split(":")[1].strip() for line in err] == ["1/2 bundled seed 0", "2/2 bundled seed 1"]
    assert all("HIL up 0.500 s" in line and "s to go)" in line for line in err)
    assert captured.out.startswith("| controller | seed |") and "reality_gap:" not in captured.out
