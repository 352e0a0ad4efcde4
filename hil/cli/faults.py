"""``hil faults``: the fault campaign: break the emulated robot on purpose, measure the reaction.

    hil faults [--robot NAME|PATH] [--only NAME ...] [--seed N] [--json]
    e.g. hil faults --robot biped15 --only estop --only bus_off

Each scenario of ``hil.fault_campaign`` runs on a fresh robot in lockstep (simulated time, exact
and repeatable): the fault is injected at a known instant and the first frame on the bus that
shows the expected safe reaction is timed against a bound made of the firmware's own numbers.
Prints a table (``--json``: one JSON object per scenario and line); progress on stderr.
Scenarios: {names}.
Exit status: 0 every scenario passed (or does not apply to the robot), 1 one failed, 2 bad input.
"""
from __future__ import annotations

import json
import sys
import time

from hil.cli import CliError, example
from hil.fault_campaign import SCENARIO_NAMES


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("faults", help="run the fault campaign on the emulated robot",
                              description=__doc__.format(names=", ".join(SCENARIO_NAMES)),
                              **example("hil faults", "hil faults --robot biped15 --only estop --json"))
    p.add_argument("--robot", metavar="NAME|PATH", default="posture_leg",
                   help="bundled robot name or robot file (default posture_leg)")
    p.add_argument("--only", metavar="NAME", action="append",
                   help="run only this scenario (repeatable; default: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the robot and the bus (default 0)")
    p.add_argument("--json", action="store_true", help="one JSON object per scenario and line")
    p.set_defaults(func=_do_faults)


def _do_faults(args) -> int:
    from hil.fault_campaign import format_table, run_campaign
    from hil.robot import load_robot_spec
    for name in args.only or ():
        if name not in SCENARIO_NAMES:
            raise CliError(f"--only {name}: no such scenario (scenarios: {', '.join(SCENARIO_NAMES)})")
    try:
        spec = load_robot_spec(args.robot)
    except (ValueError, OSError) as exc:
        raise CliError(f"--robot {args.robot}: {exc}") from None
    started = time.monotonic()

    def progress(result) -> None:
        print(f"hil faults {spec.name}: {result.scenario} {result.verdict} "
              f"({time.monotonic() - started:.1f} s)", file=sys.stderr, flush=True)

    results = run_campaign(spec, only=args.only, seed=args.seed, progress=progress)
    wall_s = time.monotonic() - started
    if args.json:
        for result in results:
            print(json.dumps(result.as_dict()))
    else:
        print(format_table(results))
        failed = [r.scenario for r in results if not r.passed]
        print(f"\n{len(results) - len(failed)} of {len(results)} passed on {spec.name} "
              f"in {wall_s:.1f} s wall" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 0 if all(r.passed for r in results) else 1
