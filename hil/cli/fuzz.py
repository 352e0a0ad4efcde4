"""``hil fuzz``: long fuzz runs of the socketcand server or the MCU firmware's frame handler.

    hil fuzz --target socketcand|firmware [--seconds N] [--seed S] [--save-dir DIR] [--json]

Example: ``nice hil fuzz --target firmware --seconds 300``.

Runs the same hypothesis properties as the suite's bounded fuzz tests (``hil.fuzzing``), in
batches with fresh seeds until N seconds have passed, printing progress on stderr. Every input that
breaks a property is shrunk by hypothesis to a small one, printed and saved as a regression case
``DIR/<target>/<crc>.json`` (default ``tests/fuzz_cases``; the suite replays every case there).
Exit status: 0 nothing found, 1 something found, 2 bad input.
"""
from __future__ import annotations

import json
import sys
import time
import traceback
from pathlib import Path

from hil.cli import CliError, example

# The targets (hil.fuzzing.STRATEGIES; named here so that `hil --help` works without hypothesis,
# a test extra) and the examples per batch.
BATCH_EXAMPLES = {"firmware": 100, "socketcand": 25}
PROGRESS_EVERY_S = 10.0


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("fuzz", help="fuzz the socketcand server or the firmware's frame handler",
                              description=__doc__, **example("hil fuzz --target firmware --seconds 10"))
    p.add_argument("--target", required=True, choices=sorted(BATCH_EXAMPLES), help="what to fuzz")
    p.add_argument("--seconds", type=float, default=60.0, help="how long to run (default 60)")
    p.add_argument("--seed", type=int, default=0, help="first batch's seed (default 0); batch k uses seed + k")
    p.add_argument("--save-dir", metavar="DIR", default="tests/fuzz_cases",
                   help="where failing inputs are kept (default tests/fuzz_cases)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_do_fuzz)


def _do_fuzz(args) -> int:
    if not args.seconds > 0:
        raise CliError(f"--seconds: must be positive, got {args.seconds:g}")
    try:
        import hypothesis  # noqa: F401
    except ImportError:
        raise CliError("needs hypothesis: pip install 'biped-hil[test]'") from None
    summary = fuzz(args.target, args.seconds, args.seed, Path(args.save_dir))
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary, args.seed))
    return 1 if summary["found"] else 0


def format_summary(summary: dict, seed: int) -> str:
    lines = [f"hil fuzz {summary['target']}: {summary['inputs']} inputs in {summary['wall_s']:.0f} s "
             f"({summary['batches']} batches, seeds {seed}..{seed + summary['batches'] - 1}), "
             f"{len(summary['found'])} found"]
    lines += [f"  {found['error']}\n    saved as {found['saved']}" for found in summary["found"]]
    return "\n".join(lines)


def fuzz(target: str, seconds: float, seed: int, save_dir: Path) -> dict:
    """Fuzz ``target`` for ``seconds``; returns the counts and what was found (and saved)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hypothesis_seed
    from hil import fuzzing

    strategy = fuzzing.STRATEGIES[target]
    state = {"inputs": 0, "last_failure": None}

    def prop(case):
        state["inputs"] += 1
        try:
            fuzzing.run_case(target, case)
        except Exception as exc:
            state["last_failure"] = (case, exc)   # hypothesis replays the shrunk case last
            raise

    found, seen_errors = [], set()
    started = time.monotonic()
    last_report = started
    batch = 0
    while time.monotonic() - started < seconds:
        run = settings(max_examples=BATCH_EXAMPLES[target], deadline=None, database=None,
                       phases=[Phase.generate, Phase.shrink], suppress_health_check=list(HealthCheck),
                       print_blob=False)(given(strategy)(prop))
        run = hypothesis_seed(seed + batch)(run)
        batch += 1
        state["last_failure"] = None
        try:
            run()
        except Exception as outer:   # the property broke: hypothesis has shrunk it
            case, exc = state["last_failure"] or (None, outer)
            error = _one_line(exc)
            if error not in seen_errors and case is not None:
                seen_errors.add(error)
                path = fuzzing.save_case(target, case, error, save_dir)
                found.append({"error": error, "saved": str(path), "seed": seed + batch - 1,
                              "traceback": "".join(traceback.format_exception(exc))[-2000:]})
                print(f"hil fuzz {target}: FOUND {error} (seed {seed + batch - 1}), saved as {path}",
                      file=sys.stderr, flush=True)
        now = time.monotonic()
        if now - last_report >= PROGRESS_EVERY_S:
            last_report = now
            print(f"hil fuzz {target}: {state['inputs']} inputs, {len(found)} found, "
                  f"{now - started:.0f}/{seconds:g} s", file=sys.stderr, flush=True)
    return {"target": target, "inputs": state["inputs"], "batches": batch,
            "wall_s": time.monotonic() - started, "found": found}


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:300]}" if text else type(exc).__name__
