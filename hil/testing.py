"""HIL test helpers by DBC name, the same on the emulated robot and on a real bus.

``HilTester`` wraps one python-can bus and the DBC (cantools encodes and decodes every frame by
name). Every frame it receives is kept with its arrival time on the tester's clock:

- on the emulated robot in lockstep (``hilsim``) the clock is the simulation's: ``wait_ms`` and
  ``expect`` advance simulated time exactly, nothing sleeps, and deadlines are exact;
- on any other bus (the robot served over socketcand, a real adapter) the clock is the wall clock
  (``time.monotonic_ns``) and every deadline gets ``tolerance_ms`` on top, stated in failures.

    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect("LeftLeg_Status", State="OPERATIONAL", within_ms=5)
    feed = hil.periodic("Sync", period_ms=5, Counter=1)
    hil.wait_ms(100)
    angle = hil.signal("LeftLeg_JointState0", "AnklePitch_Position")
    feed.stop()
    hil.expect("LeftLeg_Status", State="FAULT", Fault_Watchdog=1, within_ms=60)

Expected signal values are value-table names (``"OPERATIONAL"``), numbers (compared with ``==``;
``pytest.approx`` works) or predicates (``lambda v: v > 2.0``). ``expect`` returns the matching
``Received`` (signals, arrival time, ``after_ms`` from the start of the wait); when nothing matches
it fails with the last frame of that message it saw (when, and which of its signals differed) and
the last frame of any kind.

The pytest plugin (``hil.pytest_plugin``) builds one per test on the target of its command line
(the served robot's process: ``hil.served_robot``).
"""
from __future__ import annotations

from collections import deque
from typing import Callable

import can

from dbc import objects
from hil.benchlib.loop import clock_for
from hil.clock import NS_PER_MS

HISTORY_FRAMES = 200_000          # frames kept for expect(..., since_ms=...) and failure messages
DEFAULT_SIGNAL_WAIT_MS = 1000.0   # signal(): how long to wait for a first frame of the message


def _ms(ns: int) -> float:
    return ns / NS_PER_MS


class Received:
    """One received frame: its DBC message, arrival time on the tester's clock, decoded signals."""

    __slots__ = ("message", "frame_id", "data", "t_ns", "bus_timestamp_s", "after_ms", "seq", "_signals")

    def __init__(self, message, frame_id: int, data: bytes, t_ns: int, bus_timestamp_s: float, seq: int = 0):
        self.message = message                  # cantools Message, or None for an unknown id
        self.frame_id = frame_id
        self.data = data
        self.t_ns = t_ns
        self.bus_timestamp_s = bus_timestamp_s  # the bus's own timestamp (adapter or server clock)
        self.after_ms: float | None = None      # set by expect: t_ms - the start of its window
        self.seq = seq                          # order of reception (0, 1, ...)
        self._signals = None

    @property
    def name(self) -> str:
        return self.message.name if self.message is not None else f"0x{self.frame_id:03X}"

    @property
    def t_ms(self) -> float:
        return _ms(self.t_ns)

    @property
    def signals(self) -> dict | None:
        """Decoded signals (value-table names as cantools' NamedSignalValue); None if the frame does
        not fit its DBC message (wrong length)."""
        if self._signals is None and self.message is not None:
            try:
                self._signals = self.message.decode(self.data, decode_choices=True)
            except Exception:   # cantools raises several types for a frame that does not fit
                self._signals = {}
        return self._signals or None

    def __getitem__(self, signal: str):
        signals = self.signals
        if signals is None:
            raise KeyError(f"{self.name}: frame {self.data.hex()} does not decode")
        return signals[signal]

    def describe(self) -> str:
        signals = self.signals
        shown = ", ".join(f"{k}={v}" for k, v in signals.items()) if signals else self.data.hex()
        return f"{self.name} at {self.t_ms:.3f} ms: {shown}"


def value_matches(value, expected) -> bool:
    """A decoded signal value against an expectation: a value-table name, a predicate, a number."""
    if isinstance(expected, str):
        return str(value) == expected
    if callable(expected) and not isinstance(expected, (int, float)):
        return bool(expected(value))
    raw = getattr(value, "value", value)     # NamedSignalValue compares by name only
    return expected == raw


def _describe_expected(expected) -> str:
    if isinstance(expected, str):
        return repr(expected)
    if callable(expected) and not isinstance(expected, (int, float)):
        return getattr(expected, "__name__", "a predicate")
    return repr(expected)


class PeriodicSender:
    """A message sent every ``period_ms`` (python-can's ``send_periodic``: on the simulated clock
    for hilsim, a wall-clock thread otherwise). ``update(**signals)`` changes the data in place."""

    def __init__(self, tester: "HilTester", message, period_ms: float, signals: dict):
        if not period_ms > 0:
            raise ValueError(f"period_ms must be positive, got {period_ms!r}")
        self._tester = tester
        self._message = message
        self.signals = dict(signals)
        self.period_ms = float(period_ms)
        self._task = tester.bus.send_periodic(tester.encode(message.name, **signals), period_ms / 1000.0)
        self.stopped = False

    def update(self, **signals) -> None:
        self.signals.update(signals)
        self._task.modify_data(self._tester.encode(self._message.name, **self.signals))

    @property
    def task_error(self):
        """Why the bus stopped the task on its own (a send that failed), or None."""
        return getattr(self._task, "error", None)

    def stop(self) -> None:
        if not self.stopped:
            self._task.stop()
            self.stopped = True


class HilTester:
    """DBC-named helpers on one python-can bus (see the module docstring).

    ``exact``: the bus runs on simulated time (deadlines exact, no tolerance).
    ``status_messages``: names of the robot's Status messages (``hil_fresh_robot`` bookkeeping: was
    an MCU seen OPERATIONAL or an NMT START sent, i.e. may a served robot have left its stand).
    """

    def __init__(self, bus: can.BusABC, db, *, tolerance_ms: float = 0.0, robot=None, world=None,
                 description: str = "", status_messages: tuple[str, ...] = ()):
        self.bus = bus
        self.db = db
        self._clock = clock_for(bus)
        self.exact = hasattr(bus, "sim_time_s")
        self.tolerance_ms = 0.0 if self.exact else float(tolerance_ms)
        self.description = description
        self._robot = robot
        self._world = world
        self.history: deque[Received] = deque(maxlen=HISTORY_FRAMES)
        self._last: dict[int, Received] = {}
        self._periodic: list[PeriodicSender] = []
        self._messages = {m.name: m for m in db.messages}
        self._by_id = {(m.frame_id, m.is_extended_frame): m for m in db.messages}
        self.status_messages = tuple(status_messages)
        self._status_ids = {self._messages[n].frame_id for n in status_messages if n in self._messages}
        self.saw_operational = False
        self._min_delay_ns: int | None = None   # wall targets: arrival - bus timestamp, least seen
        self.max_lag_ms = 0.0                   # ... and how much later than that a frame came
        self._recorded = 0
        self.started_ns = self._now_ns()

    # ------------------------------------------------------------------ time
    def _now_ns(self) -> int:
        return self._clock.now_ns()

    def now_ms(self) -> float:
        """The tester's clock (simulated ms in lockstep, monotonic wall ms otherwise)."""
        return _ms(self._now_ns())

    def wait_ms(self, ms: float) -> None:
        """Let ``ms`` pass (simulated exactly in lockstep), keeping every frame that arrives."""
        if not ms >= 0:
            raise ValueError(f"wait_ms: ms must be >= 0, got {ms!r}")
        self._pump(self._now_ns() + round(ms * NS_PER_MS))

    # ------------------------------------------------------------------ sending
    def message(self, name: str):
        """The DBC message called ``name``; a KeyError naming close matches otherwise."""
        try:
            return self._messages[name]
        except KeyError:
            import difflib
            close = difflib.get_close_matches(name, self._messages, n=4)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise KeyError(f"no message {name!r} in the DBC{hint}") from None

    def encode(self, name: str, **signals) -> can.Message:
        """A python-can message of DBC message ``name`` from physical values / value-table names."""
        msg = self.message(name)
        try:
            data = msg.encode(signals, strict=True)
        except Exception as exc:   # cantools: EncodeError, KeyError, ValueError for bad signals
            raise ValueError(f"{name}: cannot encode {signals}: {' '.join(str(exc).split())}") from None
        if msg.is_fd:     # a CAN FD message of the DBC goes as one (BRS from its CANFD_BRS)
            from dbc.codec import Codec
            return can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=msg.is_extended_frame,
                               is_fd=True, bitrate_switch=Codec.of(self.db)[name].bitrate_switch)
        return can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=msg.is_extended_frame)

    def send(self, name: str, **signals) -> bytes:
        """Send DBC message ``name`` once; returns its data bytes."""
        out = self.encode(name, **signals)
        if name == "Nmt" and str(signals.get("Command")) in ("START", "1"):
            self.saw_operational = True      # the robot may leave its stand, even if no Status says so
        self.bus.send(out)
        return bytes(out.data)

    def periodic(self, name: str, period_ms: float, **signals) -> PeriodicSender:
        """Send ``name`` every ``period_ms`` until ``.stop()`` (or the end of the test)."""
        sender = PeriodicSender(self, self.message(name), period_ms, signals)
        self._periodic.append(sender)
        return sender

    # ------------------------------------------------------------------ receiving
    def _record(self, msg: can.Message) -> Received:
        t_ns = round(msg.timestamp * 1e9) if self.exact else self._now_ns()
        if not self.exact:
            self._note_lag(t_ns - round(msg.timestamp * 1e9))
        definition = self._by_id.get((msg.arbitration_id, msg.is_extended_id))
        rec = Received(definition, msg.arbitration_id, bytes(msg.data), t_ns, msg.timestamp, self._recorded)
        self._recorded += 1
        self.history.append(rec)
        self._last[msg.arbitration_id] = rec
        if msg.arbitration_id in self._status_ids and not self.saw_operational:
            state = (rec.signals or {}).get("State")
            self.saw_operational = str(state) == "OPERATIONAL"
        return rec

    def _note_lag(self, delay_ns: int) -> None:
        """Frames that reach the test later than the best seen (arrival minus the bus's own
        timestamp, whose clocks differ by a constant): the host's latency, or a server behind."""
        if self._min_delay_ns is None or delay_ns < self._min_delay_ns:
            self._min_delay_ns = delay_ns
        lag_ms = _ms(delay_ns - self._min_delay_ns)
        if lag_ms > self.max_lag_ms:
            self.max_lag_ms = lag_ms

    def _pump(self, deadline_ns: int, stop: Callable[[Received], bool] | None = None) -> Received | None:
        """Receive until ``deadline_ns`` (or until ``stop(frame)`` holds); record every frame."""
        while True:
            now = self._now_ns()
            timeout_s = max(0.0, (deadline_ns - now) / 1e9)
            msg = self.bus.recv(timeout_s)
            if msg is None:
                if self._now_ns() >= deadline_ns:
                    return None
                continue
            if msg.is_error_frame:
                continue
            rec = self._record(msg)
            if stop is not None and stop(rec):
                return rec

    def drain(self) -> None:
        """Record whatever has already arrived (no waiting)."""
        while True:
            msg = self.bus.recv(0.0)
            if msg is None:
                return
            if not msg.is_error_frame:
                self._record(msg)

    def _matcher(self, msg, conditions: dict) -> Callable[[Received], bool]:
        for signal in conditions:
            if signal not in {s.name for s in msg.signals}:
                raise KeyError(f"{msg.name} has no signal {signal!r}; it has "
                               f"{', '.join(s.name for s in msg.signals)}")

        def matches(rec: Received) -> bool:
            if rec.frame_id != msg.frame_id or rec.message is not msg:
                return False
            signals = rec.signals
            if signals is None:
                return False
            return all(s in signals and value_matches(signals[s], v) for s, v in conditions.items())
        return matches

    def expect(self, name: str, within_ms: float, *, since_ms: float | None = None,
               after: Received | None = None, **signals) -> Received:
        """The first frame of ``name`` whose signals match, arriving within ``within_ms`` of
        ``since_ms`` (default: now; an earlier ``since_ms`` also searches frames already received;
        ``after``: received after that frame, the window counted from it).
        On a wall-clock bus the window is ``within_ms + tolerance_ms``. Fails with what was seen."""
        msg = self.message(name)
        if not within_ms >= 0:
            raise ValueError(f"expect: within_ms must be >= 0, got {within_ms!r}")
        matches = self._matcher(msg, signals)
        first_seq = self._recorded            # without since_ms: only frames not received before
        if after is not None:
            first_seq, since_ms = after.seq + 1, None
        self.drain()
        start_ns = (after.t_ns if after is not None else self._now_ns() if since_ms is None
                    else round(since_ms * NS_PER_MS))
        deadline_ns = start_ns + round((within_ms + self.tolerance_ms) * NS_PER_MS)
        found = next((r for r in self.history if start_ns <= r.t_ns <= deadline_ns
                      and (since_ms is not None or r.seq >= first_seq) and matches(r)), None)
        if found is None and self._now_ns() < deadline_ns:
            found = self._pump(deadline_ns, matches)
            if found is not None and found.t_ns > deadline_ns:
                found = None
        if found is None:
            raise AssertionError(self._failure(msg, signals, within_ms, start_ns, deadline_ns))
        found.after_ms = _ms(found.t_ns - start_ns)
        return found

    def expect_none(self, name: str, for_ms: float, **signals) -> None:
        """Fail if a frame of ``name`` with these signals arrives within the next ``for_ms``."""
        msg = self.message(name)
        matches = self._matcher(msg, signals)
        first_seq = self._recorded
        self.drain()
        start_ns = self._now_ns()
        found = next((r for r in self.history if r.seq >= first_seq and matches(r)), None)
        if found is None:
            found = self._pump(start_ns + round(for_ms * NS_PER_MS), matches)
        if found is not None:
            wanted = ", ".join(f"{k}={_describe_expected(v)}" for k, v in signals.items()) or "any signals"
            raise AssertionError(f"{name} with {wanted} arrived {_ms(found.t_ns - start_ns):.3f} ms into a "
                                 f"{for_ms:g} ms window that should have had none: {found.describe()}")

    def collect(self, name: str, for_ms: float) -> list[Received]:
        """Every frame of ``name`` arriving in the next ``for_ms``, in order."""
        msg = self.message(name)
        first_seq = self._recorded
        self.drain()
        self._pump(self._now_ns() + round(for_ms * NS_PER_MS))
        return [r for r in self.history if r.seq >= first_seq and r.message is msg]

    def between(self, name: str, first: Received, last: Received) -> list[Received]:
        """Frames of ``name`` received after ``first`` and up to ``last`` (inclusive), in order."""
        msg = self.message(name)
        return [r for r in self.history if first.seq < r.seq <= last.seq and r.message is msg]

    def last(self, name: str) -> Received | None:
        """The latest frame of ``name`` received so far (after recording what has arrived)."""
        self.drain()
        rec = self._last.get(self.message(name).frame_id)
        return rec if rec is not None and rec.message is self.message(name) else None

    def signal(self, name: str, signal: str, within_ms: float = DEFAULT_SIGNAL_WAIT_MS):
        """The latest value of ``signal`` in message ``name`` (waits up to ``within_ms`` for a first
        frame if none has arrived yet)."""
        msg = self.message(name)
        if signal not in {s.name for s in msg.signals}:
            raise KeyError(f"{name} has no signal {signal!r}; it has {', '.join(s.name for s in msg.signals)}")
        rec = self.last(name)
        if rec is None or rec.signals is None or signal not in rec.signals:
            rec = self.expect(name, within_ms, **{signal: lambda v: True})
        return rec[signal]

    def _failure(self, msg, conditions: dict, within_ms: float, start_ns: int, deadline_ns: int) -> str:
        wanted = ", ".join(f"{k}={_describe_expected(v)}" for k, v in conditions.items())
        clock = ("exact simulated time" if self.exact
                 else f"wall clock, {within_ms:g} ms + {self.tolerance_ms:g} ms tolerance")
        lines = [f"no {msg.name}{' with ' + wanted if wanted else ''} within {within_ms:g} ms "
                 f"(window {_ms(start_ns):.3f} .. {_ms(deadline_ns):.3f} ms, {clock}; {self.description})"]
        last = self._last.get(msg.frame_id)
        if last is None or last.message is not msg:
            lines.append(f"  no {msg.name} frame at all since the tester started at {_ms(self.started_ns):.3f} ms")
        else:
            lines.append(f"  last {last.describe()}")
            signals = last.signals or {}
            diffs = [f"{k}={signals.get(k)} (wanted {_describe_expected(v)})" for k, v in conditions.items()
                     if k not in signals or not value_matches(signals[k], v)]
            if diffs:
                lines.append(f"  differs in: {', '.join(diffs)}")
        in_window = sum(1 for r in self.history if start_ns <= r.t_ns <= deadline_ns)
        lines.append(f"  {in_window} frames of any kind arrived in the window" +
                     (f"; the last: {self.history[-1].describe()}" if self.history else ""))
        return "\n".join(lines)

    def reset(self, within_ms: float = 1000.0) -> None:
        """NMT RESET_NODE to every node; returns once every MCU of the robot has booted (see
        ``reset_mcus``): configuration written over CAN is gone, the MCUs are PRE_OPERATIONAL."""
        reset_mcus(self, self.status_messages, within_ms=within_ms)

    # ------------------------------------------------------------------ MCU configuration
    def sdo(self, mcu: str, index: int, subindex: int = 0, write: int | None = None, size: int = 4,
            within_ms: float = 1000.0) -> Received:
        """One expedited SDO transfer to ``<mcu>_SdoRequest`` (CiA 301: an upload, or with
        ``write`` a download of ``size`` bytes) and its ``<mcu>_SdoResponse``, matched by object:
        ``Scs`` UPLOAD (``Data``), DOWNLOAD (written) or ABORT (``AbortCode``)."""
        # Only an answer received after the request counts (an earlier one to the same object may
        # carry the same timestamp); the window opens before the request goes out, as a quick
        # answer can be recorded (on a wall-clock bus, stamped) before expect() starts looking.
        self.drain()
        last = self.history[-1] if self.history else None
        since_ms = self._now_ns() / NS_PER_MS
        if write is None:
            self.send(f"{mcu}_SdoRequest", Ccs="UPLOAD", SizeIndicated=0, Expedited=0, EmptyBytes=0,
                      Index=index, SubIndex=subindex)
        else:
            self.send(f"{mcu}_SdoRequest", Ccs="DOWNLOAD", SizeIndicated=1, Expedited=1,
                      EmptyBytes=4 - size, Index=index, SubIndex=subindex, Data=write)
        if last is not None:
            return self.expect(f"{mcu}_SdoResponse", within_ms, after=last, Index=index, SubIndex=subindex)
        return self.expect(f"{mcu}_SdoResponse", within_ms, since_ms=since_ms, Index=index, SubIndex=subindex)

    def config(self, mcu: str, command: str, parameter: str = "POSITION_KP", value: float = 0.0,
               channel: int = 0, within_ms: float = 1000.0) -> Received:
        """The MCU's configuration by SDO (``dbc.objects``): ``command`` READ or WRITE of a
        parameter object (2000h + k, subindex channel + 1; a node-wide one subindex 0), SAVE
        (1010h "save") or RESTORE_DEFAULTS (1011h "load"), e.g. ``config("LeftLeg", "READ",
        "POSITION_KP")``. Returns the ``<mcu>_SdoResponse`` (``config_value`` reads a READ's value)."""
        if command in ("SAVE", "RESTORE_DEFAULTS"):
            save = command == "SAVE"
            return self.sdo(mcu, objects.STORE_PARAMETERS if save else objects.RESTORE_DEFAULTS, 1,
                            objects.SIGNATURE_SAVE if save else objects.SIGNATURE_LOAD, 4, within_ms)
        described = objects.PARAMETER_BY_NAME.get(parameter)
        if described is None or command not in ("READ", "WRITE"):
            raise ValueError(f"config: {command!r} {parameter!r}: commands READ, WRITE, SAVE, "
                             f"RESTORE_DEFAULTS; parameters {', '.join(objects.PARAMETER_BY_NAME)}")
        subindex = channel + 1 if described.per_channel else 0
        bits = objects.real32_bits(float(value)) if command == "WRITE" else None
        return self.sdo(mcu, described.index, subindex, bits, 4, within_ms)

    def configure(self, mcu: str, parameter: str, value: float, channel: int = 0,
                  within_ms: float = 1000.0) -> Received:
        """WRITE ``parameter`` of ``channel`` (not saved); the response says whether it took
        (``Scs`` DOWNLOAD, or ABORT with its ``AbortCode``)."""
        return self.config(mcu, "WRITE", parameter, value, channel, within_ms)

    def read_config(self, mcu: str, parameter: str, channel: int = 0, within_ms: float = 1000.0) -> float:
        """The value of ``parameter`` in effect on ``channel``."""
        return config_value(self.config(mcu, "READ", parameter, 0.0, channel, within_ms))

    def clear_fault(self, mcu: str, within_ms: float = 1000.0) -> Received:
        """Write CLEAR_FAULT (2100h = 1): FAULT -> PRE_OPERATIONAL, Warn_EepromError acknowledged."""
        return self.sdo(mcu, objects.CLEAR_FAULT, 0, objects.CLEAR_FAULT_VALUE, 1, within_ms)

    # ------------------------------------------------------------------ the emulator's insides
    def _insides(self, what: str):
        if self._robot is None:
            raise RuntimeError(f"hil.{what} needs the emulated robot in this process ({self.description}); "
                               "mark the test @pytest.mark.hil_emulator_only so it skips on other targets")

    @property
    def robot(self):
        """The emulated ``hil.robot.Robot`` (firmware, drive, plant): in-process target only."""
        self._insides("robot")
        return self._robot

    @property
    def node_name(self) -> str:
        """The tester's own node on the bus model (e.g. to inject faults on what it sends)."""
        self._insides("node_name")
        return self.bus.node.name

    @property
    def sim_bus(self):
        """The timed bus model (``hil.bus.SimBus``): in-process target only."""
        self._insides("sim_bus")
        return self._world.bus

    def fault(self, kind: str, message: str | None = None, *, delay_ms: float = 0.0,
              start_ms: float | None = None, end_ms: float | None = None, **rule):
        """Add a fault rule (``drop``, ``corrupt``, ``delay``) to the bus model for frames of DBC
        ``message`` (None: every frame), from ``start_ms`` (default now) to ``end_ms``."""
        from hil.bus import FaultRule
        self._insides("fault")
        can_id = None if message is None else self.message(message).frame_id
        start_ns = self._now_ns() if start_ms is None else round(start_ms * NS_PER_MS)
        end_ns = None if end_ms is None else round(end_ms * NS_PER_MS)
        return self._world.bus.add_fault(FaultRule(kind, can_id=can_id, start_ns=start_ns, end_ns=end_ns,
                                                   delay_ns=round(delay_ms * NS_PER_MS), **rule))

    # ------------------------------------------------------------------ life cycle
    def stop_periodic(self) -> None:
        for sender in self._periodic:
            sender.stop()
        self._periodic.clear()


def config_value(reply: Received) -> float:
    """The REAL32 value an SDO upload answer carries; AssertionError for any other answer."""
    if str(reply["Scs"]) != "UPLOAD":
        raise AssertionError(f"not an SDO upload answer: {reply.describe()}")
    return objects.real32_value(int(reply["Data"]))


def await_boot(tester: HilTester, status_messages: tuple[str, ...], within_ms: float,
               since_ms: float | None = None) -> None:
    """Each MCU's Status in PRE_OPERATIONAL (the boot-up one on a fresh or reset robot)."""
    since = tester.now_ms() if since_ms is None else since_ms
    for name in status_messages:
        tester.expect(name, within_ms, since_ms=since, State="PRE_OPERATIONAL")


def reset_mcus(tester: HilTester, status_messages: tuple[str, ...], within_ms: float = 20.0,
               traffic_within_ms: float = 5000.0, status_cycle_ms: float = 100.0) -> None:
    """Wait for traffic (a socketcand server holds frames for a moment after the handshake), send
    NMT RESET_NODE to every node, then wait for each MCU's boot-up Status and the one after it.

    The boot-up Status is PRE_OPERATIONAL with HeartbeatCounter 0; a periodic Status sent before
    the reset, still on its way, can look the same (the counter wraps at 16) while the MCU is about
    to boot. Only the boot-up Status is followed by one with HeartbeatCounter 1, so the MCU is past
    BOOT (and takes commands) once that one has arrived.
    """
    if tester._pump(tester._now_ns() + round(traffic_within_ms * NS_PER_MS), lambda rec: True) is None:
        tester.max_lag_ms = max(tester.max_lag_ms, traffic_within_ms)
        raise RuntimeError(f"no frame on the bus in {traffic_within_ms:g} ms ({tester.description}): "
                           "is the robot powered and connected?")
    since = tester.now_ms()
    tester.send("Nmt", Command="RESET_NODE", NodeId="ALL")
    for name in status_messages:
        boot = tester.expect(name, within_ms, since_ms=since, State="PRE_OPERATIONAL", HeartbeatCounter=0)
        tester.expect(name, status_cycle_ms + within_ms, since_ms=boot.t_ms, State="PRE_OPERATIONAL",
                      HeartbeatCounter=1)


def status_message_names(db, nodes) -> tuple[str, ...]:
    """The Status message of each MCU node in ``nodes`` (the DBC's ``<Prefix>_Status`` it sends)."""
    out = []
    for node in nodes:
        names = [m.name for m in db.messages if m.name.endswith("_Status") and node in m.senders]
        if not names:
            raise ValueError(f"node {node!r} sends no *_Status message in the DBC")
        out.append(names[0])
    return tuple(out)
