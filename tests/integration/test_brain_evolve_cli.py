"""``hil evolve``: outputs, bad input (one line, exit 2), resume after SIGKILL of a real process."""
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from controllers.champion import load_controller
from hil.cli import main

SMALL = ["--population", "6", "--episode-s", "0.4", "--train-sets", "2", "--heldout-sets", "2", "--seed", "5"]


def _strip(doc):
    return {k: v for k, v in doc.items() if k != "command"}


def test_evolve_writes_champion_plot_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evolve", "--arch", "ctrnn-var", "--neurons", "8", "--generations", "2", "--out", str(out),
                 "--json", *SMALL]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["arch"] == "ctrnn-var" and summary["generations"] == 2
    for name in ("champion.json", "fitness.png", "checkpoint.json"):
        assert (out / name).is_file()
    controller, doc = load_controller(out / "champion.json")
    assert doc["schema"] == "hil.controller" and doc["schema_version"] == 1 and doc["seed"] == 5
    assert doc["command"].startswith("hil evolve --arch ctrnn-var --neurons 8 --population 6 --generations 2")
    controller.reset(1)
    assert controller.step(np.full((1, 4), 14.7), 0.001).shape == (1, 2)


@pytest.mark.parametrize("argv, words", [
    (["--population", "1"], "population"),
    (["--generations", "0"], "generations"),
    (["--episode-s", "-1"], "episode_s"),
    (["--neurons", "3"], "n_neurons"),
    (["--workers", "0"], "workers"),
    (["--executor", "ftp://host"], "dask://HOST:PORT"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, words):
    assert main(["evolve", "--out", str(tmp_path / "x"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and "Traceback" not in err


def test_resume_errors(tmp_path, capsys):
    assert main(["evolve", "--resume", str(tmp_path / "nothing")]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    out = tmp_path / "run"
    assert main(["evolve", "--generations", "1", "--out", str(out), *SMALL]) == 0
    assert main(["evolve", "--resume", str(out), "--arch", "ffnn"]) == 2
    assert "--arch" in capsys.readouterr().err
    assert main(["evolve", "--generations", "1", "--out", str(out), *SMALL]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["evolve", "--resume", str(out)]) == 0  # a finished run resumes to the same champion


def test_unreachable_dask_exit_2(tmp_path, capsys):
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["evolve", "--out", str(tmp_path / "d"), "--executor", f"dask://127.0.0.1:{port}",
                 "--executor-timeout", "0.5", *SMALL])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "no Dask scheduler answers" in err and "\n" not in err


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_gives_the_same_champion(tmp_path):
    args = ["--arch", "ctrnn", "--generations", "30", *SMALL]
    whole = tmp_path / "whole"
    assert main(["evolve", *args, "--out", str(whole)]) == 0
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hil", "evolve", *args, "--out", str(killed)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        for line in proc.stderr:  # one line per finished generation (stderr is not a terminal)
            if line.startswith("generation 2/30"):
                os.kill(proc.pid, signal.SIGKILL)
                break
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (killed / "champion.json").exists()
    state = json.loads((killed / "checkpoint.json").read_text())
    assert 2 <= state["generation"] < 30
    assert main(["evolve", "--resume", str(killed)]) == 0
    a = json.loads((whole / "champion.json").read_text())
    b = json.loads((killed / "champion.json").read_text())
    assert _strip(a) == _strip(b)
    assert b["command"].endswith(f"--out {killed}")
