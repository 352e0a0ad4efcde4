"""``hil fuzz``: finds a planted bug, shrinks it, saves it as a regression case that replays; and
every kept regression case under tests/fuzz_cases replays without breaking anything now."""
import json
from pathlib import Path

import pytest

from hil import fuzzing
from hil.cli import main
from hil.cli.fuzz import fuzz

CASES = Path(__file__).resolve().parents[1] / "fuzz_cases"


def test_a_planted_bug_is_found_shrunk_and_saved(tmp_path, monkeypatch):
    real = fuzzing.run_firmware_case

    def broken(case):
        if any(a[0] == "poll" for a in case[2]):
            raise RuntimeError("planted: poll_tx broke")
        real(case)
    monkeypatch.setattr(fuzzing, "run_firmware_case", broken)
    summary = fuzz("firmware", seconds=0.01, seed=0, save_dir=tmp_path)
    assert len(summary["found"]) == 1
    assert summary["found"][0]["error"] == "RuntimeError: planted: poll_tx broke"
    saved = Path(summary["found"][0]["saved"])
    target, case = fuzzing.decode_case(saved.read_text())
    assert target == "firmware"
    assert len(case[2]) <= 2 and ("poll", 0) in case[2], case     # shrunk to (nearly) the one that matters
    with pytest.raises(RuntimeError, match="planted"):
        fuzzing.run_case(target, case)


def test_the_cli_names_every_fuzz_target():
    from hil.cli.fuzz import BATCH_EXAMPLES
    assert sorted(BATCH_EXAMPLES) == sorted(fuzzing.STRATEGIES)


def test_the_cli_refuses_bad_input(capsys):
    assert main(["fuzz", "--target", "firmware", "--seconds", "-1"]) == 2
    assert "--seconds: must be positive" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["fuzz", "--target", "nothing"])


def test_the_cli_runs_and_reports(tmp_path, capsys):
    assert main(["fuzz", "--target", "socketcand", "--seconds", "0.01", "--save-dir", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["target"] == "socketcand" and summary["inputs"] >= 1 and summary["found"] == []


KEPT = sorted(CASES.glob("*/*.json")) or [
    pytest.param(None, marks=pytest.mark.skip(reason="no fuzz regression case kept yet (tests/fuzz_cases)"))]


@pytest.mark.parametrize("path", KEPT, ids=lambda p: f"{p.parent.name}/{p.name}" if p else "none")
def test_kept_regression_cases_replay(path):
    target, case = fuzzing.decode_case(path.read_text())
    fuzzing.run_case(target, case)
