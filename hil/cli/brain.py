"""``hil brain``: the posture Brain in its own process, against any python-can bus.

    hil brain [--controller FILE] -i socketcand -c hil0 --bus-kwargs host=127.0.0.1 port=29536 [--duration S]
              [--clear-fault]

With ``-i``, the Brain runs in realtime (the bus's own pace) against whatever serves the robot —
``hil serve --robot posture_leg``, vcan0, or the real robot's adapter. Without ``-i`` it runs
lockstep against an emulated posture_leg in this process (as ``hil run``, without the plant trace).
Exit status 1 when the run was not a good one: the bus was lost, no foot frames came, or the MCU
ended in FAULT (the statistics and a one-line warning are printed all the same).
"""
from __future__ import annotations

import json
import sys
import time

from hil.cli import CliError, example


def add_subparser(subparsers) -> None:
    from hil.benchlib.busopen import add_bus_arguments
    p = subparsers.add_parser("brain", help="run the posture Brain against a python-can bus",
                              description=__doc__.split("\n\n")[0],
                              **example("hil serve --robot posture_leg &",
                                        "hil brain -i socketcand -c hil0 --bus-kwargs host=127.0.0.1 port=29536",
                                        note="the robot served in one process, the Brain in another"))
    p.add_argument("--controller", metavar="FILE",
                   help="controller JSON (default: the bundled controllers/champions/posture_ctrnn_hil.json)")
    p.add_argument("--duration", metavar="S", type=float, default=10.0, help="seconds to run (default 10)")
    p.add_argument("--json", action="store_true", help="print the Brain's statistics as JSON")
    p.add_argument("--clear-fault", action="store_true",
                   help="write CLEAR_FAULT (SDO 2100h = 1) before NMT START (an MCU left in FAULT, e.g. by the watchdog "
                        "when a previous Brain stopped, ignores setpoints until then)")
    add_bus_arguments(p)
    p.set_defaults(func=_do_brain)


def _do_brain(args) -> int:
    import can

    import dbc
    from mcu_emulator import State
    from hil.brain.runtime import PostureBrain
    from hil.benchlib.busopen import open_bench_bus
    from hil.cli.run import checked_duration_and_controller

    path, controller, doc = checked_duration_and_controller(args)
    opened = open_bench_bus(args, error=CliError)
    bus = opened.bus
    db = dbc.load()
    realtime = not hasattr(bus, "sim_time_s")
    clock = time.monotonic if realtime else (lambda: bus.sim_time_s)
    arrivals = _arrival_watch(db) if realtime else None
    lost = None
    try:
        brain = PostureBrain(bus, controller, db, clock=clock,
                             on_message=None if arrivals is None else (lambda msg: arrivals.saw(msg.arbitration_id)))
        brain.start(clear_fault=args.clear_fault)
        brain.run(args.duration)
    except KeyboardInterrupt:
        pass
    except (OSError, can.CanError) as exc:   # e.g. the server went away: report what was done
        lost = exc
    finally:
        try:
            opened.close()
        except (OSError, can.CanError):
            pass
    stats = brain.stats
    out = {"bus": opened.description, "controller": path, "arch": doc.get("arch"),
           "duration_s": args.duration, **stats.to_dict()}
    late = arrivals.summary() if arrivals is not None else None
    if arrivals is not None:
        out["arrivals"] = arrivals.status()
    if lost is not None:
        reason = (str(lost).strip().splitlines() or [type(lost).__name__])[0]   # python-can appends a traceback
        out["warning"] = f"the bus connection was lost after {stats.steps} controller steps: {reason}"
    elif stats.corner_frames == 0:
        out["warning"] = "no foot-sensor frames received: is the robot on this bus?"
    elif stats.mcu_state == State.FAULT and stats.mcu_was_operational:   # faulted during this run
        faults = ", ".join(sorted(stats.mcu_faults)) or "no flag"
        why = (f"; {late}: this Brain's setpoints were late too" if late else
               "; the foot frames came on time" if arrivals is not None else "")
        out["warning"] = f"the MCU went to FAULT ({faults}) during the run{why}"
    elif stats.mcu_state == State.FAULT:   # the firmware's state values are the DBC's Status.State
        faults = ", ".join(sorted(stats.mcu_faults)) or "no flag"
        out["warning"] = (f"the MCU is in FAULT ({faults}) and ignores setpoints; "
                          f"--clear-fault clears it at start")
    if late and "warning" not in out:
        out["warning"] = late
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"hil brain on {opened.description}: {stats.steps} controller steps, "
              f"{stats.corner_frames} foot frames, {stats.missing_frames} missing, "
              f"{stats.send_errors} send errors; MCU state {stats.mcu_state}")
        if "warning" in out:
            print(f"  warning: {out['warning']}")
    ok = stats.corner_frames and lost is None and stats.mcu_state != State.FAULT
    return 0 if ok else 1


def _warn(line: str) -> None:
    print(f"hil brain: {line}", file=sys.stderr, flush=True)


def _arrival_watch(db):
    """The foot frames' arrival on the wall clock against their DBC cycle time (realtime only)."""
    from hil.realtime import ArrivalWatch
    corners = db.get_message_by_name("LeftFoot_Corners")
    return ArrivalWatch({corners.frame_id: (corners.name, (corners.cycle_time or 5) * 1_000_000)}, warn=_warn)
