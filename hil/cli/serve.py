"""``hil serve``: run the simulated bus in realtime behind a socketcand server (and bridge/log).

    hil serve [--socketcand HOST:PORT] [--allow-remote] [--channel NAME] [--bitrate B] [--rate R]
              [--bridge-interface I --bridge-channel C [--bridge-bitrate B]]
              [--duration S] [--log FILE] [--robot NAME|PATH [--eeprom-dir DIR]] [--timestamps epoch|sim] [--json]

Any python-can program then joins with
``can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=29536)``.
With ``--robot`` the bus carries that robot's MCUs (hil/robots/*.toml or a path), else one
heartbeat node; a robot whose file asks for CAN FD gets an FD bus at its rates, and socketcand
clients get its classic frames only (raw mode has no FD; the FD ones are counted in fd_withheld).
"""
from __future__ import annotations

import json
import os
import sys

from hil.addresses import DEFAULT_HOST, DEFAULT_PORT, TIMESTAMPS
from hil.cli import CliError, add_eeprom_dir_argument, checked_eeprom_dir, example


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("serve", help="serve the simulated bus over socketcand in realtime",
                              description=__doc__.split("\n\n")[0],
                              **example("hil serve --robot posture_leg --duration 30",
                                        note="then, in another shell: hil bench status -i socketcand -c hil0 "
                                             "--bus-kwargs host=127.0.0.1 port=29536"))
    p.add_argument("--socketcand", metavar="HOST:PORT", default=f"{DEFAULT_HOST}:{DEFAULT_PORT}",
                   help=f"listen address (default {DEFAULT_HOST}:{DEFAULT_PORT}; port 0 picks a free one)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow binding a non-loopback address (anyone who can reach it joins the bus)")
    p.add_argument("-c", "--channel", default="hil0", help="bus name clients open (default hil0)")
    p.add_argument("-b", "--bitrate", type=int, default=1_000_000, help="bit rate (default 1000000)")
    p.add_argument("--rate", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    p.add_argument("--bridge-interface", metavar="I", help="python-can interface to bridge to (e.g. socketcan)")
    p.add_argument("--bridge-channel", metavar="C", help="its channel (e.g. vcan0)")
    p.add_argument("--bridge-bitrate", metavar="B", type=int, help="its bit rate, if the interface takes one")
    p.add_argument("--duration", metavar="S", type=float, help="stop after S simulated seconds (default: until Ctrl-C)")
    p.add_argument("--log", metavar="FILE", help="record every frame (.asc, .blf, .log, ... by suffix)")
    p.add_argument("--robot", metavar="NAME|PATH",
                   help="robot to emulate: posture_leg, biped15, biped15_fd (CAN FD: its FD frames are not "
                        "sent to socketcand clients) or a robot TOML file")
    p.add_argument("--timestamps", choices=TIMESTAMPS, default="epoch",
                   help="frame timestamps clients get: epoch = wall-clock seconds as socketcand writes them "
                        "(the simulated clock mapped to the wall at the first frame; default), "
                        "sim = simulated seconds since the start")
    add_eeprom_dir_argument(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_do_serve)


def parse_host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` or ``[IPv6]:PORT`` → (host, port); ValueError naming the argument."""
    if text.startswith("["):
        host, sep, port = text[1:].partition("]:")
    else:
        host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise CliError(f"--socketcand: expected HOST:PORT with a port 0..65535, got {text!r}")
    return host, int(port)


def remote_warning(host: str, port: int) -> str:
    """What ``--allow-remote`` opens, said at start: socketcand has no authentication."""
    return (f"hil serve: warning: --allow-remote: listening on {host}:{port} with no authentication; "
            f"anyone who can reach this port can join the bus and send E-stop, NMT and configuration "
            f"frames to the emulated robot")


def _warn(line: str) -> None:
    print(f"hil serve: {line}", file=sys.stderr, flush=True)


def _do_serve(args) -> int:
    import asyncio
    import signal

    from hil.serving import Service

    host, port = parse_host_port(args.socketcand)
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration: must be positive, got {args.duration}")
    if not args.rate > 0:
        raise CliError(f"--rate: must be positive, got {args.rate}")
    if (args.bridge_interface is None) != (args.bridge_channel is None):
        raise CliError("--bridge-interface and --bridge-channel go together")
    if args.bridge_bitrate is not None and args.bridge_interface is None:
        raise CliError("--bridge-bitrate needs --bridge-interface and --bridge-channel")
    if args.eeprom_dir is not None and args.robot is None:
        raise CliError("--eeprom-dir needs --robot (the MCUs whose EEPROMs it holds)")
    eeprom_dir = checked_eeprom_dir(args.eeprom_dir)
    try:
        service = Service(channel=args.channel, host=host, port=port, allow_remote=args.allow_remote,
                          rate=args.rate, bitrate=args.bitrate, robot=args.robot, log_path=args.log,
                          bridge_interface=args.bridge_interface, bridge_channel=args.bridge_channel,
                          bridge_bitrate=args.bridge_bitrate, eeprom_dir=eeprom_dir,
                          server_options={"timestamps": args.timestamps}, warn=_warn)
    except ValueError as exc:
        text = str(exc)
        if "allow_remote" in text:
            text = f"--socketcand {host}: not a loopback address; add --allow-remote to bind it"
        raise CliError(text) from None

    def ready() -> None:
        where = f"{service.server.host}:{service.server.port}"
        extra = f", bridged to {args.bridge_interface}:{args.bridge_channel}" if service.bridge else ""
        print(f"hil serve: {args.channel} on socketcand {where}{extra} "
              f"(python-can: interface='socketcand', channel='{args.channel}', host='{service.server.host}', "
              f"port={service.server.port})", file=sys.stderr, flush=True)
        if args.allow_remote:
            print(remote_warning(service.server.host, service.server.port), file=sys.stderr, flush=True)
        if service.fd_note:
            print(f"hil serve: note: {service.fd_note}", file=sys.stderr, flush=True)

    async def main() -> dict:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, service.stop)
            except (NotImplementedError, RuntimeError):
                pass
        return await service.run(args.duration, ready=ready)

    try:
        summary = asyncio.run(main())
    except OSError as exc:
        service.close_files()
        raise CliError(f"--socketcand {host}:{port}: cannot listen: {exc.strerror or exc}") from None
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print(format_summary(summary))
    _leave_at_once_if_the_program()
    return 0


def _leave_at_once_if_the_program() -> None:
    """Run as the ``hil`` program, exit now that the summary is out: the interpreter's teardown
    of a robot's objects took 0.4-2 s of wall time on a loaded 2-core machine, past the 1 s a
    stopping server may take. Files are closed by then (``Service.run``); nothing else is pending.
    Called in-process (``main([...])`` in tests), it returns."""
    main_module = sys.modules.get("__main__")
    spec = getattr(main_module, "__spec__", None)
    if (spec is not None and spec.name == "hil.__main__") or os.path.basename(sys.argv[0]) == "hil":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _brain_left(r: dict) -> float | None:
    """When the Brain's frames stopped for good (the last Sync/Setpoint any MCU heard), if every
    MCU has heard nothing for longer than its watchdog; else None (a Brain still sending)."""
    mcus = list(r["mcus"].values())
    if not mcus or any("last_feed_at_s" not in m or m["silent_for_s"] <= m["watchdog_ms"] / 1e3 for m in mcus):
        return None
    return max(m["last_feed_at_s"] for m in mcus)


def _mcu_state(m: dict, left_at_s: float | None) -> str:
    state = m["state"]
    if state == "FAULT" and m.get("fault_names") and not m.get("watchdog_fault"):
        state = f"FAULT ({', '.join(m['fault_names'])})"
    if state == "FAULT" and m.get("watchdog_fault"):
        state = f"FAULT (watchdog) {m['watchdog_ms']:g} ms after the last Sync/Setpoint at {m['last_feed_at_s']:.3f} s"
        if left_at_s is not None:
            state += ": the Brain left"
        else:
            state += ": the Brain's frames paused"
    return state


def format_robot_line(r: dict) -> str:
    """The summary's robot line: released, standing or fallen (and whether the Brain had left by
    then), and each MCU's state (a watchdog FAULT says it came after the Brain's last frame)."""
    left_at_s = _brain_left(r)
    if r["released_at_s"] is None:
        up = "on its stand (no Brain started its MCUs)"
    elif r["fell_at_s"] is None:
        up = f"released at {r['released_at_s']:.3f} s, standing"
    else:
        up = f"released at {r['released_at_s']:.3f} s, FELL {r['fell_at_s']:.3f} s later"
        fell_at_s = r["released_at_s"] + r["fell_at_s"]
        if left_at_s is not None and fell_at_s > left_at_s:
            up += f" ({fell_at_s - left_at_s:.3f} s after the Brain's last frame: it fell once the Brain left)"
    stand = r.get("stand") or {}
    if stand.get("resets"):
        times = "once" if stand["resets"] == 1 else f"{stand['resets']} times"
        up = (f"put back on its stand {times} (NMT RESET_NODE, last at "
              f"{stand['last_reset_at_s']:.3f} s), then " + up)
    mcus = ", ".join(f"{node} {_mcu_state(m, left_at_s)} (faults 0x{m['faults']:x}, watchdog trips {m['watchdog_trips']}"
                     + ("; EEPROM error, defaults in effect or SAVE failed" if m.get("eeprom_error") else "")
                     + ")" for node, m in r["mcus"].items())
    return f"robot {r['name']}: {up}; {mcus}"


def format_summary(s: dict) -> str:
    rt, server = s["realtime"], s["server"]
    lines = [
        f"{s['channel']}: {s['sim_s']:.3f} s simulated in {rt['wall_s']:.3f} s wall (rate {rt['rate']:g}), "
        f"{s['frames']} frames, {s['error_frames']} error frames, load {s['load_percent']:.1f} %",
        f"realtime: {rt['events']} events, {rt['late_events']} later than {rt['tolerance_ms']:g} ms; "
        f"lateness p50 {rt['p50_lateness_ms']:.2f} ms, p99 {rt['p99_lateness_ms']:.2f} ms, max {rt['max_lateness_ms']:.2f} ms",
    ]
    if rt.get("re_anchors"):
        lines.append(f"realtime: could not keep rate {rt['rate']:g}: fell more than {rt['max_behind_ms']:g} ms behind "
                     f"{rt['re_anchors']} times (longest {1e3 * rt['behind_max_s']:.0f} ms, "
                     f"{rt['behind_total_s']:.3f} s in all) and re-anchored simulated time to the wall; "
                     f"effective rate {rt['effective_rate']:.3g}")
    lines += [
        f"socketcand {s['socketcand']}: {server['connections']} connections, {server['frames_to_clients']} frames out, "
        f"{server['frames_from_clients']} in, {server['dropped_to_clients']} dropped (policy {server['overflow_policy']}), "
        f"{server['bad_input']} bad input"
        + (f", {server['fd_withheld']} CAN FD frames withheld (raw mode is classic only)"
           if server.get("fd_withheld") else ""),
    ]
    if "robot" in s:
        lines.append(format_robot_line(s["robot"]))
    if "log" in s:
        lines.append(f"log: {s['log']['path']} ({s['log']['frames']} frames, {s['log']['error_frames']} error frames)")
    if "bridge" in s:
        b = s["bridge"]
        lines.append(f"bridge {b['external']}: {b['to_external']} out, {b['from_external']} in, "
                     f"{b['to_external_errors']} send errors, {b['from_external_overflows']} overflows")
    return "\n".join(lines)
