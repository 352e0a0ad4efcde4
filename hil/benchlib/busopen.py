"""Opening the bench's bus from python-can's CLI flags, or an emulated robot in this process.

Flags as ``python -m can.logger``: ``-i/--interface``, ``-c/--channel``, ``-b/--bitrate``,
``--bus-kwargs NAME=VALUE ...`` (values cast as python-can casts them: int, float, bool, else str).
With no ``-i`` (or ``-i hilsim`` without ``-c``) the bench builds ``--robot`` (default
``posture_leg``; ``none`` for an empty bus) on a fresh in-process ``hilsim`` channel (CAN FD at the
robot file's rates where it says so) and talks to it in simulated time. ``-i hilsim -c NAME`` joins an existing in-process channel as it is (add
``--robot`` to build a robot there first).

python-can's own ``can.cli`` helpers (4.5+) report bad input through argparse (usage text and a
SystemExit) and restrict ``-i`` with ``choices``; the bench wants one-line errors through
``CliError`` and works with python-can >= 4.3, so the flags are declared here with the same names
and meaning, and only ``can.util.cast_from_string`` is reused.
"""
from __future__ import annotations

import itertools
import logging
import re
import socket
from dataclasses import dataclass, field

DEFAULT_ROBOT = "posture_leg"
_KWARG_RE = re.compile(r"^(?P<name>[_a-zA-Z][_a-zA-Z0-9\-]*)=(?P<value>\S*)$")
_auto_channels = itertools.count()


def add_bus_arguments(parser) -> None:
    g = parser.add_argument_group("bus (python-can flags; default: an emulated robot in this process)")
    g.add_argument("-i", "--interface", metavar="INTERFACE",
                   help="python-can interface (socketcand, socketcan, pcan, hilsim, ...); "
                        "default: the in-process emulated robot")
    g.add_argument("-c", "--channel", metavar="CHANNEL", help="channel (e.g. hil0, vcan0, PCAN_USBBUS1)")
    g.add_argument("-b", "--bitrate", metavar="BITRATE", type=int, help="bit rate (default 1000000 in-process)")
    g.add_argument("--bus-kwargs", metavar="NAME=VALUE", nargs="+", default=[],
                   help="keyword arguments for can.Bus, e.g. --bus-kwargs host=127.0.0.1 port=29536")
    g.add_argument("--robot", metavar="NAME|PATH",
                   help=f"robot to emulate in-process: a bundled name or a TOML path (default {DEFAULT_ROBOT} "
                        "on a fresh channel, i.e. without -c; with -i hilsim -c NAME it is built on NAME; none: no robot)")
    g.add_argument("--seed", type=int, default=0, help="seed of the in-process robot (default 0)")


def _cast(text: str):
    try:
        from can.util import cast_from_string
    except ImportError:   # pragma: no cover - python-can without the helper
        cast_from_string = None
    if cast_from_string is not None:
        return cast_from_string(text)
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def parse_bus_kwargs(items: list[str]) -> dict:
    """``["host=127.0.0.1", "port=29536"]`` -> ``{"host": "127.0.0.1", "port": 29536}``."""
    out = {}
    for item in items:
        match = _KWARG_RE.match(item)
        if not match:
            raise ValueError(f"--bus-kwargs: expected NAME=VALUE, got {item!r}")
        out[match["name"].replace("-", "_")] = _cast(match["value"])
    return out


@dataclass
class BenchBus:
    """An open bus for the bench, and what to tear down afterwards."""
    bus: can.BusABC
    description: str
    in_process: bool
    robot: object | None = None
    robot_name: str | None = None
    _drop_channel: str | None = None
    extras: dict = field(default_factory=dict)

    def close(self) -> None:
        try:
            self.bus.shutdown()
        finally:
            if self._drop_channel is not None:
                from hil.world import drop_world
                drop_world(self._drop_channel)


def _probe_socketcand(kwargs: dict, channel, error, timeout_s: float = 2.0) -> None:
    """One TCP connection attempt to the socketcand server, so a missing server is one line at
    once (python-can's client retries for 10 s, logging each attempt)."""
    host, port = kwargs.get("host"), kwargs.get("port")
    if host is None or port is None:
        raise error("-i socketcand: give the server with --bus-kwargs host=HOST port=PORT "
                    "(hil serve listens on 127.0.0.1 port=29536)")
    try:
        with socket.create_connection((str(host), int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as exc:
        raise error(f"cannot open socketcand channel {channel!r}: no server at {host}:{port} "
                    f"({_one_line(exc)}); start one (hil serve --robot posture_leg) or check "
                    "--bus-kwargs host=... port=...") from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def open_bench_bus(args, error=ValueError) -> BenchBus:
    """The bus named by the CLI flags in ``args`` (see module docstring). Raises ``error``."""
    import can   # here, not at import: the CLI adds these flags at start, where python-can is not needed
    kwargs = parse_bus_kwargs(list(args.bus_kwargs or []))
    for reserved in ("interface", "channel", "bitrate"):
        if reserved in kwargs:
            raise error(f"--bus-kwargs: give {reserved} with its own flag")
    interface = args.interface
    if args.bitrate is not None and args.bitrate <= 0:
        raise error(f"-b/--bitrate: must be positive, got {args.bitrate}")
    if interface is not None and interface not in can.VALID_INTERFACES:
        raise error(f"-i/--interface: unknown python-can interface {interface!r}; "
                    f"known: {', '.join(sorted(can.VALID_INTERFACES))}")
    in_process = interface in (None, "hilsim")
    if args.robot is not None and not in_process:
        raise error(f"--robot: only for the in-process bus (no -i, or -i hilsim); "
                    f"on {interface} the robot is whatever is on the bus")
    if not in_process:
        if interface == "socketcand":
            # Nagle's algorithm (with the peer's delayed ACKs) would batch the bench's small 1-5 ms
            # Sync/Setpoint writes into bursts tens of ms apart, long enough to trip an MCU's 50 ms
            # watchdog; python-can's tcp_tune sets TCP_NODELAY. --bus-kwargs tcp_tune=False overrides.
            kwargs.setdefault("tcp_tune", True)
            # python-can's socketcand client logs a warning on every partial TCP read (benign: it
            # waits for the rest) and on every connection attempt of its 10 s retry loop.
            logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
            _probe_socketcand(kwargs, args.channel, error)
        config = dict(kwargs, interface=interface)
        if args.channel is not None:
            config["channel"] = args.channel
        if args.bitrate is not None:
            config["bitrate"] = args.bitrate
        try:
            bus = can.Bus(**config)
        except Exception as exc:   # python-can backends raise many types (OSError, CanError, TypeError, ...)
            where = f"{interface} channel {args.channel!r}" if args.channel else interface
            raise error(f"cannot open {where}: {_one_line(exc)}; check the adapter is plugged in, its driver "
                        "installed, and -i/-c/-b (python-can's interface docs list what each needs; "
                        "without -i the bench runs an emulated robot in-process)") from None
        return BenchBus(bus, f"{interface} {args.channel or ''}".strip(), in_process=False)

    # A fresh channel (no -c) gets the default robot; a named one is joined as it is.
    robot_name = args.robot if args.robot is not None else (DEFAULT_ROBOT if args.channel is None else None)
    if robot_name is not None and robot_name.lower() == "none":
        robot_name = None
    channel = args.channel
    drop = None
    if channel is None:
        channel = f"bench{next(_auto_channels)}"
        drop = channel
    bitrate = args.bitrate or (1_000_000 if drop else None)
    robot = None
    try:
        from hil.world import get_world
        world_kwargs = _robot_bus(robot_name, error) if drop else {}   # a fresh channel: the robot's bus
        bitrate = args.bitrate or world_kwargs.pop("bitrate", bitrate)
        world = get_world(channel, bitrate=bitrate, seed=args.seed, **world_kwargs)
        if robot_name is not None:
            robot = _build_robot(world, robot_name, args.seed, error)
        if world.bus.data_bitrate_bps is not None:      # an FD channel: the bench sends FD frames too
            kwargs.update(fd=True, data_bitrate=world.bus.data_bitrate_bps)
        bus = can.Bus(interface="hilsim", channel=channel, bitrate=bitrate, **kwargs)
    except Exception as exc:
        if drop is not None:
            from hil.world import drop_world
            drop_world(drop)
        if isinstance(exc, error):
            raise
        raise error(f"cannot open hilsim channel {channel!r}: {_one_line(exc)}") from None
    what = f"in-process {robot_name} on hilsim {channel}" if robot_name else f"hilsim {channel}"
    return BenchBus(bus, what, in_process=True, robot=robot, robot_name=robot_name, _drop_channel=drop)


def _robot_bus(name: str | None, error) -> dict:
    """``get_world`` arguments for the robot's own bus (CAN FD where its file says so)."""
    if name is None:
        return {}
    try:
        from hil.robot import load_robot_spec
        return dict(load_robot_spec(name).bus.world_kwargs)
    except (ValueError, OSError, ImportError) as exc:
        raise error(f"--robot {name}: {_one_line(exc)}") from None


def _build_robot(world, name: str, seed: int, error):
    try:
        from hil.robot import build_robot
    except ImportError as exc:
        raise error(f"--robot: the in-process robot wiring (hil.robot) is not available: {_one_line(exc)}") from None
    try:
        return build_robot(world, name, seed=seed)
    except (ValueError, OSError, KeyError) as exc:
        raise error(f"--robot {name}: {_one_line(exc)}") from None
