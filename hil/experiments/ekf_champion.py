"""The force-only EKF + LQR (``controllers.ekf``) measured on the held-out sets of several GA
seeds, and optionally written as a controller file (the bundled ``posture_ekf_dither.json`` records
the command that made it).

    python -m hil.experiments.ekf_champion [--seeds 1 2 3 4 5] [--dither-nm 2 ...] [--out FILE] [--json]
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from controllers.champion import dumps_champion
from controllers.ekf import EkfLqrParams, controller_document, run_ekf
from controllers.evolution import HELDOUT_STREAM
from controllers.fitness import draw_perturbations
from sim.posture import PostureParams


def main(argv: list[str] | None = None) -> int:
    """Measure the EKF + LQR on the held-out sets of several seeds; optionally write its file."""
    ap = argparse.ArgumentParser(prog="python -m hil.experiments.ekf_champion", description=main.__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5],
                    help="held-out sets of these GA seeds (20 each, as hil evolve draws them)")
    ap.add_argument("--sets", type=int, default=20, help="held-out sets per seed (default 20)")
    ap.add_argument("--episode-s", type=float, default=20.0)
    ap.add_argument("--quantum-n", type=float, default=0.0,
                    help="round the forces the filter reads to this step (0.02 = the bench's DBC scaling)")
    ap.add_argument("--delay-steps", type=int, default=0, help="the forces reach the filter this many ms late")
    ap.add_argument("--noise-n", type=float, default=0.0, help="Gaussian noise (std, N) on the forces it reads")
    defaults = EkfLqrParams()
    for f in fields(EkfLqrParams):
        ap.add_argument("--" + f.name.replace("_", "-"), type=float, default=getattr(defaults, f.name))
    ap.add_argument("--out", metavar="FILE", help="write the controller file here")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        fp = EkfLqrParams(**{f.name: getattr(args, f.name) for f in fields(EkfLqrParams)})
        if args.sets < 1 or args.episode_s <= 0 or args.quantum_n < 0 or args.delay_steps < 0 or args.noise_n < 0:
            raise ValueError("--sets must be >= 1, --episode-s > 0, --quantum-n, --delay-steps and --noise-n >= 0")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    params = PostureParams()
    per_seed = []
    for seed in args.seeds:
        sets = draw_perturbations(np.random.default_rng([seed, HELDOUT_STREAM]), args.sets, params)
        r = run_ekf(sets, params, args.episode_s, quantum_n=args.quantum_n, delay_steps=args.delay_steps,
                    noise_n=args.noise_n, seed=seed, **asdict(fp))
        up = [args.episode_s if t is None else t for t in r["fall_times_s"]]
        per_seed.append({"seed": seed, "success_rate": r["success_rate"], "mean_time_up_s": r["mean_time_up_s"],
                         "best_time_up_s": float(max(up))})
        if not args.json:
            print(f"seed {seed}: {r['success_rate'] * 100:.0f} % held {args.episode_s:g} s, "
                  f"mean time up {r['mean_time_up_s']:.2f} s", file=sys.stderr, flush=True)
    heldout = {"seeds": args.seeds, "sets_per_seed": args.sets, "episode_s": args.episode_s,
               "quantum_n": args.quantum_n, "delay_steps": args.delay_steps, "noise_n": args.noise_n,
               "per_seed": per_seed,
               "success_rate": float(np.mean([r["success_rate"] for r in per_seed])),
               "mean_time_up_s": float(np.mean([r["mean_time_up_s"] for r in per_seed])),
               "best_time_up_s": float(max(r["best_time_up_s"] for r in per_seed))}
    if args.out:
        command = "python -m hil.experiments.ekf_champion " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
        Path(args.out).write_text(dumps_champion(controller_document(fp, heldout=heldout, command=command)),
                                  encoding="utf-8")
    if args.json:
        print(json.dumps(heldout, indent=1))
    else:
        print(f"{heldout['success_rate'] * 100:.0f} % of {len(args.seeds) * args.sets} held-out sets held "
              f"{args.episode_s:g} s, mean time up {heldout['mean_time_up_s']:.2f} s, "
              f"best {heldout['best_time_up_s']:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
