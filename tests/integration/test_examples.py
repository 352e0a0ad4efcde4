"""The test files in examples/ (what a user copies) pass on the emulated robot in lockstep and,
unchanged, on the robot served by ``hil serve`` in its own process (realtime, socketcand).

Each target is one ``pytest examples/`` run in a subprocess, as a user would type it.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
EMULATOR_ONLY = 1                   # examples marked hil_emulator_only (skip when served)
SERVED_TOLERANCE_MS = 250.0         # --hil-tolerance-ms of the served run
# Above this lateness (the served robot's own report) the host could not pace the robot in
# realtime: a Brain's frames reach the emulated MCUs that late, as if the bus had stalled.
SERVED_LATENESS_LIMIT_MS = 100.0
_COUNTS = re.compile(r"(\d+) (passed|failed|skipped|error|errors)\b")
_LATENESS = re.compile(r"realtime lateness p99 ([\d.]+) ms, max ([\d.]+) ms")
_LAG = re.compile(r"frames reached the tests up to (\d+) ms later than the quickest one")


def _run_examples(*options: str, timeout_s: float) -> tuple[subprocess.CompletedProcess, dict]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:logging",
         "--rootdir", str(ROOT), str(EXAMPLES), *options],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout_s)
    counts = {kind.rstrip("s") if kind.startswith("error") else kind: int(n)
              for n, kind in _COUNTS.findall(proc.stdout.splitlines()[-1] if proc.stdout else "")}
    return proc, counts


def _example_count() -> int:
    return len(list(EXAMPLES.glob("test_*.py")))


def test_examples_pass_on_the_emulated_robot_in_lockstep():
    proc, counts = _run_examples(timeout_s=240)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert counts.get("skipped", 0) == 0 and counts.get("passed", 0) >= _example_count(), counts


@pytest.mark.realtime
@pytest.mark.timeout(300)
def test_examples_pass_unchanged_on_the_served_robot():
    proc, counts = _run_examples("--hil-serve", "--hil-tolerance-ms", str(SERVED_TOLERANCE_MS), timeout_s=240)
    # how late the robot ran by its own report, and how late its frames reached the tests
    worst = max([float(m[1]) for m in _LATENESS.findall(proc.stdout)] +
                [float(m) for m in _LAG.findall(proc.stdout)], default=0.0)
    if proc.returncode != 0 and worst > SERVED_LATENESS_LIMIT_MS:
        pytest.skip(f"the served robot ran or reached the tests up to {worst:.0f} ms late (limit "
                    f"{SERVED_LATENESS_LIMIT_MS:g} ms): this host could not pace it in realtime; {counts}")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert counts.get("skipped", 0) == EMULATOR_ONLY, counts
    assert counts.get("passed", 0) >= _example_count() - EMULATOR_ONLY, counts
    assert _LATENESS.search(proc.stdout) and _LAG.search(proc.stdout), "the plugin reports the lateness"
