"""pytest plugin for HIL tests (registered through the ``pytest11`` entry point as ``hil``).

One fixture, ``hil`` (a ``hil.testing.HilTester``), and three targets chosen on the command line:

    pytest                                   # the emulated robot in lockstep, in this process
    pytest --hil-serve                       # the robot served by `hil serve` in its own process,
                                             #   realtime, joined over socketcand (loopback)
    pytest --hil-interface pcan --hil-channel PCAN_USBBUS1 --hil-bitrate 1000000
                                             # any python-can bus: a real adapter, vcan0, ...

    def test_watchdog(hil):
        hil.send("Nmt", Command="START", NodeId="ALL")
        hil.expect("LeftLeg_Status", State="OPERATIONAL", within_ms=5)
        hil.expect("LeftLeg_Status", State="FAULT", Fault_Watchdog=1, within_ms=60)

In lockstep every deadline is exact simulated time; on the other two it is wall time plus
``--hil-tolerance-ms`` (default 50). Each test starts with every MCU of the robot in
PRE_OPERATIONAL: in-process a fresh robot is built for each test (on its stand until all its MCUs
are OPERATIONAL, as ``hil serve`` holds it); on the served target and on a real bus the robot is
shared by the session and every MCU is reset by NMT (RESET_NODE) before each test — the plant is
not reset, as a real robot's is not. A test marked ``hil_fresh_robot`` gets a served robot that
has never left its stand (the server restarts if an MCU went OPERATIONAL since it started; such
tests run first on the served target, so the first server is spent on them).

Markers:
- ``hil_robot(name, seed=0)``: the robot of this test in-process (default ``--hil-robot``);
  on the other targets a test naming another robot than the session's skips.
- ``hil_emulator_only``: needs the emulator's insides (``hil.robot``, ``hil.sim_bus``,
  ``hil.fault``): skips on the served target and on a real bus, saying why.
- ``hil_fresh_robot``: needs a robot that never left its stand (see above).

The lower-level fixtures ``hil_world``, ``hil_bus``, ``hil_can``, ``hil_robot``, ``hil_fault``
(a bare simulated bus, with or without a robot) are in-process only.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from hil.bus import FaultRule
from hil.world import World, drop_world, get_world

_channels = itertools.count()
DEFAULT_ROBOT = "posture_leg"
DEFAULT_TOLERANCE_MS = 50.0
EMULATOR, SERVED, BUS = "emulator", "served", "bus"
_session_key = pytest.StashKey["_HilSession"]()


def pytest_addoption(parser):
    g = parser.getgroup("hil", "HIL target (default: the emulated robot in lockstep, in-process)")
    g.addoption("--hil-serve", action="store_true",
                help="run against `hil serve --robot ROBOT` in its own process (realtime, socketcand)")
    g.addoption("--hil-interface", metavar="INTERFACE",
                help="run against any python-can bus (pcan, socketcan, kvaser, socketcand, ...)")
    g.addoption("--hil-channel", metavar="CHANNEL", help="its channel (e.g. PCAN_USBBUS1, vcan0)")
    g.addoption("--hil-bitrate", metavar="BITRATE", type=int, help="its bit rate (default 1000000 in-process)")
    g.addoption("--hil-bus-kwargs", metavar="NAME=VALUE", action="append", default=[],
                help="keyword argument for can.Bus (repeatable), e.g. --hil-bus-kwargs host=127.0.0.1")
    g.addoption("--hil-robot", metavar="NAME|PATH", default=DEFAULT_ROBOT,
                help=f"robot file (bundled name or TOML path) of the target (default {DEFAULT_ROBOT})")
    g.addoption("--hil-seed", metavar="N", type=int, default=0, help="seed of the in-process robot (default 0)")
    g.addoption("--hil-tolerance-ms", metavar="MS", type=float, default=DEFAULT_TOLERANCE_MS,
                help=f"added to every deadline on a wall-clock target (default {DEFAULT_TOLERANCE_MS:g})")


def pytest_configure(config):
    for line in (
        "hil_robot(name, seed=0): the robot the hil and hil_robot fixtures build in-process",
        "hil_emulator_only: needs the emulator's insides; skips on the served target and a real bus",
        "hil_fresh_robot: needs a robot that never left its stand (restarts a served robot if needed)",
    ):
        config.addinivalue_line("markers", line)
    config.stash[_session_key] = _HilSession(config)


def pytest_report_header(config):
    session = config.stash.get(_session_key, None)
    if session is not None and session.kind != EMULATOR:
        return f"hil target: {session.description}"
    return None


def pytest_collection_modifyitems(config, items):
    session = config.stash[_session_key]
    if session.kind == EMULATOR:
        return
    skip = pytest.mark.skip(reason=f"needs the emulator's insides; the target is {session.description}")
    for item in items:
        if item.get_closest_marker("hil_emulator_only") is not None:
            item.add_marker(skip)
    if session.kind == SERVED:   # the first robot served is fresh: spend it on those that need it
        items.sort(key=lambda item: item.get_closest_marker("hil_fresh_robot") is None)


def pytest_sessionfinish(session):
    hil_session = session.config.stash.get(_session_key, None)
    if hil_session is not None:
        hil_session.close()


def pytest_terminal_summary(terminalreporter, config):
    session = config.stash.get(_session_key, None)
    if session is None or session.kind == EMULATOR:
        return
    terminalreporter.write_line(f"hil target {session.description}: frames reached the tests up to "
                                f"{session.max_lag_ms:.0f} ms later than the quickest one")
    for note in session.served_notes:
        terminalreporter.write_line(f"hil serve --robot {session.robot}: {note}")
    for summary in session.served_summaries:
        rt = summary["realtime"]
        terminalreporter.write_line(
            f"hil serve --robot {session.robot}: {summary['sim_s']:.1f} s served, {summary['frames']} frames; "
            f"realtime lateness p99 {rt['p99_lateness_ms']:.2f} ms, max {rt['max_lateness_ms']:.2f} ms, "
            f"{rt['late_events']} of {rt['events']} events later than {rt['tolerance_ms']:g} ms")


class _HilSession:
    """The target chosen on the command line, and what lives as long as the test session."""

    def __init__(self, config):
        opt = config.getoption
        self.robot = opt("--hil-robot")
        self.seed = opt("--hil-seed")
        self.bitrate = opt("--hil-bitrate")
        self.tolerance_ms = opt("--hil-tolerance-ms")
        self.interface = opt("--hil-interface")
        self.channel = opt("--hil-channel")
        self.bus_kwargs = list(opt("--hil-bus-kwargs") or [])
        if opt("--hil-serve") and self.interface is not None:
            raise pytest.UsageError("--hil-serve and --hil-interface: choose one target")
        if self.tolerance_ms < 0:
            raise pytest.UsageError(f"--hil-tolerance-ms: must be >= 0, got {self.tolerance_ms:g}")
        self.kind = SERVED if opt("--hil-serve") else BUS if self.interface is not None else EMULATOR
        if self.robot != DEFAULT_ROBOT:
            from hil.robot import load_robot_spec
            try:
                load_robot_spec(self.robot)
            except ValueError as exc:
                raise pytest.UsageError(f"--hil-robot: {exc}") from None
        self.served = None
        self.served_error: str | None = None
        self.served_summaries: list[dict] = []
        self.served_notes: list[str] = []
        self.max_lag_ms = 0.0
        self._bus = None
        self._db = None

    @property
    def description(self) -> str:
        if self.kind == EMULATOR:
            return f"emulated {self.robot} in lockstep (exact simulated time)"
        tol = f"deadlines wall time + {self.tolerance_ms:g} ms"
        if self.kind == SERVED:
            return f"hil serve --robot {self.robot} over socketcand, realtime ({tol})"
        return f"python-can {self.interface} {self.channel or ''} ({tol})".replace("  ", " ")

    @property
    def db(self):
        if self._db is None:
            import dbc
            self._db = dbc.load()
        return self._db

    def status_messages(self, robot: str) -> tuple[str, ...]:
        from hil.robot import load_robot_spec
        from hil.testing import status_message_names
        return status_message_names(self.db, [m.node for m in load_robot_spec(robot).mcus])

    def served_robot(self, fresh: bool, tmp_factory):
        from hil.served_robot import ServedRobot
        if self.served_error is not None:       # it did not start once: do not wait again per test
            pytest.fail(self.served_error, pytrace=False)
        try:
            if self.served is None:
                self.served = ServedRobot(self.robot, Path(tmp_factory.mktemp("hil-serve")))
                self.served.start()
            elif not self.served.running or (fresh and self.served.released):
                self._keep_summary(self.served.stop())
                self.served.start()
        except RuntimeError as exc:
            self.served_error = f"--hil-serve: {exc}"
            pytest.fail(self.served_error, pytrace=False)
        return self.served

    def real_bus(self):
        if self._bus is None:
            import can
            from hil.served_robot import parse_kwargs
            kwargs = parse_kwargs(self.bus_kwargs)
            if self.interface == "socketcand":
                kwargs.setdefault("tcp_tune", True)
            if self.channel is not None:
                kwargs["channel"] = self.channel
            if self.bitrate is not None:
                kwargs["bitrate"] = self.bitrate
            try:
                self._bus = can.Bus(interface=self.interface, **kwargs)
            except Exception as exc:   # python-can backends raise many types
                raise pytest.UsageError(f"--hil-interface {self.interface}: cannot open the bus: "
                                        f"{' '.join(str(exc).split())}") from None
        return self._bus

    def _keep_summary(self, summary) -> None:
        if summary:
            self.served_summaries.append(summary)
        elif self.served is not None and self.served.killed:
            self.served_notes.append("did not stop on SIGINT within 15 s and was killed (no summary)")

    def close(self) -> None:
        if self.served is not None:
            self._keep_summary(self.served.stop())
            self.served = None
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None


def _robot_marker(request, default: str) -> tuple[str, int | None]:
    marker = request.node.get_closest_marker("hil_robot")
    name = marker.args[0] if marker and marker.args else default
    seed = marker.kwargs.get("seed") if marker else None
    return name, seed


def _hold_until_started(robot) -> None:
    """Keep the plant on its stand until every MCU is OPERATIONAL (as ``hil serve`` does)."""
    from mcu_emulator import State
    robot.plant.held = True

    def release(t_ns: int) -> None:
        if robot.plant.held and all(u.firmware.state == State.OPERATIONAL for u in robot.mcus):
            robot.plant.held = False
    robot.on_step.append(release)


@pytest.fixture
def hil(request, tmp_path_factory):
    """DBC-named HIL helpers (``hil.testing.HilTester``) on the target of the command line."""
    import can
    from hil.testing import HilTester, await_boot, reset_mcus
    session: _HilSession = request.config.stash[_session_key]
    robot_name, seed = _robot_marker(request, session.robot)
    statuses = session.status_messages(robot_name)
    if session.kind == EMULATOR:
        from hil.robot import build_robot, load_robot_spec
        channel = f"pytest-hil-{next(_channels)}"
        bus_kwargs = dict(load_robot_spec(robot_name).bus.world_kwargs)     # CAN FD where the robot's is
        bitrate = session.bitrate or bus_kwargs.pop("bitrate", 1_000_000)
        world = get_world(channel, bitrate, seed=session.seed, **bus_kwargs)
        try:
            robot = build_robot(world, robot_name, seed=session.seed if seed is None else seed)
            _hold_until_started(robot)
            fd = {} if world.bus.data_bitrate_bps is None else {"fd": True, "data_bitrate": world.bus.data_bitrate_bps}
            bus = can.Bus(interface="hilsim", channel=channel, node_name="pytest", **fd)
            tester = HilTester(bus, session.db, robot=robot, world=world, status_messages=statuses,
                               description=f"emulated {robot_name} in lockstep")
            await_boot(tester, statuses, within_ms=5.0)
            yield tester
            tester.stop_periodic()
            bus.shutdown()
        finally:
            drop_world(channel)
        return
    if robot_name != session.robot:
        pytest.skip(f"marked hil_robot({robot_name!r}) but the target runs {session.robot}")
    if session.kind == SERVED:
        served = session.served_robot(request.node.get_closest_marker("hil_fresh_robot") is not None,
                                      tmp_path_factory)
        bus = served.open_bus()
        description = f"hil serve --robot {session.robot} on {served.host}:{served.port}"
    else:
        bus = session.real_bus()
        description = session.description
    tester = HilTester(bus, session.db, tolerance_ms=session.tolerance_ms, status_messages=statuses,
                       description=description)
    try:
        try:
            reset_mcus(tester, statuses, within_ms=1000.0)   # setup, not a deadline under test
        except RuntimeError as exc:
            if session.kind == SERVED:       # a silent server: the rest would only wait for it too
                session.served_error = f"--hil-serve: the served robot went silent: {exc}"
            raise
        yield tester
    finally:
        tester.stop_periodic()
        session.max_lag_ms = max(session.max_lag_ms, tester.max_lag_ms)
        if session.kind == SERVED:
            session.served.released |= tester.saw_operational
            bus.shutdown()


# ---------------------------------------------------------------------- in-process building blocks
def _in_process_only(request) -> None:
    session = request.config.stash[_session_key]
    if session.kind != EMULATOR:
        pytest.skip(f"{request.fixturename} is a simulated bus in this process; the target is "
                    f"{session.description}")


@pytest.fixture
def hil_world(request) -> World:
    """A fresh scheduler and 1 Mbit/s timed bus on a private channel name (in-process only)."""
    _in_process_only(request)
    channel = f"pytest-hil-{next(_channels)}"
    world = get_world(channel, 1_000_000)
    yield world
    drop_world(channel)


@pytest.fixture
def hil_bus(hil_world):
    """The timed bus (``hil.bus.SimBus``) of ``hil_world``."""
    return hil_world.bus


@pytest.fixture
def hil_can(hil_world):
    """A python-can bus (interface ``hilsim``) joined to ``hil_world``'s wire."""
    import can

    bus = can.Bus(interface="hilsim", channel=hil_world.bus.name, bitrate=hil_world.bus.bitrate_bps)
    yield bus
    bus.shutdown()


@pytest.fixture
def hil_robot(request, hil_world):
    """The emulated robot (``hil.robot.Robot``: MCU firmware, PDUs, actuators, plant) on
    ``hil_world``'s bus; ``posture_leg`` unless the test is marked ``hil_robot(NAME, seed=N)``."""
    from hil.robot import build_robot
    name, seed = _robot_marker(request, DEFAULT_ROBOT)
    return build_robot(hil_world, name, seed=seed or 0)


@pytest.fixture
def hil_fault(hil_bus):
    """``hil_fault(kind, **rule)`` adds a fault rule (drop, corrupt, delay) to the bus."""

    def add(kind: str, **kwargs) -> FaultRule:
        return hil_bus.add_fault(FaultRule(kind, **kwargs))

    return add
