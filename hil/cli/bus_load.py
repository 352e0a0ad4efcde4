"""``hil bus-load``: worst-case bus load of the robot's periodic CAN traffic.

    hil bus-load [--dbc PATH] [--bitrate B] [--profile NAME | --robot NAME|PATH] [--json]
    e.g. hil bus-load --profile posture_leg

Each periodic message's share (worst-case frame bits with bit stuffing, Davis et al. 2007; cycle
time; percent of the bit rate) and the total. ``--profile`` selects one of the DBC's traffic
profiles (which messages exist at which rate: the ``GenMsgCycleTime_<profile>`` attributes, e.g.
biped15, posture_leg); without it every periodic message of the DBC counts at its GenMsgCycleTime.
"""
from __future__ import annotations

import json

from hil.cli import CliError, example


def add_subparser(subparsers) -> None:
    parser = subparsers.add_parser(
        "bus-load", help="worst-case CAN bus load of the DBC's periodic messages",
        description=__doc__, **example("hil bus-load --robot posture_leg"))
    parser.add_argument("--dbc", metavar="PATH", help="DBC file (default: the shipped robot.dbc)")
    parser.add_argument("-b", "--bitrate", type=int, default=1_000_000, help="bit rate in bit/s (default 1000000)")
    parser.add_argument("--profile", metavar="NAME",
                        help="one of the DBC's traffic profiles, e.g. biped15, posture_leg "
                             "(default: every periodic message at its DBC cycle time)")
    parser.add_argument("--robot", metavar="NAME|PATH",
                        help="the traffic of a robot file ([traffic]; empty = every periodic message)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=_do_bus_load)


def _do_bus_load(args) -> int:
    import dbc
    if args.bitrate <= 0:
        raise CliError(f"--bitrate must be positive, got {args.bitrate}")
    if args.robot and args.profile:
        raise CliError("give --robot or --profile, not both")
    db = dbc.load(args.dbc)
    try:
        cycles = dbc.profile(args.profile, db) if args.profile else None
    except ValueError as exc:
        raise CliError(f"--{exc}") from None
    if args.robot:
        from hil.robot import load_robot_spec
        cycles = load_robot_spec(args.robot).traffic_ms or None
    try:
        load = dbc.bus_load(db, bitrate=args.bitrate, cycle_times_ms=cycles, only=cycles)
    except ValueError as exc:
        what = f"robot {args.robot}" if args.robot else f"profile {args.profile}"
        raise CliError(f"{what} does not fit {args.dbc or 'robot.dbc'}: {exc}") from None
    if args.json:
        out = load.as_dict()
        out["profile"] = args.profile
        out["robot"] = args.robot
        print(json.dumps(out, indent=2))
        return 0
    print(f"{'ID':>6} {'message':<26} {'bytes':>5} {'bits':>5} {'cycle ms':>9} {'load %':>7}")
    for m in load.messages:
        ident = f"{m.frame_id:08X}" if m.is_extended else f"0x{m.frame_id:03X}"
        print(f"{ident:>6} {m.name:<26} {m.length_bytes:>5} {m.worst_case_bits:>5} "
              f"{m.cycle_time_ms:>9g} {m.percent:>7.2f}")
    title = (f"robot {args.robot}" if args.robot else f"profile {args.profile}" if args.profile
             else "all periodic messages")
    print(f"total ({title}, {args.bitrate} bit/s, worst-case stuffing): {load.total_percent:.2f} %")
    return 0
