"""``hil evolve`` as the README writes it (no ``--out``) runs into a fresh, printed folder, and its
checkpoint and champion get the mode the umask gives (they were 0600: mkstemp's)."""
import os
import stat

from controllers.checkpoint import atomic_write_text
from hil.cli import main



def test_evolve_without_out_writes_a_fresh_folder_under_runs_and_says_where(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    old = os.umask(0o022)
    try:
        rc = main(["evolve", "--arch", "ffnn", "--population", "4", "--generations", "1", "--episode-s", "0.2",
                   "--train-sets", "1", "--heldout-sets", "1"])
    finally:
        os.umask(old)
    assert rc == 0
    err = capsys.readouterr().err
    (folder,) = (tmp_path / "runs").iterdir()
    assert folder.name.startswith("evolve-ffnn-")
    assert f"writing the run to runs/{folder.name}" in err
    for name in ("checkpoint.json", "champion.json"):
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o644, name


def test_the_default_folder_never_reuses_a_run(tmp_path):
    from hil.cli.evolve import default_out_dir
    first = default_out_dir("ctrnn", "20260101-000000", root=tmp_path)
    assert first == tmp_path / "evolve-ctrnn-20260101-000000"
    first.mkdir()
    assert default_out_dir("ctrnn", "20260101-000000", root=tmp_path).name == "evolve-ctrnn-20260101-000000-2"


def test_atomic_writes_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o640


def test_evolve_help_says_the_default_folder(capsys):
    import pytest
    with pytest.raises(SystemExit):
        main(["evolve", "--help"])
    assert "runs/evolve-<arch>-<YYYYmmdd-HHMMSS>" in " ".join(capsys.readouterr().out.split())
