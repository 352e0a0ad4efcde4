"""What ``hil serve`` runs: one simulated bus in realtime with its faces toward the outside.

``Service`` composes (it owns none of their logic): a ``World`` (scheduler + ``SimBus``), the
emulated nodes (the MCUs of ``--robot``, else one heartbeat node), a ``RealtimeRunner``, a
``SocketcandServer``, optionally a ``Bridge`` to a python-can bus and a ``Recorder``.

A served robot stands on its stand (its plant does not move) until every MCU is OPERATIONAL —
a Brain's NMT START — as a bench leg is held until the controller runs; NMT RESET_NODE to the stand
(``hil.robot.stand``) puts it back there after a fall; ``summary()["robot"]`` says when it was
released, whether it fell and how often it was reset.

A robot whose traffic has CAN FD frames (``biped15_fd``) gets an FD bus at its file's data bit rate.
socketcand's raw mode carries classic frames only, so its clients see the robot's classic frames
(Status, Counters, the feet, configuration responses) but not its FD ones, which the server
withholds and counts (``fd_note`` says so; ``server.fd_withheld`` in the summary).

``ThreadedService`` runs a ``Service`` on its own asyncio loop in a background thread, for tests and
benchmarks that drive it with blocking python-can clients from the main thread.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import gc
import threading
from typing import Callable

from hil.bus import SimBus
from hil.clock import Scheduler
from hil.heartbeat import HeartbeatNode
from hil.realtime import RealtimeRunner
from hil.socketcand import DEFAULT_HOST, DEFAULT_PORT, SocketcandServer
from hil.world import World


def robot_status(robot, now_ns: int) -> dict:
    """A served robot: when it left its stand (since the last reset), whether (and how long after)
    it fell, how often the stand reset it, and each MCU's state, faults, watchdog trips and when it
    last heard a Sync or valid Setpoint (what feeds its watchdog: the Brain's frames)."""
    from mcu_emulator.firmware import FAULT_WATCHDOG
    from mcu_emulator.protocol import STATUS_FLAGS
    stand = robot.stand.status()
    mcus = {}
    for u in robot.mcus:
        fw = u.firmware
        last_feed_ns = fw.watchdog_deadline_ns - int(round(fw.watchdog_ms * 1_000_000))
        mcus[u.name] = {"state": fw.state.name, "faults": fw.faults, "watchdog_trips": fw.watchdog_trips,
                        "eeprom_error": fw.eeprom_error, "watchdog_fault": bool(fw.faults & FAULT_WATCHDOG),
                        "fault_names": [name.split("_", 1)[1] for i, name in enumerate(STATUS_FLAGS)
                                        if name.startswith("Fault_") and fw.faults >> i & 1],
                        "watchdog_ms": fw.watchdog_ms, "last_feed_at_s": last_feed_ns / 1e9,
                        "silent_for_s": (now_ns - last_feed_ns) / 1e9}
    return {
        "name": robot.spec.name,
        "released_at_s": stand["released_at_s"],
        "fallen": robot.plant.fallen,
        "fell_at_s": stand["fell_at_s"],
        "stand": stand,
        "mcus": mcus,
    }


class Service:
    def __init__(self, channel: str = "hil0", host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 allow_remote: bool = False, rate: float = 1.0, bitrate: int = 1_000_000,
                 heartbeat: bool = True, robot: str | None = None, log_path: str | None = None,
                 bridge_interface: str | None = None, bridge_channel: str | None = None,
                 bridge_bitrate: int | None = None, server_options: dict | None = None,
                 setup: Callable[[World], None] | None = None, seed: int = 0,
                 eeprom_dir: str | None = None, warn: Callable[[str], None] | None = None):
        scheduler = Scheduler()
        spec = None
        if robot is not None:       # the robot file says whether its bus is CAN FD (and its data rate)
            from hil.robot import load_robot_spec
            try:
                spec = load_robot_spec(robot)
            except ValueError as exc:
                raise ValueError(f"--robot {robot}: {exc}") from None
        data_bitrate = None if spec is None else spec.bus.data_bitrate_bps
        self.world = World(scheduler, SimBus(scheduler, bitrate, name=channel, seed=seed,
                                             data_bitrate_bps=data_bitrate))
        # ``warn`` hears at once (one line, rate-limited) when the simulation cannot keep ``rate``.
        self.runner = RealtimeRunner(scheduler, rate=rate, warn=warn)
        # Validates host/port/allow_remote before anything binds.
        self.server = SocketcandServer(self.world.bus, self.runner, host=host, port=port,
                                       allow_remote=allow_remote, **(server_options or {}))
        self.robot = None
        self.heartbeat = None
        if robot is not None:
            from hil.robot import build_robot
            try:
                self.robot = build_robot(self.world, spec, eeprom_dir=eeprom_dir)
            except ValueError as exc:
                raise ValueError(f"--robot {robot}: {exc}") from None
            # On its stand (the plant does not move) until a Brain has started every MCU: a
            # Brain that connects seconds after the server starts finds the robot as it was.
            # NMT RESET_NODE to the stand puts it back there after a fall (hil.robot.stand).
            self.robot.plant.held = True
        elif heartbeat:
            self.heartbeat = HeartbeatNode(self.world.bus)
        if setup is not None:
            setup(self.world)
        self.recorder = None
        if log_path is not None:
            from hil.record import Recorder
            self.recorder = Recorder(log_path).attach(self.world.bus)
        self.bridge = None
        self._external = None
        if bridge_interface is not None or bridge_channel is not None:
            if bridge_interface is None or bridge_channel is None:
                raise ValueError("bridge: give both --bridge-interface and --bridge-channel")
            import can
            from hil.bridge import Bridge
            kwargs = {} if bridge_bitrate is None else {"bitrate": bridge_bitrate}
            try:
                self._external = can.Bus(interface=bridge_interface, channel=bridge_channel, **kwargs)
            except (can.CanError, ImportError, OSError, ValueError) as exc:
                self.close_files()
                raise ValueError(f"bridge {bridge_interface}:{bridge_channel}: {exc}") from None
            self.bridge = Bridge(self.world.bus, self._external, self.runner)
        self.report = None

    async def run(self, duration_s: float | None = None, ready: Callable[[], None] | None = None,
                  flush_interval_s: float = 0.2) -> dict:
        """Serve until ``duration_s`` of simulated time has passed (None: until ``stop()``)."""
        await self.server.start()
        if self.bridge is not None:
            self.bridge.start()
        flusher = None
        if self.recorder is not None:
            flusher = asyncio.get_running_loop().create_task(self._flush_every(flush_interval_s))
        if ready is not None:
            ready()
        # What exists now (models, firmware, the DBC, compiled kernels) lives for the whole run:
        # move it out of the garbage collector's way, so its passes stay short in realtime.
        gc.collect()
        gc.freeze()
        try:
            self.report = await self.runner.run(duration_s)
        finally:
            if flusher is not None:
                flusher.cancel()
            await self.server.close()
            if self.bridge is not None:
                self.bridge.close()
            self.close_files()
        return self.summary()

    async def _flush_every(self, interval_s: float) -> None:
        while True:
            await asyncio.sleep(interval_s)
            self.recorder.flush()

    def stop(self) -> None:
        self.runner.stop()

    def close_files(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        if self._external is not None:
            self._external.shutdown()
            self._external = None

    @property
    def fd_note(self) -> str | None:
        """One line on what socketcand clients miss of a robot that sends CAN FD frames."""
        fd = () if self.robot is None else self.robot.spec.fd_messages
        if not fd:
            return None
        return (f"{self.robot.spec.name} sends CAN FD frames ({', '.join(fd)}); socketcand's raw mode carries "
                f"classic frames only, so clients get the classic ones (Status, Counters, feet, config "
                f"responses) and not these (withheld, counted in fd_withheld); a client can still send the "
                f"classic per-pair Setpoint frames, which the MCUs accept")

    def robot_status(self) -> dict:
        return robot_status(self.robot, self.world.scheduler.now_ns)

    def summary(self) -> dict:
        bus = self.world.bus.status()
        report = self.report if self.report is not None else self.runner.report()
        out = {
            "channel": self.world.bus.name,
            "socketcand": f"{self.server.host}:{self.server.port}",
            "sim_s": self.world.scheduler.now_s,
            "frames": bus["frames"],
            "error_frames": bus["error_frames"],
            "load_percent": bus["load_percent"],
            "realtime": report.as_dict(),
            "server": self.server.status(),
            "bus": bus,
        }
        if self.robot is not None:
            out["robot"] = self.robot_status()
        if self.recorder is not None:
            out["log"] = self.recorder.status()
        if self.bridge is not None:
            out["bridge"] = self.bridge.status()
        return out


class ThreadedService:
    """Run a ``Service`` in a background thread with its own asyncio loop (tests, benchmarks)."""

    def __init__(self, service: Service, duration_s: float | None = None):
        self.service = service
        self.duration_s = duration_s
        self.loop: asyncio.AbstractEventLoop | None = None
        self.result: dict | None = None
        self.error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._main, name="hil-serve", daemon=True)

    @property
    def port(self) -> int:
        return self.service.server.port

    def start(self, timeout_s: float = 10.0) -> "ThreadedService":
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise TimeoutError("service did not start in time")
        if self.error is not None:
            raise self.error
        return self

    def _main(self) -> None:
        async def main():
            self.loop = asyncio.get_running_loop()
            return await self.service.run(self.duration_s, ready=self._ready.set)
        try:
            self.result = asyncio.run(main())
        except BaseException as exc:  # reported to the caller of start()/stop()
            self.error = exc
        finally:
            self._ready.set()

    def call(self, fn: Callable, *args, timeout_s: float = 10.0):
        """Run ``fn(*args)`` on the service's loop thread and return its result."""
        if self.loop is None or not self._thread.is_alive():
            return fn(*args)
        future: concurrent.futures.Future = concurrent.futures.Future()

        def run():
            try:
                future.set_result(fn(*args))
            except BaseException as exc:
                future.set_exception(exc)
        self.loop.call_soon_threadsafe(run)
        return future.result(timeout_s)

    def stop(self, timeout_s: float = 10.0) -> dict:
        if self._thread.is_alive() and self.loop is not None:
            try:
                self.loop.call_soon_threadsafe(self.service.stop)
            except RuntimeError:    # the loop closed meanwhile: the service has stopped already
                pass
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise TimeoutError("service did not stop in time")
        if self.error is not None:
            raise self.error
        return self.result

    def __enter__(self) -> "ThreadedService":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
