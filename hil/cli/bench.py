"""``hil bench``: bench scripts against any python-can bus (default: an emulated robot in-process).

    hil bench step   [--joint NAME] --amplitude-deg A [--plot PNG] [--json]
    hil bench sweep  [--joint NAME] [--f-min-hz F] [--f-max-hz F] [--points N] [--amplitude-deg A] [--plot PNG] [--json]
    hil bench sniff  [--duration S] [--count N] [--json]
    hil bench status [--duration S] [--start] [--json]
    hil bench reset  [--timeout S] [--json]

Bus flags as python-can's tools: ``-i/--interface``, ``-c/--channel``, ``-b/--bitrate``,
``--bus-kwargs NAME=VALUE ...`` (e.g. ``-i socketcand -c hil0 --bus-kwargs host=127.0.0.1
port=29536`` against ``hil serve --robot posture_leg``). Without ``-i`` the bench builds
``--robot`` (default posture_leg) in this process and runs in simulated time: deterministic,
faster than real time, no wall clock.

Exit status: 0 done, 2 bad input or no usable robot (one-line error), 1 the MCU went to FAULT
during a step (results still printed) or stopped a sweep.

Reset sends NMT RESET_NODE to every node: an emulated robot's stand puts the plant back in its
initial posture (a fallen ``hil serve --robot`` leg stands again) and every MCU reboots (BOOT, then
PRE_OPERATIONAL); it waits for their boot-up Status. ``--reset`` on step/sweep does it first, so
back-to-back runs start alike.

Step/sweep work in POSITION mode on the joint's pair: START the joint's MCU, keep Sync + Setpoint
going every ``--period-ms`` (the MCU's watchdog needs them), hold the pair's other joint where it
is, and measure from the JointState frames' timestamps. At the end the pair is set OFF and the MCU
sent to PRE_OPERATIONAL.
"""
from __future__ import annotations

import json
import math
import sys

from hil.cli import CliError, example

SUBCOMMANDS = ("step", "sweep", "sniff", "status", "reset")


def add_subparser(subparsers) -> None:
    from hil.benchlib.busopen import add_bus_arguments

    p = subparsers.add_parser("bench", help="step/sweep a joint, sniff traffic, show MCU status",
                              description=__doc__.split("\n\n")[0],
                              **example("hil bench step --joint LeftLeg_AnklePitch --amplitude-deg 5",
                                        "hil bench status -i socketcand -c hil0 --bus-kwargs host=127.0.0.1 port=29536",
                                        note="the second against a running hil serve"))
    sub = p.add_subparsers(dest="bench_command", metavar="BENCH_COMMAND")
    sub.required = True

    def common(q, period=True):
        add_bus_arguments(q)
        if period:
            q.add_argument("--period-ms", type=float, metavar="MS",
                           help="Sync/Setpoint period (default: the in-process robot file's Sync cycle, 1 ms "
                                "for posture_leg; else the DBC's, 5 ms)")
        q.add_argument("--json", action="store_true", help="machine-readable output")

    def drive(q):
        q.add_argument("--joint", metavar="NAME",
                       help="DBC joint name, e.g. LeftLeg_AnklePitch (default: the in-process robot's first "
                            "joint; required on any other bus)")
        q.add_argument("--clear-fault", action="store_true", help="write CLEAR_FAULT (SDO 2100h = 1) before NMT START")
        q.add_argument("--reset", action="store_true",
                       help="first put the robot back on its stand and reboot its MCUs (hil bench reset)")
        for key in ("kp", "ki", "kd"):
            q.add_argument(f"--{key}", type=float, metavar="GAIN",
                           help=f"write POSITION_{key.upper()} to both channels of the pair first (SDO write; not saved)")
        q.add_argument("--plot", metavar="PNG", help="write a plot")
        common(q)

    s = sub.add_parser("step", help="POSITION step response: rise, overshoot, settling, steady-state error",
                       **example("hil bench step --joint LeftLeg_AnklePitch --amplitude-deg 5 --plot step.png"))
    s.add_argument("--amplitude-deg", type=float, required=True, metavar="A", help="step size from the present angle")
    s.add_argument("--pre-s", type=float, default=0.1, metavar="S", help="hold before the step (default 0.1)")
    s.add_argument("--hold-s", type=float, default=0.4, metavar="S", help="record after the step (default 0.4)")
    s.add_argument("--smooth-ms", type=float, default=5.0, metavar="MS",
                   help="centred moving average for the settling test only (default 5 ms; 0 = raw samples)")
    drive(s)
    s.set_defaults(func=_do_bench)

    w = sub.add_parser("sweep", help="stepped-sine frequency response (gain, phase) and a Bode plot",
                       **example("hil bench sweep --plot bode.png", "hil bench sweep --robot biped15 --joint LeftLeg_Knee --f-min-hz 1"))
    # The defaults fit in the ~2.4 s the posture leg stays up with its ankle position-held (it tips
    # over in roll, then faults; docs/bench.md) and run on biped15 too.
    w.add_argument("--f-min-hz", type=float, default=4.0,
                   help="lowest frequency (default 4; on posture_leg a sweep longer than ~2 s measures a fallen leg)")
    w.add_argument("--f-max-hz", type=float, default=20.0, help="highest frequency (default 20)")
    w.add_argument("--points", type=int, default=5, help="frequencies, log-spaced (default 5)")
    w.add_argument("--amplitude-deg", type=float, default=1.0, metavar="A", help="sine amplitude (default 1)")
    w.add_argument("--settle-cycles", type=float, default=1.0, help="cycles discarded per frequency (default 1)")
    w.add_argument("--cycles", type=float, default=2.0, help="cycles measured per frequency (default 2, >= 0.1 s)")
    drive(w)
    w.set_defaults(func=_do_bench)

    n = sub.add_parser("sniff", help="live traffic decoded with the DBC, one line per frame",
                       **example("hil bench sniff --count 20"))
    n.add_argument("--duration", type=float, default=1.0, metavar="S", help="listen this long (default 1 s)")
    n.add_argument("--count", type=int, metavar="N", help="stop after N frames")
    common(n, period=False)
    n.set_defaults(func=_do_bench)

    t = sub.add_parser("status", help="every MCU's Status and Counters: state, flags, temperature, TEC/REC",
                       **example("hil bench status --robot biped15 --start"))
    t.add_argument("--duration", type=float, default=1.0, metavar="S",
                   help="listen this long (default 1 s; Counters come every 500 ms)")
    t.add_argument("--start", action="store_true",
                   help="send Nmt START (all nodes) and Sync while listening; PRE_OPERATIONAL again at the end")
    common(t)
    t.set_defaults(func=_do_bench)

    r = sub.add_parser("reset", help="NMT RESET_NODE to every node: the robot back on its stand, MCUs rebooted",
                       **example("hil bench reset -i socketcand -c hil0 --bus-kwargs host=127.0.0.1 port=29536",
                                 note="against a running hil serve"))
    r.add_argument("--timeout", type=float, default=1.0, metavar="S",
                   help="wait this long for every MCU's boot-up Status (default 1 s)")
    common(r, period=False)
    r.set_defaults(func=_do_bench)


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise CliError(f"{name}: must be positive, got {value:g}")


def _period_ns(args, opened, db) -> int:
    from hil.benchlib.loop import ms_to_ns
    if getattr(args, "period_ms", None) is not None:
        try:
            return ms_to_ns(args.period_ms)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    ms = None
    spec = getattr(opened.robot, "spec", None)
    if spec is not None:                       # the robot file's traffic profile
        ms = (getattr(spec, "traffic_ms", None) or {}).get("Sync")
    if ms is None and opened.robot_name is not None:
        import dbc
        try:
            prof = dbc.profile(opened.robot_name)
        except ValueError:
            prof = None
        if prof:
            ms = prof.get("Sync")
    if ms is None:
        ms = db.get_message_by_name("Sync").cycle_time or 5
    return ms_to_ns(ms)


def _do_bench(args) -> int:
    import dbc
    from hil.benchlib import protocol
    from hil.benchlib.busopen import open_bench_bus
    from hil.benchlib.loop import BenchLoop, clock_for

    cmd = args.bench_command
    for name in ("duration", "pre_s", "hold_s", "f_min_hz", "f_max_hz", "cycles", "timeout"):
        if getattr(args, name, None) is not None:
            _positive("--" + name.replace("_", "-"), getattr(args, name))
    if getattr(args, "smooth_ms", None) is not None and not (math.isfinite(args.smooth_ms) and args.smooth_ms >= 0):
        raise CliError(f"--smooth-ms: must be >= 0, got {args.smooth_ms:g}")
    if getattr(args, "count", None) is not None and args.count < 1:
        raise CliError(f"--count: must be at least 1, got {args.count}")
    db = dbc.load()
    joint = None
    if cmd in ("step", "sweep"):
        joint = _robot_joint(db, args)
        amp = args.amplitude_deg
        if not (math.isfinite(amp) and amp != 0 and abs(amp) <= 90):
            raise CliError(f"--amplitude-deg: must be non-zero and within +/-90, got {amp:g}")
        if cmd == "sweep":
            from hil.benchlib.metrics import log_frequencies
            try:
                frequencies = log_frequencies(args.f_min_hz, args.f_max_hz, args.points)
            except ValueError as exc:
                raise CliError(str(exc)) from None
            if not args.settle_cycles >= 0:
                raise CliError(f"--settle-cycles: must be >= 0, got {args.settle_cycles:g}")
        for key in ("kp", "ki", "kd"):
            v = getattr(args, key)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise CliError(f"--{key}: must be a finite gain >= 0, got {v:g}")
    opened = open_bench_bus(args, error=CliError)
    try:
        period_ns = _period_ns(args, opened, db)
        if cmd == "sweep" and 1e9 / period_ns < 4 * args.f_max_hz:
            raise CliError(f"--f-max-hz {args.f_max_hz:g}: above a quarter of the {1e9 / period_ns:g} Hz "
                           f"setpoint rate; lower it or --period-ms")
        loop = BenchLoop(opened.bus, clock_for(opened.bus), period_ns, protocol.fd_frames(db))
        traffic = getattr(getattr(opened.robot, "spec", None), "traffic_ms", None)
        if joint is not None and traffic:        # the in-process robot's frames (CAN FD ones too)
            joint = protocol.find_joint(db, args.joint, traffic)
        if joint is not None and not opened.in_process:
            loop.arrivals = _arrival_watch(db, joint)
        if cmd == "step":
            return _step(args, loop, db, joint, opened)
        if cmd == "sweep":
            return _sweep(args, loop, db, joint, opened, frequencies)
        if cmd == "sniff":
            return _sniff(args, loop, db)
        if cmd == "reset":
            return _reset(args, loop, db, opened)
        return _status(args, loop, db, opened)
    finally:
        opened.close()


def _in_process_robot(args):
    """The robot file the in-process bench will build (``--robot`` or the default), else None."""
    from hil.benchlib.busopen import DEFAULT_ROBOT
    if args.interface not in (None, "hilsim"):
        return None
    name = args.robot if args.robot is not None else (DEFAULT_ROBOT if args.channel is None else None)
    if name is None or name.lower() == "none":
        return None
    from hil.robot import load_robot_spec
    try:
        return load_robot_spec(name)
    except ValueError as exc:
        raise CliError(f"--robot {name}: {exc}") from None


def _robot_joint(db, args):
    """``--joint`` as a DBC joint, and one of the in-process robot's joints when there is one."""
    from hil.benchlib import protocol
    spec = _in_process_robot(args)
    if args.joint is None:
        if spec is None:
            raise CliError(f"--joint NAME is required on {args.interface or 'this bus'} (which joint to drive? "
                           "e.g. --joint LeftLeg_AnklePitch; hil bench sniff shows what is on the bus)")
        args.joint = spec.joint_names[0]
    try:
        joint = protocol.find_joint(db, args.joint)
    except ValueError as exc:
        if spec is None:
            raise CliError(str(exc)) from None
        joint = None
    if spec is not None and (joint is None or joint.name not in spec.joint_names):
        raise CliError(f"--joint: {args.joint!r} is not a joint of {spec.name}; its joints: "
                       f"{', '.join(spec.joint_names)} (another robot: --robot "
                       f"{'|'.join(n for n in _bundled() if n != spec.name) or 'PATH'})")
    return joint


def _bundled() -> list[str]:
    from hil.robot import bundled_robots
    return bundled_robots()


def _warn(line: str) -> None:
    print(f"hil bench: {line}", file=sys.stderr, flush=True)


def _arrival_watch(db, joint):
    """The pair's JointState arrival on the wall clock against its DBC cycle time (real buses)."""
    from hil.realtime import ArrivalWatch
    msg = db.get_message_by_name(joint.joint_state_message)
    return ArrivalWatch({msg.frame_id: (msg.name, (msg.cycle_time or 5) * 1_000_000)}, warn=_warn)


def _arrivals(loop, r: dict) -> str | None:
    """Put the arrival statistics into the result; the line to print when frames came late."""
    if loop.arrivals is None:
        return None
    r["arrivals"] = loop.arrivals.status()
    r["loop"]["late_ticks"] = loop.late_ticks
    return loop.arrivals.summary()


def _gains(args) -> dict:
    return {k: getattr(args, k) for k in ("kp", "ki", "kd") if getattr(args, k) is not None}


def _fmt(v, unit: str, k: float = 1.0, digits: int = 1) -> str:
    return "not reached" if v is None else f"{v * k:.{digits}f} {unit}"


def _step(args, loop, db, joint, opened) -> int:
    from hil.benchlib.runs import BenchError, run_step
    try:
        r = run_step(loop, db, joint, args.amplitude_deg, pre_s=args.pre_s, hold_s=args.hold_s,
                     clear_fault=args.clear_fault, gains=_gains(args), smooth_s=args.smooth_ms / 1e3,
                     reset=args.reset)
    except BenchError as exc:
        raise CliError(str(exc)) from None
    r["bus"] = opened.description
    late = _arrivals(loop, r)
    if args.plot:
        from hil.benchlib.plots import plot_step
        plot_step(r, args.plot)
    faulted = 1 if "State_FAULT" in r["status_flags_seen"] else 0    # results printed, exit 1
    if args.json:
        print(json.dumps(r, sort_keys=True))
        return faulted
    others = ", ".join(f"{s} {d:.2f} deg" for s, d in r["other_joints_max_deviation_deg"].items()) or "none"
    print(f"{r['joint']} step {r['amplitude_deg']:+g} deg from {r['initial_deg']:.2f} deg to {r['setpoint_deg']:.2f} deg "
          f"({r['bus']}, period {1e3 * r['period_s']:g} ms, {r['samples']} JointState samples)")
    print(f"  rise time (10-90 %)   {_fmt(r['rise_time_s'], 'ms', 1e3)}")
    print(f"  overshoot             {_fmt(r['overshoot_percent'], '%', digits=2)}")
    print(f"  settling time (2 %)   {_fmt(r['settling_time_s'], 'ms', 1e3)}")
    print(f"  steady-state error    {r['steady_state_error_deg']:+.3f} deg (final {r['final_deg']:.3f} deg)")
    print(f"  held joint deviation  {others}")
    if r["band_deg"] < r["position_resolution_deg"]:
        print(f"  note: the 2 % band (+/-{r['band_deg']:.3f} deg) is finer than the JointState resolution "
              f"({r['position_resolution_deg']:g} deg); use a larger step")
    if r["status_flags_seen"]:
        print(f"  warning: {r['node']} reported {', '.join(r['status_flags_seen'])} during the step")
    _print_lateness(late, loop)
    if args.plot:
        print(f"  plot: {args.plot}")
    return faulted


def _sweep(args, loop, db, joint, opened, frequencies) -> int:
    from hil.benchlib.runs import BenchError, run_sweep
    bar = None
    if not args.json and sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=len(frequencies), unit="freq", file=sys.stderr, leave=False)
    try:
        r = run_sweep(loop, db, joint, frequencies, args.amplitude_deg, settle_cycles=args.settle_cycles,
                      measure_cycles=args.cycles, clear_fault=args.clear_fault, gains=_gains(args),
                      progress=(lambda p: bar.update(1)) if bar else None, reset=args.reset)
    except BenchError as exc:
        raise CliError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    r["bus"] = opened.description
    late = _arrivals(loop, r)
    if args.plot:
        from hil.benchlib.plots import plot_bode
        plot_bode(r, args.plot)
    stopped = 1 if r["aborted"] else 0
    if args.json:
        print(json.dumps(r, sort_keys=True))
        return stopped
    print(f"{r['joint']} frequency response, {r['amplitude_deg']:g} deg sines about "
          f"{r['hold_deg'][joint.signal]:.2f} deg ({r['bus']}, period {1e3 * r['period_s']:g} ms)")
    print(f"  {'f (Hz)':>8} {'gain (dB)':>10} {'phase (deg)':>12} {'out (deg)':>10} {'fit rms':>8}  status")
    for p in r["points"]:
        print(f"  {p['frequency_hz']:8.3f} {p['gain_db']:10.2f} {p['phase_deg']:12.1f} {p['output_amplitude_deg']:10.3f} "
              f"{p['fit_residual_deg']:8.3f}  {', '.join(p['status_flags_seen']) or 'ok'}")
    if r["aborted"]:
        print(f"  stopped: {r['aborted']}")
    _print_lateness(late, loop)
    if args.plot:
        print(f"  plot: {args.plot}")
    return stopped


def _print_lateness(late: str | None, loop) -> None:
    if late:
        print(f"  warning: {late}: the robot's side fell behind realtime or this process was held up")
    if loop.late_ticks:
        print(f"  warning: {loop.late_ticks} Sync/Setpoint sends came more than a period late "
              f"(this process was held up; the MCU's watchdog may trip)")


def format_sniff_line(rec: dict) -> str:
    if rec["error_frame"]:
        return f"{rec['t_s']:12.6f}  ERROR FRAME"
    ident = f"{rec['id']:08X}" if rec["extended"] else f"{rec['id']:03X}"
    if rec["name"] is None:
        return f"{rec['t_s']:12.6f}  {ident}  {'?':<24} [{rec['data']}]"
    if rec["signals"] is None:
        return f"{rec['t_s']:12.6f}  {ident}  {rec['name']:<24} [{rec['data']}] (does not decode)"
    sigs = " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in rec["signals"].items())
    return f"{rec['t_s']:12.6f}  {ident}  {rec['name']:<24} {sigs}"


def _sniff(args, loop, db) -> int:
    from hil.benchlib.runs import run_sniff

    def emit(rec):
        print(json.dumps(rec, sort_keys=True) if args.json else format_sniff_line(rec))

    n, listened_s = run_sniff(loop, db, args.duration, emit, args.count)
    if not args.json:
        print(f"# {n} frames in {listened_s:.6g} s", file=sys.stderr)
    return 0


def _reset(args, loop, db, opened) -> int:
    from hil.benchlib.runs import BenchError, run_reset
    try:
        r = run_reset(loop, db, args.timeout)
    except BenchError as exc:
        raise CliError(str(exc)) from None
    r["bus"] = opened.description
    if args.json:
        print(json.dumps(r, sort_keys=True))
        return 0
    print(f"NMT RESET_NODE (all nodes) at {r['reset_sent_at_s']:.6f} s on {r['bus']}")
    for node, e in r["nodes"].items():
        print(f"  {node:<14} PRE_OPERATIONAL at {e['pre_operational_at_s']:.6f} s")
    return 0


def format_status(result: dict) -> str:
    lines = []
    for node, e in result["nodes"].items():
        s, c = e["status"], e["counters"]
        if s is None:
            lines.append(f"{node:<14} not heard")
            continue
        flags = []
        for key in ("faults", "warnings", "events"):
            if s[key]:
                flags.append(f"{key} {','.join(s[key])}")
        line = (f"{node:<14} {s['state']:<15} temp {s['temperature_c']:g} degC  TEC {s['can_tec']}  "
                f"REC {s['can_rec']}  {'; '.join(flags) or 'no flags'}")
        if s["faulted_channels"]:
            line += f"  faulted channels 0x{s['faulted_channels']:04X}"
        if c is not None:
            line += (f"  | malformed {c['MalformedFrames']} clamped {c['ClampedSetpoints']} "
                     f"rejected-config {c['RejectedConfig']} watchdog-trips {c['WatchdogTrips']}"
                     + (f" bus-off {c['BusOffEvents']}" if c.get("BusOffEvents") else ""))
        lines.append(line)
    return "\n".join(lines)


def _status(args, loop, db, opened) -> int:
    from hil.benchlib.runs import run_status
    r = run_status(loop, db, args.duration, start=args.start)
    r["bus"] = opened.description
    if args.json:
        print(json.dumps(r, sort_keys=True))
    else:
        print(format_status(r))
    return 0
