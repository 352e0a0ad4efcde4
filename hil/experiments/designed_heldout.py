"""The held-out table of docs/reproduction.md ("Beyond the paper: forces + ankle potentiometers"):
evolved CTRNNs (forces + ankle angles) and the hand-made leg-p genome (``controllers.designed``) on
each run's held-out sets, plain and through the run's own sensor path.

    python -m hil.experiments.designed_heldout RUN_DIR ... [--design] [--json]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from controllers.designed import leg_angle_p_genome
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.evolution import RunSettings, heldout_perturbations
from controllers.fitness import EpisodeConfig
from controllers.ga import GaConfig
from controllers.genome import arch_from_spec
from sim.posture import PostureParams


def _heldout_table(run_dirs: list, with_design: bool) -> list:
    """Rows per run: seed, train fitness, and on the run's held-out sets (20 s) success and mean
    time up, plain and through the run's own sensor path; with_design adds the leg-p genome alone."""
    params = PostureParams()
    rows = []
    for run in run_dirs:
        doc = json.loads((Path(run) / "champion.json").read_text())
        settings = RunSettings(arch_spec=doc["arch_spec"], ga=GaConfig(**doc["ga"]),
                               episode=EpisodeConfig(**doc["episode"]), seed=doc["seed"])
        arch = arch_from_spec(doc["arch_spec"])
        sets = heldout_perturbations(settings, params)
        path = EpisodeConfig(**doc["episode"])
        plain = EpisodeConfig(episode_s=path.episode_s)
        genomes = [("champion", np.array(doc["genome"]))]
        if with_design:
            genomes.append(("leg-p design", leg_angle_p_genome(arch, params)))
        for what, genome in genomes:
            row = {"run": str(run), "what": what, "seed": doc["seed"],
                   "train": doc["fitness"]["train"] if what == "champion" else None}
            for name, ep in (("plain", plain), ("sensor_path", path)):
                r = evaluate_population(InlineExecutor(), arch, genome[None, :], sets, ep, params)
                up = np.where(r.survived[0], ep.episode_s, r.fall_time_s[0])
                row[name] = {"success": float(r.survived[0].mean()), "mean_time_up_s": float(up.mean()),
                             "mean_score": float(r.score[0].mean())}
            rows.append(row)
    return rows


def main(argv=None) -> int:
    """``python -m hil.experiments.designed_heldout RUN_DIR ... [--design] [--json]``: the held-out table of
    docs/reproduction.md ("Beyond the paper: forces + ankle potentiometers")."""
    ap = argparse.ArgumentParser(prog="python -m hil.experiments.designed_heldout", description=main.__doc__)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--design", action="store_true", help="also the leg-p genome alone on each run's sets")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = _heldout_table(args.runs, args.design)
    if args.json:
        print(json.dumps(rows))
        return 0
    print("| run | controller | seed | train fitness | plain: success / mean time up "
          "| sensor path: success / mean time up |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        p, s = r["plain"], r["sensor_path"]
        train = "—" if r["train"] is None else f"{r['train']:.4f}"
        print(f"| {r['run']} | {r['what']} | {r['seed']} | {train} | {p['success'] * 100:.0f} % / "
              f"{p['mean_time_up_s']:.2f} s | {s['success'] * 100:.0f} % / {s['mean_time_up_s']:.2f} s |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
