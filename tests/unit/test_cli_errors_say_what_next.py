"""A newcomer's wrong first tries end in one line that says what to do next."""
import pytest

from hil.cli import main


@pytest.mark.parametrize("argv, what_next", [
    (["run", "--robot", "biped15"], "hil serve --robot biped15"),
    (["run", "--robot", "nope"], "copy hil/robots/posture_leg.toml"),
    (["run", "--controller", "nope.json"], "what hil evolve writes, DIR/champion.json"),
    (["evolve", "--resume", "nope"], "hil evolve prints it at start"),
    (["bench", "status", "-i", "socketcand", "-c", "hil0"], "--bus-kwargs host=HOST port=PORT"),
    (["bench", "status", "-i", "pcan", "-c", "PCAN_NO_SUCH_BUS"], "without -i the bench runs an emulated robot"),
])
def test_the_error_says_what_to_do_next(argv, what_next, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and what_next in err[0], err
