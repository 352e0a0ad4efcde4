"""Lockstep real-time factor of two checkouts side by side (before / after a change).

    git worktree add /tmp/before <commit>
    python benchmarks/robot_rtf_ab.py /tmp/before . [--rounds 3] [--seconds 3]

Each case of ``benchmarks/robot_rtf.py`` runs in its own process with the checkout first on
``sys.path``, alternating before / after for ``--rounds`` rounds (so load drifts hit both); prints
the best of each and the ratio after / before. The cases run without ``robot_rtf``'s per-part
timers (their cost differs between checkouts); ``robot_rtf.py`` itself reports the parts.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
from pathlib import Path

CASES = {"posture_leg, MCU side alone": "robot_rtf.posture_leg(S, False)",
         "posture_leg, Brain + CTRNN": "robot_rtf.posture_leg(S, True)",
         "biped15, POSITION mode": "robot_rtf.biped15(S)"}


def run_case(checkout: Path, expr: str, seconds: float) -> float:
    # first run warms numba; the per-part timers are switched off (``Parts.wrap`` a no-op): each
    # costs two ``time.process_time`` calls (~1.3 us each here) per wrapped call, and the two
    # checkouts wrap different numbers of calls per tick
    code = (f"import robot_rtf; robot_rtf.Parts.wrap = lambda *args: None; S = {seconds!r}; "
            f"{expr}; print({expr})")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(checkout), str(checkout / "benchmarks")]))
    out = subprocess.run([sys.executable, "-c", code], cwd=checkout, env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(out.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    for d in (args.before, args.after):
        if not (d / "benchmarks" / "robot_rtf.py").is_file():
            parser.error(f"{d} is not a checkout with benchmarks/robot_rtf.py")
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    for name, expr in CASES.items():
        best = {"before": 0.0, "after": 0.0}
        for _ in range(args.rounds):
            for label, d in (("before", args.before), ("after", args.after)):
                best[label] = max(best[label], run_case(d.resolve(), expr, args.seconds))
        print(f"  {name}: before {best['before']:.2f}x, after {best['after']:.2f}x, "
              f"after/before {best['after'] / best['before']:.2f}")


if __name__ == "__main__":
    main()
