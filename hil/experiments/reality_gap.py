"""The reality gap: a controller on the paper's ideal plant against the full HIL, seed by seed.

    python -m hil.experiments.reality_gap [--controller FILE ...] [--seeds 0 1 2 3 4] [--duration 20] [--json]

For every controller and seed it runs ``hil run``'s experiment (Brain over the simulated CAN bus,
MCU firmware in TORQUE mode, LMD18200s, the differential lead-screw ankle, ADCs, load cells, the
posture plant) and the same controller on the ideal plant with the same perturbation (torques
applied exactly, forces read exactly, no delay), and reports time up and the paper's fitness.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from controllers.champion import BUNDLED_HIL, bundled_champion_path, load_controller
from hil.experiments.posture_run import run_posture_experiment
from hil.robot import load_robot_spec


def run_one(controller: str | None, seed: int, duration_s: float) -> dict:
    """One seed of ``controller`` (a file, or ``hil run``'s bundled one): time up and fitness on the
    full HIL (``hil run``'s experiment on posture_leg) and on the ideal plant."""
    path = controller or str(bundled_champion_path(BUNDLED_HIL))
    loaded, doc = load_controller(path)
    s = run_posture_experiment(loaded, doc, path, load_robot_spec("posture_leg"), duration_s, seed)
    ideal = s["ideal_plant"]
    return {"seed": seed, "hil_time_up_s": duration_s if s["balanced"] else s["fell_at_s"],
            "hil_fitness": s["fitness"], "ideal_time_up_s": duration_s if ideal["balanced"] else ideal["fell_at_s"],
            "ideal_fitness": ideal["fitness"]}


def _progress(done: int, total: int, name: str, row: dict, wall_s: float, stream=None) -> None:
    """One line on stderr per finished run (stdout stays the table): a run takes 10-25 s."""
    left_s = wall_s / done * (total - done)
    print(f"reality_gap: {done}/{total} {name} seed {row['seed']}: HIL up {row['hil_time_up_s']:.3f} s, "
          f"ideal plant up {row['ideal_time_up_s']:.3f} s ({wall_s:.0f} s wall, about {left_s:.0f} s to go)",
          file=stream if stream is not None else sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controller", nargs="*", default=[None], help="controller files (default: hil run's bundled one)")
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    report = {}
    total = len(args.controller) * len(args.seeds)
    t0 = time.perf_counter()
    for controller in args.controller:
        rows = []
        for seed in args.seeds:
            rows.append(run_one(controller, seed, args.duration))
            _progress(len(rows) + len(args.seeds) * len(report), total, controller or "bundled", rows[-1],
                      time.perf_counter() - t0)
        report[controller or "bundled"] = rows
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print("| controller | seed | ideal plant: time up (s) | fitness | full HIL: time up (s) | fitness |")
    print("|---|---|---|---|---|---|")
    for name, rows in report.items():
        for r in rows:
            print(f"| {name} | {r['seed']} | {r['ideal_time_up_s']:.3f} | {r['ideal_fitness']:.4f} | "
                  f"{r['hil_time_up_s']:.3f} | {r['hil_fitness']:.4f} |")
        mean = lambda k: float(np.mean([r[k] for r in rows]))
        print(f"| {name} | mean | {mean('ideal_time_up_s'):.3f} | {mean('ideal_fitness'):.4f} | "
              f"{mean('hil_time_up_s'):.3f} | {mean('hil_fitness'):.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
