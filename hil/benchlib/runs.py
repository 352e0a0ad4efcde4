"""The bench procedures on an open bus: step, sweep, sniff, status. Each returns a plain dict.

All of them run on ``BenchLoop`` (send what is due every period, receive in between), so the same
code drives the in-process robot in simulated time and a real bus by the wall clock. Angles in
degrees, times in seconds on the message timestamps' axis.

Reset (``run_reset``; step and sweep with ``reset=True`` begin with it): NMT RESET_NODE to every
node — the emulated robot's stand puts the plant back in its initial posture (``hil.robot.stand``)
and every MCU reboots — then listen until each MCU heard says PRE_OPERATIONAL.

Step and sweep (POSITION mode on the joint's pair):
1. wait for the pair's JointState and take the present angles of both joints as the hold point;
2. (``clear_fault``: the SDO write CLEAR_FAULT, 2100h = 1) Nmt START to the joint's MCU, then Sync + Setpoint(POSITION,
   hold point) every period until its Status says OPERATIONAL (it is sent at once on a change);
3. optional gain writes (SDO downloads of 2000h+k to both channels of the pair, each acknowledged);
4. ``pre_s`` of holding, then the excitation on the joint while the pair's other joint holds;
5. Setpoint OFF and Nmt ENTER_PRE_OPERATIONAL, so the MCU's watchdog does not trip afterwards.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from dbc import objects

from hil.benchlib import metrics
from hil.benchlib.loop import BenchLoop, NS_PER_S
from hil.benchlib.protocol import (
    MODE_OFF, MODE_POSITION, NMT_ALL_NODES, NMT_ENTER_PRE_OPERATIONAL, NMT_RESET_NODE,
    NMT_START,
    STATE_NAMES, Joint, StatusMessages, SyncCounter, clear_fault_frame, decode_sdo_response,
    parameter_write_frame,
    decode_joint_state, decode_signals, nmt_frame, node_ids, setpoint_frame, summarize_status,
)

MAX_AMPLITUDE_DEG = 90.0
DRAIN_S = 0.02       # listen this long after the last frames so they reach the wire (and a socketcand server)
GAIN_PARAMETERS = {"kp": "POSITION_KP", "ki": "POSITION_KI", "kd": "POSITION_KD"}


class BenchError(ValueError):
    """The robot did not do what the bench needs (no traffic, a fault, a refused config)."""


@dataclass
class Trace:
    """Time-stamped samples of the pair (message timestamps, s)."""
    t_s: list[float] = field(default_factory=list)
    positions_deg: dict[str, list[float]] = field(default_factory=dict)

    def add(self, t: float, state: dict) -> None:
        self.t_s.append(t)
        for sig, v in state.items():
            self.positions_deg.setdefault(sig, []).append(v["position_deg"])


def _decode_raw(db, frame_id: int, data) -> dict | None:
    """Raw signal values of a known frame, or None if it does not decode (a malformed frame)."""
    try:
        return db.get_message_by_frame_id(frame_id).decode(bytes(data), decode_choices=False)
    except Exception:   # cantools raises several types for a short or bad frame
        return None


class PairSession:
    """Talks POSITION mode to one joint pair through a ``BenchLoop``."""

    def __init__(self, loop: BenchLoop, db, joint: Joint, start_timeout_s: float = 1.0):
        self.loop, self.db, self.joint = loop, db, joint
        self.start_timeout_s = start_timeout_s
        self._sync = SyncCounter(db)
        self._js_id = db.get_message_by_name(joint.joint_state_message).frame_id
        self._status_id = db.get_message_by_name(joint.status_message).frame_id
        self._sdo_resp_id = db.get_message_by_name(joint.sdo_response_message).frame_id
        self.latest: dict | None = None
        self.latest_t: float | None = None
        self.state: str | None = None
        self.last_status: dict | None = None
        self.recording: Trace | None = None
        self.sdo_replies: list[dict] = []
        self.flags_seen: set[str] = set()   # Status faults/warnings/events seen while recording
        self.setpoints: dict[str, float] = {}
        self.pending: list = []     # one-shot frames to send with the next tick

    # -- receive
    def on_message(self, msg) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        fid = msg.arbitration_id
        if fid == self._js_id:
            try:
                state = decode_joint_state(self.db, self.joint, bytes(msg.data))
            except Exception:   # a short/garbled JointState is skipped (cantools raises several types)
                return
            self.latest, self.latest_t = state, msg.timestamp
            if self.recording is not None:
                self.recording.add(msg.timestamp, state)
        elif fid == self._status_id:
            raw = _decode_raw(self.db, fid, msg.data)
            if raw is not None:
                self.last_status = summarize_status(raw)
                self.state = self.last_status["state"]
                for key in ("faults", "warnings", "events"):
                    self.flags_seen.update(f"{key[:-1].capitalize()}_{f}" for f in self.last_status[key])
                if self.state != "OPERATIONAL" and self.recording is not None:
                    self.flags_seen.add(f"State_{self.state}")
        elif fid == self._sdo_resp_id and len(msg.data) == 8:
            self.sdo_replies.append(decode_sdo_response(self.db, self.joint.prefix, bytes(msg.data)))

    # -- transmit
    def tick(self, t_ns: int) -> list:
        frames, self.pending = self.pending, []
        frames.append(self._sync.next_frame())
        if self.setpoints:
            frames.append(setpoint_frame(self.db, self.joint, MODE_POSITION, self.setpoints))
        return frames

    def run(self, duration_s: float, until=None, tick=None) -> None:
        self.loop.run(duration_s, tick or self.tick, self.on_message, until)

    # -- the procedure's phases
    def wait_joint_state(self, frames: int = 5) -> dict:
        """The pair's present angles: median of the last three of the first ``frames`` JointStates
        (the first frame after power-on may predate the first pot sample)."""
        seen: list[dict] = []

        def collect(msg):
            self.on_message(msg)
            if msg.arbitration_id == self._js_id and self.latest is not None:
                seen.append(self.latest)

        self.loop.run(self.start_timeout_s, None, collect, lambda: len(seen) >= frames)
        if not seen:
            raise BenchError(f"no {self.joint.joint_state_message} from {self.joint.node} within "
                             f"{self.start_timeout_s:g} s: is the robot on the bus?")
        last = seen[-3:]
        return {sig: sorted(s[sig]["position_deg"] for s in last)[len(last) // 2] for sig in self.joint.pair_signals}

    def start(self, hold_deg: dict[str, float], clear_fault: bool = False) -> None:
        node = self.joint.node_id
        if clear_fault:
            self.pending.append(clear_fault_frame(self.db, self.joint.prefix))   # SDO 2100h
        self.pending.append(nmt_frame(self.db, NMT_START, node))
        self.setpoints = dict(hold_deg)
        self.state = None
        self.run(self.start_timeout_s, until=lambda: self.state in ("OPERATIONAL", "FAULT"))
        if self.state != "OPERATIONAL":
            status = self.last_status or {}
            if self.state == "FAULT":
                faults = ", ".join(status.get("faults") or []) or "no fault flag"
                raise BenchError(f"{self.joint.node} is in FAULT ({faults}); rerun with --clear-fault")
            raise BenchError(f"{self.joint.node} did not report OPERATIONAL within {self.start_timeout_s:g} s "
                             f"after START (last state {self.state or 'unknown'})")

    def write_gains(self, gains: dict[str, float]) -> list[dict]:
        written = []
        for key, value in gains.items():
            parameter = GAIN_PARAMETERS[key]
            for channel in self.joint.channels:
                frame = parameter_write_frame(self.db, self.joint.prefix, parameter, channel, value)
                target = (objects.PARAMETER_BY_NAME[parameter].index, channel + 1)
                self.pending.append(frame)
                self.sdo_replies = []
                # one SDO transfer at a time per node (CiA 301 7.2.4.1): the reply names its object
                matches = lambda: [r for r in self.sdo_replies if (r["index"], r["subindex"]) == target]  # noqa: E731
                self.run(self.start_timeout_s, until=lambda: bool(matches()))
                reply = next(iter(matches()), None)
                if reply is None:
                    raise BenchError(f"no {self.joint.sdo_response_message} to the {parameter} write "
                                     f"on channel {channel} within {self.start_timeout_s:g} s")
                if reply["kind"] != "DOWNLOAD":
                    raise BenchError(f"{self.joint.node} refused {parameter}={value:g} on channel {channel}: "
                                     f"{reply.get('abort', reply['kind'])}")
                # acknowledged: the value in effect is the REAL32 that was written
                written.append({"channel": channel, "parameter": parameter,
                                "value": objects.real32_value(objects.real32_bits(float(value)))})
        return written

    def stop(self) -> None:
        """Setpoint OFF and ENTER_PRE_OPERATIONAL (recording ends first)."""
        self.recording = None
        self.setpoints = {}
        frames = [setpoint_frame(self.db, self.joint, MODE_OFF),
                  nmt_frame(self.db, NMT_ENTER_PRE_OPERATIONAL, self.joint.node_id)]
        self.loop.send(frames)
        self.loop.run(DRAIN_S, None, self.on_message)   # let them reach the wire before the bus closes


def _check_amplitude(joint: Joint, hold_deg: float, amplitude_deg: float) -> None:
    if not (math.isfinite(amplitude_deg) and amplitude_deg != 0 and abs(amplitude_deg) <= MAX_AMPLITUDE_DEG):
        raise ValueError(f"--amplitude-deg: must be non-zero and within +/-{MAX_AMPLITUDE_DEG:g}, got {amplitude_deg:g}")
    lo, hi = joint.position_min_deg, joint.position_max_deg
    for target in (hold_deg + amplitude_deg, hold_deg - abs(amplitude_deg)):
        if not lo <= target <= hi:
            raise ValueError(f"--amplitude-deg: {joint.name} at {hold_deg:.2f} deg + {amplitude_deg:g} deg "
                             f"leaves the setpoint range [{lo:g}, {hi:g}]")


def _prepare(session: PairSession, amplitude_deg: float, clear_fault: bool, gains: dict | None):
    hold = session.wait_joint_state()
    _check_amplitude(session.joint, hold[session.joint.signal], amplitude_deg)
    session.start(hold, clear_fault)
    written = session.write_gains(gains) if gains else []
    return hold, written


def run_step(loop: BenchLoop, db, joint: Joint, amplitude_deg: float, *, pre_s: float = 0.1,
             hold_s: float = 0.4, clear_fault: bool = False, gains: dict | None = None,
             start_timeout_s: float = 1.0, smooth_s: float = 0.005, reset: bool = False) -> dict:
    """A POSITION step of ``amplitude_deg`` on ``joint`` from its present angle; metrics + trace.
    ``reset``: begin with ``run_reset`` (the robot back on its stand, its MCUs rebooted)."""
    reset_result = run_reset(loop, db, start_timeout_s) if reset else None
    session = PairSession(loop, db, joint, start_timeout_s)
    hold, written = _prepare(session, amplitude_deg, clear_fault, gains)
    sig = joint.signal
    session.recording = Trace()
    session.run(pre_s)
    before = session.recording
    target = hold[sig] + amplitude_deg
    step_ts: list[float] = []

    def tick(t_ns: int) -> list:
        if not step_ts:
            step_ts.append(loop.clock_to_timestamp_s(t_ns))     # converted now, with the offset of now
            session.setpoints = {**hold, sig: target}
        return session.tick(t_ns)

    session.recording = Trace()
    session.flags_seen = set()
    session.run(hold_s, tick=tick)
    after = session.recording
    flags = sorted(session.flags_seen)
    session.stop()
    t_step = step_ts[0]
    # The value before the step: mean of the joint over the last 20 ms of the pre-step hold.
    pre_t, pre_y = before.t_s, before.positions_deg.get(sig, [])
    recent = [y for t, y in zip(pre_t, pre_y) if t >= t_step - 0.02] or pre_y[-1:] or [hold[sig]]
    initial = sum(recent) / len(recent)
    t_rel = [t - t_step for t in after.t_s]
    y = after.positions_deg.get(sig, [])
    if len(y) < 2:
        raise BenchError(f"only {len(y)} {joint.joint_state_message} frames during the step")
    m = metrics.step_metrics(t_rel, y, initial_deg=initial, setpoint_deg=target, smooth_s=smooth_s)
    others = {s: v for s, v in after.positions_deg.items() if s != sig}
    resolution = float(db.get_message_by_name(joint.joint_state_message).get_signal_by_name(f"{sig}_Position").scale)
    band_deg = 0.02 * abs(m.final_deg - m.initial_deg)
    return {
        "joint": joint.name, "node": joint.node, "amplitude_deg": amplitude_deg,
        "period_s": loop.period_ns / NS_PER_S, "step_time_s": t_step, "hold_deg": hold,
        **m.as_dict(),
        "other_joints_max_deviation_deg": {s: max(abs(v - hold[s]) for v in vals) for s, vals in others.items()},
        "samples": len(y), "config_writes": written, "settling_smoothing_s": smooth_s, "reset": reset_result,
        "status_flags_seen": flags, "band_deg": band_deg, "position_resolution_deg": resolution,
        "trace": {"t_s": [round(t, 9) for t in t_rel], "position_deg": y,
                  "pre_t_s": [round(t - t_step, 9) for t in pre_t], "pre_position_deg": pre_y},
        "loop": {"sent": loop.sent, "received": loop.received, "late_ticks": loop.late_ticks,
                 "send_errors": loop.send_errors},
    }


def sweep_plan(frequencies_hz, settle_cycles: float, measure_cycles: float, min_measure_s: float) -> list[dict]:
    """Per frequency: settle and measure windows (s), whole cycles, at least ``min_measure_s``."""
    plan = []
    for f in frequencies_hz:
        n = max(measure_cycles, math.ceil(min_measure_s * f))
        plan.append({"frequency_hz": f, "settle_s": settle_cycles / f, "measure_s": n / f})
    return plan


def run_sweep(loop: BenchLoop, db, joint: Joint, frequencies_hz, amplitude_deg: float, *,
              settle_cycles: float = 1.0, measure_cycles: float = 3.0, min_measure_s: float = 0.1,
              pre_s: float = 0.05, clear_fault: bool = False, gains: dict | None = None,
              start_timeout_s: float = 1.0, progress=None, reset: bool = False) -> dict:
    """Stepped sines about the present angle: gain and phase of the joint against its setpoint.
    ``reset``: begin with ``run_reset`` (the robot back on its stand, its MCUs rebooted)."""
    reset_result = run_reset(loop, db, start_timeout_s) if reset else None
    session = PairSession(loop, db, joint, start_timeout_s)
    hold, written = _prepare(session, amplitude_deg, clear_fault, gains)
    sig = joint.signal
    session.run(pre_s)
    points = []
    aborted = None
    stopped = None     # {"frequency_hz", "node", "faults"} when an MCU FAULT ended the sweep
    scale = 0.01   # Setpoint Position signal: 0.01 deg per count (robot.dbc)
    for item in sweep_plan(frequencies_hz, settle_cycles, measure_cycles, min_measure_s):
        f = item["frequency_hz"]
        w = 2.0 * math.pi * f
        t0: list[int] = []
        ref_t, ref_v = [], []
        measure_from_ns = [None]

        def tick(t_ns: int) -> list:
            if not t0:
                t0.append(t_ns)
                measure_from_ns[0] = t_ns + round(item["settle_s"] * NS_PER_S)
            value = hold[sig] + amplitude_deg * math.sin(w * (t_ns - t0[0]) / NS_PER_S)
            value = round(value / scale) * scale          # what the frame carries
            session.setpoints = {**hold, sig: value}
            if t_ns >= measure_from_ns[0]:
                ref_t.append(loop.clock_to_timestamp_s(t_ns))
                ref_v.append(value)
            return session.tick(t_ns)

        session.recording = Trace()
        session.flags_seen = set()
        session.run(item["settle_s"] + item["measure_s"], tick=tick, until=lambda: session.state == "FAULT")
        trace = session.recording
        if session.state == "FAULT":
            fault_names = list((session.last_status or {}).get("faults") or [])
            faults = ", ".join(fault_names) or "no fault flag"
            aborted = f"{joint.node} went to FAULT ({faults}) at {f:g} Hz; the sweep stopped there"
            stopped = {"frequency_hz": f, "node": joint.node, "faults": fault_names}
            if not points:
                raise BenchError(aborted)
            break
        t_from = ref_t[0] if ref_t else loop.clock_to_timestamp_s(measure_from_ns[0])
        sel = [(t, y) for t, y in zip(trace.t_s, trace.positions_deg.get(sig, [])) if t >= t_from]
        if len(sel) < 4 or len(ref_t) < 4:
            raise BenchError(f"too few samples at {f:g} Hz ({len(sel)} JointState, {len(ref_t)} setpoints): "
                             f"lower --f-max-hz or the period")
        point = metrics.response_point(ref_t, ref_v, [t for t, _ in sel], [y for _, y in sel], f)
        point["samples"] = len(sel)
        point["status_flags_seen"] = sorted(session.flags_seen)
        points.append(point)
        if progress is not None:
            progress(point)
    session.setpoints = dict(hold)
    session.stop()
    unwrapped = metrics.unwrap_phases_deg([p["phase_deg"] for p in points])
    for p, ph in zip(points, unwrapped):
        p["phase_deg"] = ph
    return {"joint": joint.name, "node": joint.node, "amplitude_deg": amplitude_deg,
            "period_s": loop.period_ns / NS_PER_S, "hold_deg": hold, "config_writes": written,
            "points": points, "aborted": aborted, "stopped": stopped, "reset": reset_result,
            "planned_frequencies_hz": [float(f) for f in frequencies_hz],
            "loop": {"sent": loop.sent, "received": loop.received, "late_ticks": loop.late_ticks,
                     "send_errors": loop.send_errors}}


def run_reset(loop: BenchLoop, db, timeout_s: float = 1.0) -> dict:
    """NMT RESET_NODE to every node (the stand and the MCUs), then each MCU's Status until all that
    spoke say PRE_OPERATIONAL (their boot-up Status) or ``timeout_s`` passes."""
    sources = StatusMessages.from_db(db)
    nodes: dict[str, dict] = {}
    sent_at = []

    def tick(t_ns: int) -> list:
        if not sent_at:
            sent_at.append(loop.clock_to_timestamp_s(t_ns))
            return [nmt_frame(db, NMT_RESET_NODE, NMT_ALL_NODES)]
        return []

    def on_message(msg):
        src = sources.by_id.get(msg.arbitration_id)
        if src is None or src[1] != "Status" or msg.is_error_frame or msg.is_remote_frame or not sent_at:
            return
        raw = _decode_raw(db, msg.arbitration_id, msg.data)
        if raw is not None:
            state = summarize_status(raw)["state"]
            entry = nodes.setdefault(src[0], {"states": []})
            entry["states"].append({"t_s": msg.timestamp, "state": state})

    def booted() -> bool:
        return bool(nodes) and all(e["states"][-1]["state"] == "PRE_OPERATIONAL" for e in nodes.values())

    loop.run(timeout_s, tick, on_message, booted)
    if not nodes:
        raise BenchError(f"no MCU Status within {timeout_s:g} s after NMT RESET_NODE: is the robot on the bus?")
    for node, entry in nodes.items():
        if entry["states"][-1]["state"] != "PRE_OPERATIONAL":
            raise BenchError(f"{node} did not report PRE_OPERATIONAL within {timeout_s:g} s after NMT "
                             f"RESET_NODE (last state {entry['states'][-1]['state']})")
        entry["pre_operational_at_s"] = entry["states"][-1]["t_s"]
    return {"reset_sent_at_s": sent_at[0], "nodes": nodes}


# ------------------------------------------------------------------------------ passive commands

def sniff_record(db, msg) -> dict:
    name, signals = decode_signals(db, msg.arbitration_id, bytes(msg.data))
    return {"t_s": msg.timestamp, "id": msg.arbitration_id, "extended": bool(msg.is_extended_id),
            "error_frame": bool(msg.is_error_frame), "name": name, "signals": signals,
            "data": bytes(msg.data).hex().upper()}


def run_sniff(loop: BenchLoop, db, duration_s: float, on_record, count: int | None = None) -> tuple[int, float]:
    """Decode every frame for ``duration_s`` (or until ``count`` frames); (frames, seconds listened)."""
    seen = [0]

    def on_message(msg):
        seen[0] += 1
        on_record(sniff_record(db, msg))

    start = loop.clock.now_ns()
    end = loop.run(duration_s, None, on_message, (lambda: seen[0] >= count) if count else None)
    return seen[0], (end - start) / NS_PER_S


def run_status(loop: BenchLoop, db, duration_s: float, start: bool = False) -> dict:
    """Listen for every MCU's Status and Counters; ``start``: send Nmt START (all) + Sync first."""
    sources = StatusMessages.from_db(db)
    nodes = {name: {"status": None, "counters": None, "status_frames": 0, "state_changes": []}
             for name in sorted(node_ids(db), key=lambda n: node_ids(db)[n])}
    sync = SyncCounter(db)
    first = [True]
    last_sync_ns = gap_ns = None                  # the largest gap between Syncs (the MCUs' watchdog feed)

    def tick(t_ns: int) -> list:
        nonlocal last_sync_ns, gap_ns
        now = loop.clock.now_ns()
        if last_sync_ns is not None:
            gap_ns = max(gap_ns or 0, now - last_sync_ns)
        last_sync_ns = now
        frames = []
        if first[0]:
            frames.append(nmt_frame(db, NMT_START, NMT_ALL_NODES))
            first[0] = False
        frames.append(sync.next_frame())
        return frames

    def on_message(msg):
        src = sources.by_id.get(msg.arbitration_id)
        if src is None or msg.is_error_frame or msg.is_remote_frame:
            return
        node, kind = src
        raw = _decode_raw(db, msg.arbitration_id, msg.data)
        if raw is None:     # a malformed frame from the node: not a status
            return
        entry = nodes[node]
        if kind == "Status":
            summary = summarize_status(raw)
            summary["t_s"] = msg.timestamp
            previous = entry["status"]["state"] if entry["status"] else None
            if summary["state"] != previous:
                entry["state_changes"].append({"t_s": msg.timestamp, "state": summary["state"]})
            entry["status"] = summary
            entry["status_frames"] += 1
        else:
            entry["counters"] = {k: int(v) for k, v in raw.items()} | {"t_s": msg.timestamp}

    loop.run(duration_s, tick if start else None, on_message)
    if start:
        # Leave the nodes as found-ish: a START without further Sync would trip their watchdog.
        loop.send([nmt_frame(db, NMT_ENTER_PRE_OPERATIONAL, NMT_ALL_NODES)])
        loop.run(DRAIN_S)
    return {"duration_s": duration_s, "started": start, "nodes": nodes,
            "loop": {"sent": loop.sent, "received": loop.received, "late_ticks": loop.late_ticks,
                     "send_errors": loop.send_errors,
                     "max_sync_gap_ms": None if gap_ns is None else gap_ns / 1e6}}


__all__ = ["BenchError", "PairSession", "run_reset", "run_step", "run_sweep", "run_sniff", "run_status",
           "sniff_record", "sweep_plan", "STATE_NAMES"]
