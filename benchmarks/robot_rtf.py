"""Lockstep real-time factor of the emulated robots, with every control loop and all their traffic.

    python benchmarks/robot_rtf.py [--seconds 5] [--profile]

- posture_leg: ``hil run``'s loop — the Brain (bundled CTRNN, python-can on ``hilsim``, 1 kHz),
  the MCU firmware (1 kHz control ISR, 10 kHz current ISR, TORQUE mode), the actuator bank,
  ADCs, load cells, the posture plant; and the same robot with a Brain that only sends SYNC (the
  MCU side alone).
- biped15: three MCUs in POSITION mode holding the standing pose, Brain at 200 Hz (the DBC's
  cycle times), MuJoCo plant.
Real-time factor = simulated seconds per second of this process's CPU time (``time.process_time``,
best of ``--repeat``): on a shared 2-core machine CPU time is the figure other processes disturb
least; on an idle machine it equals the wall-clock factor (one thread). ``--profile`` adds
where the time goes, by package (cProfile, own time). Every case also reports the CPU time inside
a few parts (``time.process_time`` around them): the plant step, the compiled period (pots, the
firmware's control ISRs, the drive's sub-steps with the current ISRs), and the Brain's own handlers (``PostureBrain._step``/``_handle``: CTRNN, cantools, python-can send).

Each case is followed by its floor: the bus and the scheduler alone carrying the very frames the
case put on the wire (recorded per simulated ms, from the same nodes, every node listening), with
no firmware, drive, plant or Brain — what any lockstep run of that traffic costs before a single
control loop runs. (Frames a python-can program sent on ``hilsim`` are sent there again, and
everything on the wire is read back with ``recv``, as the Brain does.)
"""
from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time
import uuid
from collections import defaultdict

import numpy as np


class TrafficRecorder:
    """Records every frame queued on any node: (simulated ms, sender node name, frame)."""

    def __init__(self) -> None:
        from hil.bus.bus import Node
        self.frames: list[tuple[int, str, object]] = []
        self._node_class, self._send = Node, Node.send
        recorder = self

        def send(node, frame):
            recorder.frames.append((node.bus.scheduler.now_ns // 1_000_000, node.name, frame))
            return recorder._send(node, frame)
        Node.send = send

    def stop(self) -> None:
        self._node_class.send = self._send


def traffic_floor(frames) -> float:
    """CPU seconds per simulated second for the bus + scheduler replaying ``frames`` (see module doc)."""
    import can
    from hil.world import drop_world, get_world
    channel = f"floor-{uuid.uuid4().hex[:6]}"
    world = get_world(channel, 1_000_000, 0)
    pycan_sender = next((name for _ms, name, _f in frames if name.startswith("pycan")), None)
    nodes = {}
    for _ms, name, _f in frames:
        if name not in nodes and name != pycan_sender:
            nodes[name] = world.bus.attach(name, queue_size=256)
            nodes[name].listeners.append(lambda frame, t_ns: None)
    bus = can.Bus(interface="hilsim", channel=channel) if pycan_sender else None
    by_ms = defaultdict(list)
    for ms, name, f in frames:
        by_ms[ms].append((name, f))
    first, last = min(by_ms), max(by_ms)
    world.scheduler.run_for(first * 1_000_000)
    try:
        t0 = time.process_time()
        for ms in range(first, last + 1):
            for name, f in by_ms.get(ms, ()):
                if name == pycan_sender:
                    bus.send(can.Message(arbitration_id=f.can_id, data=f.data, is_extended_id=f.is_extended))
                else:
                    nodes[name].send(f)
            world.scheduler.run_for(1_000_000)
            if bus is not None:
                while bus.recv(0.0) is not None:
                    pass
        return (time.process_time() - t0) / ((last + 1 - first) * 1e-3)
    finally:
        if bus is not None:
            bus.shutdown()
        drop_world(channel)


PARTS_US_PER_MS: list[dict] = []   # per timed run: CPU us per simulated ms inside named parts


class CpuTimer:
    """Adds up the CPU time spent inside the functions it wraps."""

    def __init__(self) -> None:
        self.spent_s = 0.0

    def wrap(self, fn):
        def timed(*args):
            t = time.process_time()
            try:
                return fn(*args)
            finally:
                self.spent_s += time.process_time() - t
        return timed


class Parts:
    """CPU time inside a few named parts of a run: the plant step, the compiled drive kernels,
    the Brain's own handlers (wrapped for the run, unwrapped by ``restore``)."""

    def __init__(self) -> None:
        self.timers: dict[str, CpuTimer] = {}
        self._undo = []

    def wrap(self, label: str, owner, name: str) -> None:
        timer = self.timers.setdefault(label, CpuTimer())
        original = getattr(owner, name)
        setattr(owner, name, timer.wrap(original))
        self._undo.append((owner, name, original))

    def wrap_robot(self, robot) -> None:
        import hil.robot.kernels as fast
        self.wrap("plant step", robot.plant, "step")
        # looked up at each tick: the compiled period (pots, every MCU's control ISR, the bank's
        # sub-steps with the current ISRs), and its sub-steps resumed after a fault or a scalar step
        self.wrap("compiled period", fast, "hardware_period")
        self.wrap("compiled period", fast, "drive_period")

    def start(self) -> None:
        for timer in self.timers.values():
            timer.spent_s = 0.0

    def record(self, seconds: float) -> None:
        PARTS_US_PER_MS.append({k: t.spent_s / seconds * 1e3 for k, t in self.timers.items()})

    def restore(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)


def posture_leg(seconds: float, brain: bool) -> float:
    import can
    import dbc
    from controllers.champion import bundled_champion_path, load_controller
    from hil.brain.runtime import PostureBrain
    from hil.robot import build_robot
    from hil.world import drop_world, get_world
    channel = f"rtf-{uuid.uuid4().hex[:6]}"
    world = get_world(channel, 1_000_000, 0)
    parts = Parts()
    parts.wrap_robot(build_robot(world, "posture_leg", seed=0))
    bus = can.Bus(interface="hilsim", channel=channel)
    db = dbc.load()
    try:
        if brain:
            controller, _ = load_controller(bundled_champion_path())
            b = PostureBrain(bus, controller, db, clock=lambda: bus.sim_time_s)
            b.start()
            b.run(0.1)
            for handler in ("_step", "_handle"):   # CTRNN, cantools decode/encode, python-can send
                parts.wrap("the Brain's own handlers", b, handler)
            parts.start()
            t0 = time.process_time()
            b.run(seconds)
        else:
            sync = db.get_message_by_name("Sync")
            msg = can.Message(arbitration_id=sync.frame_id, data=b"\0", is_extended_id=False)
            parts.start()
            t0 = time.process_time()
            for _ in range(int(seconds * 1000)):
                bus.send(msg)
                world.scheduler.run_for(1_000_000)
        rtf = seconds / (time.process_time() - t0)
        parts.record(seconds)
        return rtf
    finally:
        parts.restore()
        bus.shutdown()
        drop_world(channel)


def biped15(seconds: float) -> float:
    import dbc
    from hil.bus import Frame
    from hil.robot import build_robot, position_setpoint_frames
    from hil.world import drop_world, get_world
    from sim.biped import JOINT_NAMES, standing_pose_rad
    channel = f"rtf-{uuid.uuid4().hex[:6]}"
    world = get_world(channel, 1_000_000, 0)
    robot = build_robot(world, "biped15", seed=0)
    parts = Parts()
    parts.wrap_robot(robot)
    db = dbc.load()
    brain = world.bus.attach("brain", queue_size=256)
    from hil.benchlib.protocol import NMT_START, SyncCounter, nmt_frame
    brain.send(Frame(*nmt_frame(db, NMT_START)))
    sync = SyncCounter(db)
    frames = position_setpoint_frames(db, robot.spec, dict(zip(JOINT_NAMES, np.degrees(standing_pose_rad(0.3)))))
    try:
        t0 = None
        for k in range(int((seconds + 0.1) * 1000)):
            if k == 100:
                parts.start()
                t0 = time.process_time()
            if k % 5 == 0:
                brain.send(Frame(*sync.next_frame()))
                for f in frames:
                    brain.send(f)
            world.scheduler.run_for(1_000_000)
        assert not robot.plant.fallen
        rtf = seconds / (time.process_time() - t0)
        parts.record(seconds)
        return rtf
    finally:
        parts.restore()
        drop_world(channel)


def by_package(stats: pstats.Stats) -> dict:
    groups = defaultdict(float)
    for (path, _line, _name), (_cc, _nc, tt, _ct, _callers) in stats.stats.items():
        for key in ("mcu_emulator", "pdu_model", "sim/", "hil/bus", "hil/robot", "hil/brain", "controllers/",
                    "hil/clock", "hil/pycan", "site-packages/can", "mujoco", "numpy"):
            if key in path:
                groups[key] += tt
                break
        else:
            groups["other"] += tt
    total = sum(groups.values())
    return {k: v / total * 100 for k, v in sorted(groups.items(), key=lambda kv: -kv[1])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    cases = {"posture_leg, Brain + CTRNN in TORQUE mode": lambda: posture_leg(args.seconds, True),
             "posture_leg, MCU side alone (SYNC only)": lambda: posture_leg(args.seconds, False),
             "biped15, POSITION mode, Brain at 200 Hz": lambda: biped15(args.seconds)}
    for name, case in cases.items():
        recorder = TrafficRecorder()   # an untimed run records the traffic
        try:
            case()
        finally:
            recorder.stop()
        rtfs, floors = [], []
        for _ in range(args.repeat):   # case and floor interleaved
            rtfs.append(case())
            floors.append(1.0 / traffic_floor(recorder.frames))
        rtf, floor = max(rtfs), max(floors)
        best = PARTS_US_PER_MS[-args.repeat:][rtfs.index(rtf)]   # the parts of the best run
        PARTS_US_PER_MS.clear()
        inside = "; ".join(f"{k} {v:.0f}" for k, v in best.items())
        print(f"  {name}: {rtf:.2f}x real time ({1000 / rtf:.0f} us CPU per simulated ms; inside: {inside})\n"
              f"    floor, bus + scheduler alone with its {len(recorder.frames) / (args.seconds + 0.1):.0f} frames/s: "
              f"{floor:.1f}x ({1000 / floor:.1f} us per simulated ms)")
        if args.profile:
            profiler = cProfile.Profile()
            profiler.enable()
            case()
            profiler.disable()
            shares = by_package(pstats.Stats(profiler))
            print("    own time by package: " + ", ".join(f"{k} {v:.0f} %" for k, v in shares.items() if v >= 1))


if __name__ == "__main__":
    main()
