"""The fault campaign: break the emulated robot on purpose, in a standard way, and measure how it
reacts on the bus.

``SCENARIOS`` is the library: each ``Scenario`` names a fault, the safe reaction expected of the
firmware (or of the LMD18200 where the bridge itself reacts), and the function that runs it on a
``Rig``. ``run_scenario`` builds a fresh robot for each (lockstep, in-process, simulated time, so
every time measured is exact and the same seed gives the same numbers), injects the fault at a
known instant and finds the first frame on the bus that shows the reaction (a Status with FAULT
and its fault flag, an SDO abort code, ...). The time from the injection to that frame
is compared with a bound made of the firmware's own numbers (its watchdog, fault-filter times,
control period and Status cycle, from the robot file and the DBC) plus the bus's worst-case frame
time (Davis et al. 2007), and the bound's derivation is part of the result.

The rig: the robot on its stand (``hil.robot.stand.Stand.hold``: the plant held in its initial
posture, joints blocked, so a commanded duty stalls the motor), a Brain on the bus (a python-can
``hilsim`` bus through ``hil.testing.HilTester``) that feeds the watchdog with Sync and holds
every joint in POSITION mode at its initial angle, at the robot's traffic-profile cycle times.
Frames and signals are named by the DBC (``dbc/robot.dbc``); no identifier or layout is written
here. Faults are injected through the bus model (``hil.bus``: corrupt, bus-off, babbling) and
the robot's injection points (``hil.robot.Robot.inject_pot_counts``, ``set_supply_v``,
``overload_corner``).

A scenario that needs something the robot lacks (a foot) says so in ``Result.skipped``
(``Scenario.needs_foot``).
"""
from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from typing import Callable

from hil.clock import NS_PER_MS

_channels = itertools.count()

# ISO 11898-1 fault confinement: TEC += 8 per transmit error, bus-off above 255 -> 32 errors.
ERRORS_TO_BUS_OFF = 32
CORRUPTION_PROBABILITY = 1e-3
CORRUPTION_RUN_MS = 3000.0


@dataclass
class Outcome:
    """What a scenario measured."""
    passed: bool
    reaction: str                    # the frame (and signals) that showed the reaction
    after_ms: float | None           # from the injection to that frame (simulated, exact)
    bound_ms: float | None           # the deadline it was held to
    bound: str                       # how the deadline follows from the firmware's numbers
    detail: str = ""                 # what else was measured / why it failed


@dataclass
class Result:
    scenario: str
    title: str
    robot: str
    expected: str
    outcome: Outcome | None = None
    skipped: str | None = None       # why the scenario does not apply to this robot

    @property
    def passed(self) -> bool:
        return self.skipped is not None or (self.outcome is not None and self.outcome.passed)

    @property
    def verdict(self) -> str:
        return "n/a" if self.skipped is not None else "pass" if self.passed else "FAIL"

    def as_dict(self) -> dict:
        out = {"scenario": self.scenario, "title": self.title, "robot": self.robot,
               "expected": self.expected, "result": self.verdict}
        if self.skipped is not None:
            out["not_applicable"] = self.skipped
        else:
            o = self.outcome
            out.update(reaction=o.reaction, after_ms=_rounded(o.after_ms), bound_ms=_rounded(o.bound_ms),
                       bound=o.bound, detail=o.detail)
        return out


def _rounded(ms: float | None) -> float | None:
    return None if ms is None else round(ms, 4)


# ------------------------------------------------------------------------------------- the rig
class Rig:
    """The robot on its stand and a Brain on its bus (see the module doc). ``target`` is the MCU
    the per-MCU faults go to (the robot's first; ``with_foot``: the first that reads a foot)."""

    def __init__(self, robot, seed: int = 0, with_foot: bool = False):
        import can

        import dbc
        from hil.bus.frame import worst_case_bit_length
        from hil.robot import build_robot
        from hil.testing import HilTester, await_boot, status_message_names
        from hil.world import get_world
        self.channel = f"faults-{next(_channels)}"
        self.world = get_world(self.channel, 1_000_000, seed=seed)
        self.robot = build_robot(self.world, robot, seed=seed)
        self.robot.stand.hold()
        self.db = dbc.load()
        self.statuses = status_message_names(self.db, [m.name for m in self.robot.mcus])
        self.prefixes = [status[:-len("_Status")] for status in self.statuses]   # per MCU, e.g. LeftLeg
        self.bus = can.Bus(interface="hilsim", channel=self.channel, node_name="brain")
        self.hil = HilTester(self.bus, self.db, robot=self.robot, world=self.world,
                             status_messages=self.statuses, description=f"fault campaign on {self.robot.spec.name}")
        units = [u for u in self.robot.mcus if u.foot_cells is not None] if with_foot else self.robot.mcus
        self.target = units[0]
        self.status = self.statuses[self.robot.mcus.index(self.target)]
        self.prefix = self.prefixes[self.robot.mcus.index(self.target)]
        fw = self.target.firmware
        self.control_ms = self.target.spec.control_period_us / 1000.0
        self.status_cycle_ms = next(tx.cycle_ms for tx in fw.protocol.periodic if tx.kind == "Status")
        self.frame_ms = worst_case_bit_length(8) * self.world.bus.bit_ns / NS_PER_MS
        self.feeds: dict = {}                         # message -> the Brain's periodic sender
        self.fault_times_ns: dict[str, int] = {}     # MCU node -> tick its firmware went to FAULT
        self.robot.on_step.append(self._watch_states)
        await_boot(self.hil, self.statuses, within_ms=5.0)

    # -- timing: the firmware's own numbers -------------------------------------------------
    @property
    def report_ms(self) -> float:
        """A state change's Status goes out at the next control tick and is on the wire within
        the next control period (the bus below full load)."""
        return 2.0 * self.control_ms

    def report_bound(self) -> str:
        return f"+ 2 control periods ({self.report_ms:g} ms: the tick that sends it, the bus)"

    def cycle_ms(self, message: str) -> float:
        """The message's cycle time in the robot's traffic profile (the DBC's otherwise)."""
        return float(self.robot.spec.traffic_ms.get(message) or self.hil.message(message).cycle_time)

    # -- the Brain ---------------------------------------------------------------------------
    def start_brain(self, send_start: bool = True) -> None:
        """Feed Sync and every Setpoint of the robot (DUTY mode, 0 %: drives enabled and idle);
        NMT START; every MCU OPERATIONAL."""
        self.feeds = {"Sync": self.hil.periodic("Sync", self.cycle_ms("Sync"), Counter=1)}
        for name in self.setpoints():
            self.feeds[name] = self.hil.periodic(name, self.cycle_ms(name), Mode="DUTY",
                                                 **{d: 0.0 for d in self._duties(name)})
        if send_start:
            since = self.hil.now_ms()
            self.hil.send("Nmt", Command="START", NodeId="ALL")
            for status in self.statuses:
                self.hil.expect(status, within_ms=self.report_ms, since_ms=since, State="OPERATIONAL")

    def setpoints(self) -> list[str]:
        """The Setpoint messages the Brain sends this robot: its MCUs' pairs that have channels
        (and that its traffic profile sends)."""
        out = []
        for unit, prefix in zip(self.robot.mcus, self.prefixes):
            for pair in range((len(unit.spec.channels) + 1) // 2):
                name = f"{prefix}_Setpoint{pair}"
                if not self.robot.spec.traffic_ms or name in self.robot.spec.traffic_ms:
                    out.append(name)
        return out

    def _duties(self, name: str) -> list[str]:
        return [s.name for s in self.hil.message(name).signals if s.name.endswith("_Duty")]

    def stop_brain(self) -> None:
        for feed in self.feeds.values():
            feed.stop()
        self.feeds = {}

    def setpoint(self, pair: int = 0) -> str:
        return f"{self.prefix}_Setpoint{pair}"

    def drive_duty(self, channel: int, duty_pct: float) -> None:
        """The Brain commands ``duty_pct`` on the target's ``channel`` (DUTY mode, bench work),
        0 on the other actuator of its pair."""
        name = self.setpoint(channel // 2)
        self.feeds[name].update(**{d: (duty_pct if i == channel % 2 else 0.0) for i, d in enumerate(self._duties(name))})

    def joint_signal(self, channel: int, quantity: str) -> tuple[str, str]:
        """(JointState message, signal) of the target's ``channel``, e.g. quantity "Current"."""
        name = f"{self.prefix}_JointState{channel // 2}"
        signals = [s.name for s in self.hil.message(name).signals if s.name.endswith("_" + quantity)]
        return name, signals[channel % 2]

    # -- what the emulator's insides saw (beside the bus) -------------------------------------
    def _watch_states(self, t_ns: int) -> None:
        from mcu_emulator.state_machine import State
        for unit in self.robot.mcus:
            if unit.firmware.state == State.FAULT and unit.name not in self.fault_times_ns:
                self.fault_times_ns[unit.name] = t_ns

    def braked(self, target_only: bool = False) -> bool:
        """Every channel of the target (or of every MCU) braked (the LMD18200's BRAKE pin)."""
        units = [self.target] if target_only else self.robot.mcus
        return all(all(u.firmware.outputs.brake) for u in units)

    def close(self) -> None:
        from hil.world import drop_world
        self.stop_brain()
        self.hil.stop_periodic()
        self.bus.shutdown()
        self.robot.stop()
        drop_world(self.channel)


def expect_reaction(rig: Rig, message: str, since_ms: float, bound_ms: float, bound: str,
            lower_ms: float | None = None, **signals) -> tuple[Outcome, object]:
    """The first ``message`` with ``signals`` after ``since_ms`` (the injection), within the
    bound (and not before ``lower_ms``) -> (Outcome, the frame or None)."""
    wanted = " ".join(f"{k}={getattr(v, '__name__', v)}" for k, v in signals.items())
    try:
        rec = rig.hil.expect(message, within_ms=bound_ms, since_ms=since_ms, **signals)
    except AssertionError as exc:
        return Outcome(False, f"no {message} {wanted}", None, bound_ms, bound, str(exc)), None
    early = lower_ms is not None and rec.after_ms < lower_ms
    return Outcome(not early, f"{message} {wanted}", rec.after_ms, bound_ms, bound,
                   f"earlier than {lower_ms:g} ms" if early else ""), rec


def _all_statuses(rig: Rig, outcome: Outcome, since_ms: float, **signals) -> Outcome:
    """The other MCUs' Status with ``signals`` within the same bound (a robot of several MCUs)."""
    for status in rig.statuses:
        if status == rig.status or not outcome.passed:
            continue
        other, _ = expect_reaction(rig, status, since_ms, outcome.bound_ms, outcome.bound, **signals)
        if not other.passed:
            outcome.passed = False
            outcome.detail = f"{status}: {other.detail}"
        else:
            _with(outcome, True, f"{status} at {other.after_ms:.3f} ms")
    return outcome


def _named(predicate, text: str):
    """A signal predicate that prints as ``text`` in a reaction."""
    predicate.__name__ = text
    return predicate


def _with(outcome: Outcome, ok: bool, note: str) -> Outcome:
    outcome.detail = "; ".join(x for x in (outcome.detail, note) if x)
    outcome.passed = outcome.passed and ok
    return outcome


# ------------------------------------------------------------------------------------ scenarios
def brain_silent(rig: Rig) -> Outcome:
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    watchdog_ms = rig.target.firmware.watchdog_ms
    feed_ms = rig.cycle_ms("Sync")
    t0 = rig.hil.now_ms()
    rig.stop_brain()
    outcome, _ = expect_reaction(rig, rig.status, t0, watchdog_ms + rig.report_ms,
                         f"watchdog_ms {watchdog_ms:g} {rig.report_bound()}; not before watchdog_ms - "
                         f"one Sync period ({feed_ms:g} ms)", lower_ms=watchdog_ms - feed_ms,
                         State="FAULT", Fault_Watchdog="ACTIVE")
    outcome = _all_statuses(rig, outcome, t0, State="FAULT", Fault_Watchdog="ACTIVE")
    return _with(outcome, rig.braked(), "every channel braked" if rig.braked() else "NOT braked")


def brain_restart(rig: Rig) -> Outcome:
    """A restart quicker than the watchdog goes unnoticed; a slower one leaves the MCU in FAULT,
    which START alone does not leave (docs/protocol.md): CLEAR_FAULT (SDO 2100h), then START."""
    watchdog_ms = rig.target.firmware.watchdog_ms
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    rig.stop_brain()                                   # quick restart: back within half the watchdog
    rig.hil.wait_ms(watchdog_ms / 2)
    rig.start_brain(send_start=False)
    try:
        rig.hil.expect_none(rig.status, for_ms=2 * watchdog_ms, State="FAULT")
    except AssertionError as exc:
        return Outcome(False, "FAULT after a restart within the watchdog", None, None, "", str(exc))
    rig.stop_brain()                                   # slow restart: gone for twice the watchdog
    rig.hil.expect(rig.status, within_ms=watchdog_ms + rig.report_ms, State="FAULT", Fault_Watchdog="ACTIVE")
    rig.hil.wait_ms(watchdog_ms)
    t0 = rig.hil.now_ms()                              # the new Brain: feed and START
    rig.start_brain(send_start=False)
    rig.hil.send("Nmt", Command="START", NodeId="ALL")
    try:
        rig.hil.expect_none(rig.status, for_ms=rig.status_cycle_ms + rig.report_ms, State="OPERATIONAL")
    except AssertionError as exc:
        return Outcome(False, "START left FAULT", None, None, "", str(exc))
    still = rig.hil.last(rig.status)
    t_clear = rig.hil.now_ms()
    for prefix in rig.prefixes:                        # CLEAR_FAULT: an SDO write to 2100h, per node
        rig.hil.clear_fault(prefix, within_ms=rig.status_cycle_ms)
    rig.hil.expect(rig.status, within_ms=rig.hil.now_ms() - t_clear + rig.report_ms, since_ms=t_clear,
                   State="PRE_OPERATIONAL")
    t_start = rig.hil.now_ms()
    rig.hil.send("Nmt", Command="START", NodeId="ALL")
    outcome, rec = expect_reaction(rig, rig.status, t_start, rig.report_ms,
                                   f"START {rig.report_bound()}", State="OPERATIONAL")
    if rec is not None:
        outcome.after_ms = rec.t_ms - t0
        outcome.reaction += (f" (after CLEAR_FAULT by SDO to each of {len(rig.statuses)} nodes, then START; "
                             f"START alone left it {still['State']})")
        outcome.bound_ms = t_start - t0 + rig.report_ms
        outcome.bound = (f"START alone: still FAULT for a Status cycle ({rig.status_cycle_ms:g} ms) "
                         f"{rig.report_bound()}; then each node's CLEAR_FAULT answered, then START "
                         f"{rig.report_bound()}")
    return _with(outcome, True, f"a {watchdog_ms / 2:g} ms gap (half the watchdog): no FAULT")


def bus_off(rig: Rig) -> Outcome:
    """Every frame the target's CAN controller sends is corrupted until it goes bus-off; then the
    wire is clean and it must recover (128 x 11 recessive bits) and tell the Brain."""
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    node = rig.target.node
    seen = {}
    rule = rig.hil.fault("corrupt", node=node.name)

    def tap(kind, frame, t_ns, sender):
        if sender != node.name:
            return
        if kind == "error" and node.counters.bus_off and "off" not in seen:
            seen["off"] = t_ns
            rule.end_ns = t_ns                          # the wire is clean again
        elif kind == "frame" and "off" in seen and "back" not in seen:
            seen["back"] = t_ns
    rig.world.bus.taps.append(tap)
    t0 = rig.hil.now_ms()
    recovery_ms = 128 * 11 * rig.world.bus.bit_ns / NS_PER_MS
    entry_ms = ERRORS_TO_BUS_OFF * 2 * rig.frame_ms
    worst_recovery_ms = 128 * rig.frame_ms             # each frame ends in >= 11 recessive bits
    drain_ms = node.queue_size * rig.frame_ms          # its FIFO sends what waited first
    bound_ms = entry_ms + worst_recovery_ms + rig.status_cycle_ms + drain_ms + rig.report_ms
    bound = (f"bus-off within {ERRORS_TO_BUS_OFF} errors ({entry_ms:.2f} ms), recovery within 128 frames "
             f"({worst_recovery_ms:.2f} ms; >= {recovery_ms:.3f} ms idle), the next Status cycle "
             f"({rig.status_cycle_ms:g} ms) after its queue ({node.queue_size} frames, {drain_ms:.2f} ms) "
             f"{rig.report_bound()}")
    outcome, rec = expect_reaction(rig, rig.status, t0, bound_ms, bound, State="OPERATIONAL", Event_BusOff=1)
    rig.world.bus.taps.remove(tap)
    if "off" not in seen or "back" not in seen:
        return _with(outcome, False, "never went bus-off" if "off" not in seen else "never recovered")
    off_ms, back_ms = (seen[k] / NS_PER_MS - t0 for k in ("off", "back"))
    ok = back_ms - off_ms >= recovery_ms
    counters, _ = expect_reaction(rig, f"{rig.prefix}_Counters", t0, bound_ms + rig.cycle_ms(f"{rig.prefix}_Counters"),
                          "", BusOffEvents=1)
    return _with(outcome, ok and counters.passed,
                 f"bus-off at {off_ms:.3f} ms, sent again at {back_ms:.3f} ms "
                 f"({back_ms - off_ms:.3f} ms >= {recovery_ms:.3f} ms); "
                 + (f"Counters BusOffEvents=1 at {counters.after_ms:.3f} ms" if counters.passed
                    else "no Counters with BusOffEvents=1"))


def corrupted_frames(rig: Rig) -> Outcome:
    """Every frame on the wire corrupted with probability 1e-3 (CRC error -> error frame ->
    retransmission) for a few seconds: the error counters move, nothing faults, no corrupted frame
    reaches a receiver."""
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    stats = rig.world.bus.stats
    errors_before = stats.error_frames
    nodes = [u.node for u in rig.robot.mcus]
    peak = {"tec": 0, "rec": 0, "first_ms": None}
    t0 = rig.hil.now_ms()

    def tap(kind, frame, t_ns, sender):
        if kind == "error":
            peak["first_ms"] = peak["first_ms"] if peak["first_ms"] is not None else t_ns / NS_PER_MS - t0
            peak["tec"] = max(peak["tec"], *(n.counters.tec for n in nodes))
            peak["rec"] = max(peak["rec"], *(n.counters.rec for n in nodes))
    rig.world.bus.taps.append(tap)
    rig.hil.fault("corrupt", probability=CORRUPTION_PROBABILITY)
    frames = rig.hil.collect(rig.status, CORRUPTION_RUN_MS)
    rig.world.bus.taps.remove(tap)
    history = [r for r in rig.hil.history if r.t_ms >= t0]
    statuses = [r for r in history if r.name in rig.statuses]
    states = {str(r["State"]) for r in statuses}
    malformed = [r for r in statuses if str(r["Event_MalformedFrame"]) != "CLEAR"]
    undecodable = [r for r in history if r.message is not None and r.signals is None]
    counters = [r for r in history if r.name.endswith("_Counters")]
    errors = stats.error_frames - errors_before
    ok = (errors > 0 and peak["tec"] > 0 and states == {"OPERATIONAL"} and not malformed and not undecodable
          and counters and all(r["MalformedFrames"] == 0 for r in counters) and frames)
    seen_tec = max((r["CanTec"] for r in statuses), default=0)
    return Outcome(bool(ok), "error frames on the wire; every Status OPERATIONAL", peak["first_ms"], None,
                   f"{CORRUPTION_RUN_MS:g} ms at p = {CORRUPTION_PROBABILITY:g} per frame: no deadline, a property",
                   f"{errors} error frames in {len(history)} frames received; MCU TEC up to {peak['tec']}, REC up to "
                   f"{peak['rec']} (Status CanTec up to {seen_tec}); {len(statuses)} Status all "
                   f"{'/'.join(sorted(states))}; MalformedFrames 0 in {len(counters)} Counters; "
                   f"{len(undecodable)} undecodable frames")


def babbling_node(rig: Rig) -> Outcome:
    """A node sends a frame of the highest-priority identifier the DBC leaves free, back to back:
    the Brain's feed (lower priority) never wins arbitration, the watchdog brakes the MCUs, and
    they can tell the Brain only once the babbler stops."""
    from hil.bus import Frame
    sync_id = rig.hil.message("Sync").frame_id
    used = {m.frame_id for m in rig.db.messages}
    free = [i for i in range(sync_id) if i not in used]     # outranks the Brain's feed
    babble_id = free[0] if free else None
    if babble_id is None:
        return Outcome(False, "no free identifier above the Sync's priority", None, None, "")
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    watchdog_ms = rig.target.firmware.watchdog_ms
    babble_ms = 3 * watchdog_ms
    babbler = rig.world.bus.attach("babbler")
    quiet = logging.getLogger("hil.pycan")     # the Brain's stopped senders: counted below instead
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    t0 = rig.hil.now_ms()
    rig.world.bus.start_babbling(babbler, Frame(babble_id, bytes(8)),
                                 until_ns=round((t0 + babble_ms) * NS_PER_MS))
    drain_ms = rig.target.node.queue_size * rig.frame_ms
    bound_ms = babble_ms + rig.status_cycle_ms + drain_ms + rig.report_ms
    outcome, _ = expect_reaction(rig, rig.status, t0, bound_ms,
                         f"the babbler's {babble_ms:g} ms + a Status cycle ({rig.status_cycle_ms:g} ms) after the "
                         f"MCU's queue ({rig.target.node.queue_size} frames, {drain_ms:.2f} ms) {rig.report_bound()}",
                         lower_ms=babble_ms, State="FAULT", Fault_Watchdog="ACTIVE")
    quiet.setLevel(level)
    stopped = sum(1 for feed in rig.feeds.values() if feed.task_error is not None)
    fault_ms = {n: t / NS_PER_MS - t0 for n, t in rig.fault_times_ns.items()}
    target_ms = fault_ms.get(rig.target.name)
    ok = target_ms is not None and watchdog_ms - rig.cycle_ms("Sync") <= target_ms <= watchdog_ms + rig.control_ms
    return _with(outcome, ok and rig.braked(),
                 f"identifier 0x{babble_id:03X} for {babble_ms:g} ms; the firmware braked at "
                 + (f"{target_ms:.3f} ms (watchdog {watchdog_ms:g} ms + one control period)" if target_ms is not None
                    else "no time: it never faulted")
                 + f"; {stopped} of the Brain's {len(rig.feeds)} periodic senders stopped on its full transmit "
                   "queue (as python-can's do)")


def stalled_motor(rig: Rig) -> Outcome:
    """95 % duty into a blocked joint: more than the current limit, the cycle-by-cycle derate,
    then the overcurrent fault (a leaky bucket of overcurrent_fault_ms periods)."""
    rig.start_brain()
    oc_ms = rig.target.firmware.config.overcurrent_fault_ms
    t0 = rig.hil.now_ms()
    rig.drive_duty(0, 95.0)
    outcome, _ = expect_reaction(rig, rig.status, t0, 2 * oc_ms + rig.report_ms,
                           f"the overcurrent bucket fills in overcurrent_fault_ms {oc_ms} .. 2 x {oc_ms} ms "
                           f"(+2 per period over the limit, +1 per derated one) {rig.report_bound()}",
                           lower_ms=oc_ms, State="FAULT", Fault_Overcurrent="ACTIVE", Warn_Derating=1)
    braked = rig.braked(target_only=True)
    return _with(outcome, braked, f"channel 0 at 95 % duty, joint blocked; {rig.target.name} braked: {braked}")


def _pot_fault(rig: Rig, counts, fault: str, filter_ms: int) -> Outcome:
    t0 = rig.hil.now_ms()
    rig.robot.inject_pot_counts(rig.target.name, 0, counts)
    outcome, _ = expect_reaction(rig, rig.status, t0, filter_ms + rig.report_ms,
                   f"its filter ({filter_ms} ms = {filter_ms / rig.control_ms:g} control periods) {rig.report_bound()}; "
                   f"not before the filter - 2 control periods",
                   lower_ms=filter_ms - 2 * rig.control_ms, State="FAULT", FaultedChannels=1, **{fault: "ACTIVE"})
    braked = rig.braked(target_only=True)
    return _with(outcome, braked, f"{rig.target.name} braked: {braked}")


def pot_wire_broken(rig: Rig) -> Outcome:
    """The wiper wire of channel 0 breaks: its input pulled to ground, the ADC reads 0 (the rail)."""
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    return _pot_fault(rig, 0, "Fault_PotRail", rig.target.firmware.config.pot_rail_ms)


def pot_stuck(rig: Rig) -> Outcome:
    """Channel 0's reading freezes at its present code while the Brain drives it at 65 % duty
    (above the stuck check's 60 %, below the duty that stalls it over the current limit)."""
    from mcu_emulator.core import POT_COUNTS
    rig.start_brain()
    rig.drive_duty(0, 65.0)
    rig.hil.wait_ms(10.0)
    row = rig.robot.mcus.index(rig.target)
    frozen = int(rig.target.firmware.arrays.I[POT_COUNTS, row, 0])
    outcome = _pot_fault(rig, frozen, "Fault_PotStuck", rig.target.firmware.config.pot_stuck_ms)
    return _with(outcome, True, f"reading frozen at {frozen} counts")


def supply_sag(rig: Rig) -> Outcome:
    """The PDUs' supply sags to 1 V below the LMD18200's undervoltage lockout (TI SNVS091,
    Electrical Characteristics: outputs off below 9 V min / 11 V max) while channel 0 draws
    current: the bridge turns its outputs off; the firmware has no supply input, so the motor
    current in JointState falls to 0 and its Status reports no fault."""
    rig.start_brain()
    rig.drive_duty(0, 30.0)
    rig.hil.wait_ms(20.0)
    bridge = rig.robot.bank.params[rig.target.bank_slots[0]].bridge
    sag_v = bridge.undervoltage_lockout_v - 1.0
    message, current = rig.joint_signal(0, "Current")
    before = rig.hil.signal(message, current)
    t0 = rig.hil.now_ms()
    rig.robot.set_supply_v(rig.target.name, sag_v)
    lsb = rig.hil.message(message).get_signal_by_name(current).scale
    outcome, rec = expect_reaction(rig, message, t0, rig.control_ms + rig.cycle_ms(message) + rig.report_ms,
                           f"the next control period + a {message} cycle ({rig.cycle_ms(message):g} ms) "
                           f"{rig.report_bound()}", **{current: _named(lambda a: abs(a) < lsb, f"0 A (under {lsb:g} A)")})
    status = rig.hil.expect(rig.status, within_ms=rig.status_cycle_ms + rig.report_ms, since_ms=t0)
    faults = [s for s in status.signals if s.startswith("Fault_") and str(status[s]) != "CLEAR"]
    lockout = bool(rig.robot.bank_state.undervoltage_lockout[rig.target.bank_slots[0]])
    rig.robot.set_supply_v(rig.target.name, None)
    back = rig.hil.expect(message, within_ms=rig.control_ms + rig.cycle_ms(message) + rig.report_ms,
                          **{current: lambda a: abs(a) > 0.5 * abs(before)})
    return _with(outcome, lockout and str(status["State"]) == "OPERATIONAL" and not faults,
                 f"{before:.2f} A before, supply {sag_v:g} V: bridge locked out {lockout}; {rig.status} "
                 f"{status['State']}, fault flags {faults or 'none'} (the firmware cannot see its supply); "
                 f"supply back ({rig.target.spec.supply_v:g} V): {back[current]:.2f} A at {back.after_ms:.3f} ms")


def foot_load_cell_saturated(rig: Rig) -> Outcome:
    """Twice its rated capacity on the foot's front-left load cell: its ADC clips, the Corners
    frame shows the clip force (not the load) and nothing is flagged (the firmware has no
    saturation check)."""
    cells = rig.target.foot_cells.params
    clip_n = (cells.chain.adc_full_scale_counts - cells.offset_counts) / cells.counts_per_newton
    corners = next(m for m in rig.db.messages if m.name.endswith("_Corners") and rig.target.name in m.senders)
    corner = corners.signals[0]
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    before = rig.hil.signal(corners.name, corner.name)
    t0 = rig.hil.now_ms()
    rig.robot.overload_corner(rig.target.name, 0, 2 * cells.rated_capacity_n)
    outcome, rec = expect_reaction(rig, corners.name, t0, rig.control_ms + rig.cycle_ms(corners.name) + rig.report_ms,
                           f"the next control period + a {corners.name} cycle ({rig.cycle_ms(corners.name):g} ms) "
                           f"{rig.report_bound()}",
                           **{corner.name: _named(lambda f: abs(f - clip_n) <= corner.scale + 1.0 / cells.counts_per_newton,
                                                  f"{clip_n:.2f} N (the clip)")})
    status = rig.hil.expect(rig.status, within_ms=rig.status_cycle_ms + rig.report_ms, since_ms=t0)
    return _with(outcome, str(status["State"]) == "OPERATIONAL",
                 f"{corner.name} {before:.2f} N before, {2 * cells.rated_capacity_n:g} N more applied, "
                 + (f"{rec[corner.name]:.2f} N reported (clip {clip_n:.2f} N); " if rec is not None else "")
                 + f"{rig.status} {status['State']}, no flag for it")


def config_out_of_range(rig: Rig) -> Outcome:
    """An SDO write of POSITION_KP above its maximum while OPERATIONAL: aborted with CiA 301's
    06090030h (value out of range), the value in effect unchanged, Event_ConfigRejected in the
    next Status."""
    from dbc.objects import PARAMETER_BY_NAME
    param = PARAMETER_BY_NAME["POSITION_KP"]
    rig.start_brain()
    present = rig.hil.read_config(rig.prefix, param.name)
    t0 = rig.hil.now_ms()
    bound_ms = rig.control_ms + rig.report_ms
    try:
        reply = rig.hil.configure(rig.prefix, param.name, param.maximum * 10, within_ms=bound_ms)
    except AssertionError as exc:
        return Outcome(False, "no SdoResponse", None, bound_ms, "", str(exc))
    abort = str(reply["AbortCode"]) if str(reply["Scs"]) == "ABORT" else None
    ok = abort == "VALUE_OUT_OF_RANGE"
    status, _ = expect_reaction(rig, rig.status, t0, rig.status_cycle_ms + rig.report_ms, "", Event_ConfigRejected=1)
    after = rig.hil.read_config(rig.prefix, param.name)
    codes = rig.hil.message(f"{rig.prefix}_SdoResponse").get_signal_by_name("AbortCode").choices
    code = next((k for k, v in codes.items() if str(v) == abort), None)
    return Outcome(ok and status.passed and after == present,
                   f"{rig.prefix}_SdoResponse ABORT {abort}" + (f" ({code:08X}h)" if code is not None else ""),
                   reply.t_ms - t0, bound_ms, f"handled on receipt, sent at the next control tick {rig.report_bound()}",
                   f"{param.name} {param.maximum * 10:g} (max {param.maximum:g}); "
                   f"in effect {present:g} before, {after:g} after; "
                   + (f"Event_ConfigRejected in {rig.status} at {status.after_ms:.3f} ms" if status.passed
                      else "no Event_ConfigRejected"))


def estop(rig: Rig) -> Outcome:
    rig.start_brain()
    rig.hil.wait_ms(20.0)
    t0 = rig.hil.now_ms()
    rig.hil.send("EStop", Engage="STOP")
    outcome, _ = expect_reaction(rig, rig.status, t0, rig.report_ms, f"handled on receipt {rig.report_bound()}",
                         State="FAULT", Fault_EStop="ACTIVE")
    outcome = _all_statuses(rig, outcome, t0, State="FAULT", Fault_EStop="ACTIVE")
    return _with(outcome, rig.braked(), "every channel braked" if rig.braked() else "NOT braked")


@dataclass(frozen=True)
class Scenario:
    name: str                       # what --only takes
    title: str
    expected: str                   # the safe reaction expected
    run: Callable[[Rig], Outcome]
    needs_foot: bool = False        # acts on an MCU that reads a foot (not applicable without one)


SCENARIOS: tuple[Scenario, ...] = (
    Scenario("brain_silent", "Brain silent",
             "watchdog: every MCU FAULT (Fault_Watchdog), braked, within watchdog_ms", brain_silent),
    Scenario("brain_restart", "Brain restarted mid-run",
             "back within the watchdog: runs on; later: FAULT, START refused, CLEAR_FAULT + START re-enables",
             brain_restart),
    Scenario("bus_off", "MCU bus-off and recovery",
             "bus-off, recovery after 128 x 11 recessive bits, Status Event_BusOff, still OPERATIONAL", bus_off),
    Scenario("corrupted_frames", "Corrupted frames at 1e-3",
             "error frames and retransmission, TEC/REC rise, no fault, no corrupt frame accepted", corrupted_frames),
    Scenario("babbling_node", "Babbling high-priority node",
             "Brain starved: watchdog FAULT and brake; reported once the babbler stops", babbling_node),
    Scenario("stalled_motor", "Stalled motor",
             "overcurrent derate (Warn_Derating), then FAULT Fault_Overcurrent, braked", stalled_motor),
    Scenario("pot_wire_broken", "Broken pot wire",
             "FAULT Fault_PotRail on that channel within pot_rail_ms", pot_wire_broken),
    Scenario("pot_stuck", "Stuck pot",
             "FAULT Fault_PotStuck on that channel within pot_stuck_ms while driven hard", pot_stuck),
    Scenario("supply_sag", "Supply below the LMD18200 UVLO",
             "bridge outputs off (current 0 in JointState); firmware reports no fault; current back with supply",
             supply_sag),
    Scenario("foot_load_cell_saturated", "Saturated foot load cell",
             "Corners shows the cell's clip force, no fault and no flag", foot_load_cell_saturated,
             needs_foot=True),
    Scenario("config_out_of_range", "Configuration write out of range",
             "SDO abort 06090030h (value out of range), value unchanged, Event_ConfigRejected", config_out_of_range),
    Scenario("estop", "E-stop",
             "every MCU FAULT (Fault_EStop) and braked within the next control period", estop),
)
SCENARIO_NAMES: tuple[str, ...] = tuple(s.name for s in SCENARIOS)


def scenario(name: str) -> Scenario:
    """The scenario called ``name``; ValueError naming the known ones."""
    for s in SCENARIOS:
        if s.name == name:
            return s
    raise ValueError(f"no scenario {name!r} (scenarios: {', '.join(SCENARIO_NAMES)})")


def run_scenario(item: Scenario, robot="posture_leg", seed: int = 0) -> Result:
    """Run one scenario on a fresh robot (a bundled name, a TOML path or a RobotSpec)."""
    from hil.robot import load_robot_spec
    spec = load_robot_spec(robot)
    result = Result(item.name, item.title, spec.name, item.expected)
    if item.needs_foot and not any(m.foot is not None for m in spec.mcus):
        result.skipped = f"no MCU of {spec.name} reads a foot"
    if result.skipped is not None:
        return result
    rig = Rig(spec, seed=seed, with_foot=item.needs_foot)
    try:
        result.outcome = item.run(rig)
    except AssertionError as exc:     # a step before the measurement did not happen as it must
        result.outcome = Outcome(False, "setup step failed", None, None, "", " ".join(str(exc).split()))
    finally:
        rig.close()
    return result


def run_campaign(robot="posture_leg", only: list[str] | None = None, seed: int = 0,
                 progress: Callable[[Result], None] | None = None) -> list[Result]:
    items = [scenario(n) for n in only] if only else list(SCENARIOS)
    results = []
    for item in items:
        results.append(run_scenario(item, robot, seed))
        if progress is not None:
            progress(results[-1])
    return results


def format_table(results: list[Result]) -> str:
    """The results as a Markdown table (one row per scenario)."""
    rows = ["| scenario | expected safe reaction | measured reaction | after ms | bound ms | result |",
            "|---|---|---|---|---|---|"]
    for r in results:
        if r.skipped is not None:
            rows.append(f"| {r.scenario} | {r.expected} | not applicable: {r.skipped} | | | n/a |")
            continue
        o = r.outcome
        after = "" if o.after_ms is None else f"{o.after_ms:.3f}"
        bound = "" if o.bound_ms is None else f"{o.bound_ms:.3f}"
        rows.append(f"| {r.scenario} | {r.expected} | {o.reaction} | {after} | {bound} | {r.verdict} |")
    return "\n".join(rows)
