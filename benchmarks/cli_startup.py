"""Start-up time of the ``hil`` command against the bare interpreter, side by side.

    python benchmarks/cli_startup.py [--repeat 7] [--tree DIR ...]

Each round runs, alternating, ``python -c pass`` (the interpreter's own start), ``python -m hil
--help`` on this tree and on every ``--tree DIR`` given (e.g. an export of an older commit, to see
a change side by side), each in a fresh process with ``PYTHONPATH`` set to its tree. Prints the
median and the spread of the wall times, and each command's median over the bare interpreter's.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def wall_s(argv: list[str], tree: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    subprocess.run(argv, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="rounds (default 7)")
    parser.add_argument("--tree", action="append", default=[], type=Path,
                        help="another source tree to time `hil --help` on (repeatable)")
    args = parser.parse_args()
    cases = [("python -c pass", [sys.executable, "-c", "pass"], HERE),
             ("hil --help (this tree)", [sys.executable, "-m", "hil", "--help"], HERE)]
    cases += [(f"hil --help ({tree})", [sys.executable, "-m", "hil", "--help"], tree.resolve()) for tree in args.tree]
    times: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    for _ in range(args.repeat):
        for name, argv, tree in cases:
            times[name].append(wall_s(argv, tree))
    floor = statistics.median(times[cases[0][0]])
    print(f"load average {os.getloadavg()[0]:.2f}, {args.repeat} rounds")
    for name, values in times.items():
        med = statistics.median(values)
        print(f"{name:<40} median {med:7.3f} s  min {min(values):7.3f}  max {max(values):7.3f}  "
              f"x{med / floor:6.1f} the bare interpreter")
    return 0


if __name__ == "__main__":
    sys.exit(main())
