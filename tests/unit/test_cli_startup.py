"""``hil --help`` (and every subcommand's help) starts without the heavy modules: the subcommand
modules import scipy, matplotlib, numba, numpy, python-can, cantools, asyncio where they are used,
not at start (checked in a fresh interpreter's ``sys.modules``, not by a wall time)."""
import json
import os
import subprocess
import sys

import pytest

HEAVY = ("numpy", "scipy", "matplotlib", "numba", "mujoco", "can", "cantools", "asyncio", "dask", "tqdm")
PROBE = """
import json, runpy, sys
argv, watched = json.loads(sys.argv[1]), set(json.loads(sys.argv[2]))
sys.argv = ["hil", *argv]
try:
    runpy.run_module("hil", run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
heavy = sorted({m.split(".")[0] for m in sys.modules} & watched)
print(json.dumps({"code": code, "heavy": heavy}), file=sys.stderr)
"""


@pytest.mark.parametrize("argv", [["--help"], ["evolve", "--help"], ["foot", "--help"], ["serve", "--help"],
                                  ["brain", "--help"], ["bus-load", "--help"],
                                  ["faults", "--help"]])
def test_help_imports_no_heavy_module(argv):
    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv), json.dumps(HEAVY)],
                          capture_output=True, text=True, env=os.environ, timeout=120)
    result = json.loads(done.stderr.strip().splitlines()[-1])
    assert result["code"] == 0 and "usage: hil" in done.stdout
    assert result["heavy"] == [], f"hil {' '.join(argv)} imported {result['heavy']}"
