"""``hil bus-load``: worst-case bus load of the robot's periodic CAN traffic.

    hil bus-load [--dbc PATH] [--bitrate B] [--data-bitrate B] [--profile NAME | --robot NAME|PATH] [--json]
    e.g. hil bus-load --profile posture_leg; hil bus-load --robot biped15_fd

Each periodic message's share (worst-case frame bits with bit stuffing, Davis et al. 2007; for CAN
FD frames the timed bus's bound, the data phase at the data bit rate with BRS; cycle time; percent
of the bus's time), its worst-case frame time and worst-case latency (response time from queuing
to the end of the frame when every message is queued at once, Davis et al. 2007), and the total.
A robot file gives its bus's bit rates (``[bus]``); --bitrate/--data-bitrate override them. ``--profile`` selects one of the DBC's traffic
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
    parser.add_argument("-b", "--bitrate", type=int, help="(nominal) bit rate in bit/s (default: the robot's, else 1000000)")
    parser.add_argument("--data-bitrate", type=int, metavar="B",
                        help="CAN FD data phase bit rate in bit/s (default: the robot's; needed for FD frames)")
    parser.add_argument("--profile", metavar="NAME",
                        help="one of the DBC's traffic profiles, e.g. biped15, posture_leg "
                             "(default: every periodic message at its DBC cycle time)")
    parser.add_argument("--robot", metavar="NAME|PATH",
                        help="the traffic of a robot file ([traffic]; empty = every periodic message)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=_do_bus_load)


def _do_bus_load(args) -> int:
    import dbc
    from hil.bus.load import bus_load
    for flag, value in (("--bitrate", args.bitrate), ("--data-bitrate", args.data_bitrate)):
        if value is not None and value <= 0:
            raise CliError(f"{flag} must be positive, got {value}")
    if args.robot and args.profile:
        raise CliError("give --robot or --profile, not both")
    db = dbc.load(args.dbc)
    try:
        cycles = dbc.profile(args.profile, db) if args.profile else None
    except ValueError as exc:
        raise CliError(f"--{exc}") from None
    bitrate, data_bitrate = args.bitrate, args.data_bitrate
    if args.robot:
        from hil.robot import load_robot_spec
        spec = load_robot_spec(args.robot)
        cycles = spec.traffic_ms or None
        bitrate = bitrate or spec.bus.bitrate_bps
        data_bitrate = data_bitrate or spec.bus.data_bitrate_bps
    bitrate = bitrate or 1_000_000
    from hil.robot.spec import fd_messages
    fd = fd_messages(cycles if cycles is not None else [m.name for m in db.messages if m.cycle_time])
    if fd and data_bitrate is None:
        raise CliError(f"{fd[0]} is a CAN FD frame: give the data phase's bit rate with --data-bitrate")
    try:
        load = bus_load(db, bitrate=bitrate, cycle_times_ms=cycles, only=cycles, data_bitrate=data_bitrate)
    except ValueError as exc:
        what = f"robot {args.robot}" if args.robot else f"profile {args.profile}" if args.profile else "the DBC"
        raise CliError(f"{what} does not fit {args.dbc or 'robot.dbc'}: {exc}") from None
    if args.json:
        out = load.as_dict()
        out["profile"] = args.profile
        out["robot"] = args.robot
        print(json.dumps(out, indent=2))
        return 0
    print(f"{'ID':>6} {'message':<26} {'frame':>6} {'bytes':>5} {'bits':>5} {'wc us':>6} {'cycle ms':>9} "
          f"{'load %':>7} {'latency us':>10}")
    for m in load.messages:
        ident = f"{m.frame_id:08X}" if m.is_extended else f"0x{m.frame_id:03X}"
        kind = ("FD+BRS" if m.data_phase_bits else "FD") if m.is_fd else "CAN"
        latency = "miss" if m.worst_case_latency_ns is None else f"{m.worst_case_latency_ns / 1000:.0f}"
        print(f"{ident:>6} {m.name:<26} {kind:>6} {m.length_bytes:>5} {m.worst_case_bits:>5} "
              f"{m.worst_case_ns / 1000:>6.0f} {m.cycle_time_ms:>9g} {m.percent:>7.2f} {latency:>10}")
    title = (f"robot {args.robot}" if args.robot else f"profile {args.profile}" if args.profile
             else "all periodic messages")
    rates = f"{bitrate} bit/s" + (f", data {data_bitrate} bit/s" if data_bitrate else "")
    worst = load.max_latency_ns
    latency = "a message can miss its period" if worst is None else f"{worst / 1e6:.3f} ms"
    print(f"total ({title}, {rates}, worst-case stuffing): {load.total_percent:.2f} %; "
          f"worst-case latency {latency}")
    return 0
