"""Re-run a bundled champion's recorded ``hil evolve`` command and say whether, and where, it parts.

    python -m hil.cli.regenerate                                   # every bundled champion, whole runs
    python -m hil.cli.regenerate posture_ctrnn_hil.json --workers 2
    python -m hil.cli.regenerate --generations 3                   # only the first 3 generations
    python -m hil.cli.regenerate posture_ctrnn.json --write        # re-record the bundled file

A whole run must give the bundled file byte for byte. Every bundled champion carries its run's
history, one row per generation with the ``digest`` of that generation's population and fitness
(controllers.evolution.generation_digest), so a run that parts is reported at the first generation
whose row differs, and ``--generations N`` checks the first N generations in seconds (what the
test suite does; the whole runs take minutes each, timed in docs/benchmarks.md). Exit 0 when
every champion matched, 1 otherwise; ``--write`` replaces the bundled file with the whole run's
champion (only after a whole run).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from controllers.champion import BUNDLED_CHAMPIONS, bundled_champion_path, dumps_champion
from controllers.evolution import RunSettings, run_evolution
from controllers.executors import open_executor
from hil.cli.evolve import settings_from_command


def bundled_run(name: str) -> tuple[dict, RunSettings]:
    """The bundled champion's document and the run settings of the command it records."""
    if name not in BUNDLED_CHAMPIONS:
        raise ValueError(f"no bundled champion {name!r}; the bundled ones are {', '.join(BUNDLED_CHAMPIONS)}")
    doc = json.loads(bundled_champion_path(name).read_text(encoding="utf-8"))
    settings = settings_from_command(doc["command"])
    if settings.command != doc["command"] or settings.seed != doc["seed"]:
        raise ValueError(f"{name}: its command does not reproduce its own settings: {doc['command']!r}")
    return doc, settings


# On a host whose C library computes other last bits (another ``libm_fingerprint``: glibc's SSE2
# code on x86-64 CPUs without FMA) a run cannot be re-run to the bit. There the first generation
# (the same individuals, scored on that host) is compared within these bounds instead; measured
# with glibc's SSE2 code forced on an FMA host (docs/benchmarks.md): best 1.2e-3, mean 2.9e-4,
# robot steps 0.12 % apart for the ankle champion's run.
FITNESS_TOLERANCE = 5e-3
ROBOT_STEPS_TOLERANCE = 0.01


def close_parting(recorded: dict, again: dict) -> str | None:
    """``None`` when history row ``again`` is within the tolerances of ``recorded`` (fitness
    statistics within ``FITNESS_TOLERANCE``, robot steps within ``ROBOT_STEPS_TOLERANCE``)."""
    out = [f"{k} {recorded[k]!r} -> {again[k]!r}" for k in ("best", "mean", "median")
           if not abs(again[k] - recorded[k]) <= FITNESS_TOLERANCE]
    if not abs(again["robot_steps"] - recorded["robot_steps"]) <= ROBOT_STEPS_TOLERANCE * recorded["robot_steps"]:
        out.append(f"robot_steps {recorded['robot_steps']} -> {again['robot_steps']}")
    return None if not out else f"generation {again['generation']} beyond the tolerances: " + ", ".join(out)


def first_parting(recorded: list, again: list) -> str | None:
    """``None`` when every row of ``again`` equals the row of ``recorded`` for its generation;
    otherwise which generation parts first and how."""
    for row in again:
        g = row["generation"]
        if g >= len(recorded):
            return f"generation {g}: the recorded run has only {len(recorded)} generations"
        old = recorded[g]
        if old != row:
            fields = ", ".join(f"{k} {old.get(k)!r} -> {row.get(k)!r}" for k in sorted(set(old) | set(row))
                               if old.get(k) != row.get(k))
            return f"generation {g} parts: {fields}"
    return None


def regenerate(name: str, generations: int | None = None, executor=None) -> tuple[str | None, dict | None]:
    """Re-run bundled champion ``name`` (its first ``generations``, or all of it). Returns ``(what
    parts or None, the regenerated champion document (whole runs only))``."""
    doc, settings = bundled_run(name)
    recorded = doc.get("history")
    if recorded is None and generations is not None:
        raise ValueError(f"{name}: no recorded history (made before generation digests); "
                         "only a whole run can be compared (and re-recorded with --write)")
    result = run_evolution(settings, executor=executor, stop_after=generations)
    parting = None if recorded is None else first_parting(recorded, result.state.history)
    if result.finished and parting is None:
        again = dict(result.champion)
        if recorded is None:
            again.pop("history")
        if dumps_champion(again) != bundled_champion_path(name).read_text(encoding="utf-8"):
            parting = "the champion file differs: " + champion_difference(doc, again)
    return parting, result.champion


def champion_difference(old: dict, new: dict) -> str:
    """What differs between two champion documents: fitness, genes (count, largest ULP distance)."""
    import numpy as np
    a, b = np.array(old["genome"], dtype=float), np.array(new["genome"], dtype=float)
    parts = [f"train fitness {old['fitness']['train']!r} -> {new['fitness']['train']!r}"]
    if a.shape != b.shape:
        parts.append(f"genome length {a.size} -> {b.size}")
    else:
        ulps = np.abs(a.view(np.int64) - b.view(np.int64))
        parts.append(f"{int((ulps != 0).sum())} of {a.size} genes differ (largest {int(ulps.max())} ULP)")
    if old["fitness"].get("heldout") != new["fitness"].get("heldout"):
        parts.append(f"held-out {old['fitness'].get('heldout')} -> {new['fitness'].get('heldout')}")
    return "; ".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.cli.regenerate", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"bundled champions (default: all of "
                        f"{', '.join(BUNDLED_CHAMPIONS)})")
    parser.add_argument("--generations", type=int, default=None, metavar="N",
                        help="re-run only the first N generations and compare their history rows")
    parser.add_argument("--workers", type=int, default=None, help="evaluate in a pool of N processes")
    parser.add_argument("--write", action="store_true", help="replace the bundled file with the re-run's champion")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="also write each re-run's champion as DIR/NAME")
    args = parser.parse_args(argv)
    names = args.names or list(BUNDLED_CHAMPIONS)
    if args.generations is not None and args.generations < 1:
        parser.error(f"--generations: must be >= 1, got {args.generations}")
    if args.write and args.generations is not None:
        parser.error("--write needs a whole run (no --generations)")
    failed = 0
    try:
        with open_executor(None, args.workers) as executor:
            for name in names:
                t0 = time.perf_counter()
                parting, champion = regenerate(name, args.generations, executor)
                elapsed = time.perf_counter() - t0
                scope = "whole run" if args.generations is None else f"first {args.generations} generations"
                print(f"{name}: {scope}: {'as recorded' if parting is None else 'PARTS: ' + parting} "
                      f"({elapsed:.0f} s)", flush=True)
                failed += parting is not None
                if champion is not None and args.out is not None:
                    args.out.mkdir(parents=True, exist_ok=True)
                    (args.out / name).write_text(dumps_champion(champion), encoding="utf-8")
                if champion is not None and args.write:
                    bundled_champion_path(name).write_text(dumps_champion(champion), encoding="utf-8")
                    print(f"wrote {bundled_champion_path(name)}", flush=True)
    except ValueError as exc:
        print(f"regenerate: {exc}", file=sys.stderr)
        return 2
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
