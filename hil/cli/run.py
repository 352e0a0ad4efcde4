"""``hil run``: the whole HIL posture experiment (paper §3.1) over the simulated CAN bus, lockstep.

    hil run [--controller FILE] [--duration S] [--seed N] [--json] [--log FILE] [--plot PNG]
            [--eeprom-dir DIR]

The Brain (``hil.brain.runtime``, a python-can program on the in-process ``hilsim`` bus) reads the
foot's corner forces, steps the evolved controller and sends ankle torque setpoints; the emulated
MCU firmware turns them into motor currents through its 10 kHz current loop, the LMD18200 PDUs
drive the two lead-screw actuators of the differential ankle, the load cells and pots are read
through their ADCs, and the paper's posture model moves. Default controller: the bundled CTRNN
``hil/champions/posture_ctrnn_hil.json`` (corner forces + ankle pots, evolved by ``hil evolve
--plant driven``; the file records the command and seed).
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
import uuid
from pathlib import Path

from hil.cli import CliError, add_eeprom_dir_argument, checked_eeprom_dir, example

DEFAULT_DURATION_S = 20.0


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the HIL posture experiment (the main job)",
                              description=__doc__.split("\n\n")[0],
                              **example("hil run --duration 5 --plot run.png"))
    p.add_argument("--controller", metavar="FILE",
                   help="controller JSON (default: the bundled hil/champions/posture_ctrnn_hil.json)")
    p.add_argument("--duration", metavar="S", type=float, default=DEFAULT_DURATION_S,
                   help=f"simulated seconds (default {DEFAULT_DURATION_S:g})")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbation and sensor noise (default 0)")
    p.add_argument("--robot", default="posture_leg", help="robot file (default posture_leg)")
    p.add_argument("--log", metavar="FILE", help="write every CAN frame (.asc, .blf, .log)")
    p.add_argument("--plot", metavar="PNG", help="leg angles, ankle torques and corner forces")
    add_eeprom_dir_argument(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_do_run)


class _Trace:
    """Per plant step: leg angles, delivered and commanded ankle torques, corner forces."""

    def __init__(self, robot, brain_torques, steps: int) -> None:
        import numpy as np
        self.robot, self.brain_torques = robot, brain_torques
        self.t = np.zeros(steps)
        self.leg_deg = np.full((steps, 2), np.nan)
        self.tau_joint = np.zeros((steps, 2))
        self.tau_cmd = np.zeros((steps, 2))
        self.forces = np.zeros((steps, 4))
        self._degrees = np.degrees
        self.n = 0
        self.fell_at_s: float | None = None

    def __call__(self, t_ns: int) -> None:
        i = self.n
        if i >= len(self.t):
            return
        plant = self.robot.plant.plant
        self.t[i] = plant.t_s
        self.leg_deg[i] = self._degrees(plant.leg_angles_rad[0])
        self.tau_joint[i] = self.robot.plant.applied_torques_nm
        self.tau_cmd[i] = self.brain_torques
        self.forces[i] = plant.corner_forces_n[0]
        if self.fell_at_s is None and plant.fallen[0]:
            self.fell_at_s = plant.t_s
        self.n = i + 1


def _summary(trace: _Trace, target_deg: tuple[float, float], duration_s: float, bus_status: dict,
             wall_s: float, brain, controller_path: str, seed: int) -> dict:
    import numpy as np
    n = trace.n
    up = n if trace.fell_at_s is None else int(np.searchsorted(trace.t[:n], trace.fell_at_s))
    leg = trace.leg_deg[:max(up, 1)]
    dev = np.hypot(leg[:, 0] - target_deg[0], leg[:, 1] - target_deg[1])
    # the paper's fitness (hil.brain.fitness): integrated d_ref / (d_ref + d), d_ref = 1 deg, to the fall
    score = float((1.0 / (1.0 + dev)).sum() / max(n, 1))
    return {
        "balanced": trace.fell_at_s is None,
        "duration_s": round(float(trace.t[n - 1]) if n else 0.0, 9),
        "fell_at_s": trace.fell_at_s,
        "mean_abs_deviation_deg": float(dev.mean()),
        "max_abs_deviation_deg": float(dev.max()),
        "fitness": score,
        "bus_load_percent": float(bus_status["load_percent"]),
        "frames": int(bus_status["frames"]),
        "error_frames": int(bus_status["error_frames"]),
        "realtime_factor": float(duration_s / wall_s) if wall_s > 0 else math.inf,
        "wall_s": wall_s,
        "brain": brain.stats.to_dict(),
        "controller": controller_path,
        "seed": seed,
    }


def ideal_plant_run(controller, perturbation: np.ndarray, params, duration_s: float) -> dict:
    """The same controller on the paper's ideal plant (torques applied exactly, forces read
    exactly, no bus), same perturbation and length: the other side of the reality gap."""
    import numpy as np
    from sim.posture import PosturePlant
    plant = PosturePlant(params, n=1, perturbation=perturbation[None, :])
    controller.reset(1)
    steps = int(round(duration_s / params.dt_s))
    target = np.degrees(params.target_leg_angles_rad)
    dev = np.empty(steps)
    fell = None
    ankle = getattr(controller, "n_inputs", 4) == 6     # forces + ankle pots (champion schema 2)
    for k in range(steps):
        x = np.hstack([plant.corner_forces_n, plant.ankle_angles_rad]) if ankle else plant.corner_forces_n
        plant.step(controller.step(x, params.dt_s))
        leg = np.degrees(plant.leg_angles_rad[0])
        dev[k] = math.hypot(leg[0] - target[0], leg[1] - target[1])
        if plant.fallen[0]:
            fell = plant.t_s
            break
    up = dev[:k + 1]
    return {"balanced": fell is None, "fell_at_s": fell, "fitness": float((1.0 / (1.0 + up)).sum() / steps),
            "mean_abs_deviation_deg": float(up.mean()), "max_abs_deviation_deg": float(up.max())}


def _plot(trace: _Trace, target_deg, path: str, title: str) -> None:
    plt, fig = run_figure(trace, target_deg, title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run_figure(trace: _Trace, target_deg, title: str):
    """(pyplot, figure): leg angles, the ankle torques about y and about x (each panel one hue: the Brain's command
    dashed and lighter, what reached the ankle solid) and corner forces; legends beside the
    panels, clear of the traces."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = trace.n
    t = trace.t[:n]
    fig, ax = plt.subplots(4, 1, figsize=(11, 10), sharex=True,
                           gridspec_kw={"height_ratios": (1.0, 1.0, 1.0, 1.2)})
    ax[0].plot(t, trace.leg_deg[:n, 1], color="tab:blue", label="leg about y")
    ax[0].plot(t, trace.leg_deg[:n, 0], color="tab:orange", label="leg about x")
    ax[0].axhline(target_deg[1], color="k", lw=0.6, ls=":", label=f"target {target_deg[1]:g} deg")
    ax[0].set_ylabel("leg angle, deg")
    # one panel per ankle axis: the pair (commanded, delivered) in one hue, the command lighter
    for a, k, axis, color in ((ax[1], 1, "y", "tab:blue"), (ax[2], 0, "x", "tab:orange")):
        a.plot(t, trace.tau_cmd[:n, k], lw=0.8, ls="--", color=color, alpha=0.5,
               label=f"tau_{axis} commanded (Brain)")
        a.plot(t, trace.tau_joint[:n, k], lw=1.0, color=color, label=f"tau_{axis} at the ankle")
        a.set_ylabel(f"tau_{axis}, Nm")
    colors = ("tab:blue", "tab:cyan", "tab:red", "tab:pink")
    for k, name in enumerate(("front-left", "rear-left", "rear-right", "front-right")):
        ax[3].plot(t, trace.forces[:n, k], lw=0.8, color=colors[k], label=name)
    ax[3].set_ylabel("corner force, N")
    ax[3].set_xlabel("simulated time, s")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax[0].set_title(title)
    fig.tight_layout()
    return plt, fig


class _Progress:
    """Progress on stderr (stdout stays the result): a tqdm bar on a terminal; otherwise (a pipe,
    a log, a test) one short line per stage and one every ``every_s`` of wall time."""

    def __init__(self, total_s: float, every_s: float = 3.0, stream=None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.total_s = total_s
        self.every_s = every_s
        self.done_s = 0.0
        self._bar = None
        self._t0 = self._last = time.perf_counter()
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def stage(self, text: str) -> None:
        if not self._tty:
            print(f"hil run: {text}", file=self.stream, flush=True)

    def start_run(self) -> None:
        self._t0 = self._last = time.perf_counter()
        if self._tty:
            from tqdm import tqdm
            self._bar = tqdm(total=self.total_s, unit="sim s", desc="hil run", file=self.stream,
                             bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
        else:
            self.stage(f"running {self.total_s:g} s simulated (a line every {self.every_s:g} s of wall time)")

    def advance(self, sim_s: float) -> None:
        self.done_s += sim_s
        if self._bar is not None:
            self._bar.update(sim_s)
            return
        now = time.perf_counter()
        if now - self._last >= self.every_s and self.done_s < self.total_s - 1e-12:
            self._last = now
            self.stage(f"{self.done_s:.1f}/{self.total_s:g} s simulated, {now - self._t0:.1f} s wall")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _terminate(signum, frame):
    raise KeyboardInterrupt


def checked_duration_and_controller(args):
    """(path, controller, document) for ``--controller`` (default: the bundled champion), after
    checking ``--duration``; one-line CliErrors. Shared by ``hil run`` and ``hil brain``."""
    from hil.brain.champion import BUNDLED_HIL, bundled_champion_path, load_controller
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    path = args.controller or str(bundled_champion_path(BUNDLED_HIL))
    try:
        controller, doc = load_controller(path)
    except (ValueError, OSError, KeyError) as exc:
        raise CliError(f"--controller {path}: {exc}") from None
    return path, controller, doc


def _do_run(args) -> int:
    import can
    import dbc
    from hil.brain.runtime import PostureBrain
    from hil.record import Recorder
    from hil.robot import build_robot, load_robot_spec
    from hil.world import drop_world, get_world

    path, controller, doc = checked_duration_and_controller(args)
    spec = load_robot_spec(args.robot)
    if spec.plant.kind != "posture":
        raise CliError(f"--robot {args.robot}: hil run needs a posture plant (the paper's experiment; "
                       f"--robot posture_leg); drive {args.robot} with hil serve --robot {args.robot} or "
                       f"hil bench ... --robot {args.robot}")
    for suffix_path in (args.log, args.plot):
        if suffix_path and not Path(suffix_path).parent.exists():
            raise CliError(f"{suffix_path}: directory does not exist")
    if args.plot and not args.plot.lower().endswith(".png"):
        raise CliError(f"--plot {args.plot}: expected a .png file")
    eeprom_dir = checked_eeprom_dir(args.eeprom_dir)

    channel = f"hil-run-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, args.seed)
    recorder = None
    # SIGTERM takes the same way out as Ctrl-C, so the log is flushed and closed (nothing lost)
    previous = signal.signal(signal.SIGTERM, _terminate)
    progress = _Progress(args.duration)
    try:
        progress.stage(f"building {spec.name} (MCU firmware, drives, plant; the first run compiles kernels)")
        robot = build_robot(world, spec, seed=args.seed, eeprom_dir=eeprom_dir)
        if args.log:
            try:
                recorder = Recorder(args.log, channel="hil-run").attach(world.bus)  # same seed, same file
            except ValueError as exc:
                raise CliError(f"--log {args.log}: {exc}") from None
        bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
        steps = int(round(args.duration / (spec.plant.step_us * 1e-6)))
        brain = PostureBrain(bus, controller, dbc.load(), clock=lambda: bus.sim_time_s)
        trace = _Trace(robot, brain.torques_nm, steps)
        robot.on_step.append(trace)
        target = tuple(math.degrees(v) for v in robot.plant.plant.params.target_leg_angles_rad)
        wall0 = time.perf_counter()
        brain.start()
        chunk = 1.0
        progress.start_run()
        try:
            done = 0.0
            while done < args.duration - 1e-12:
                step_s = min(chunk, args.duration - done)
                brain.run(step_s)
                done += step_s
                progress.advance(step_s)
        finally:
            progress.close()
        # let the last control period finish so the trace holds `steps` plant steps
        world.scheduler.run_until(steps * spec.plant.step_us * 1000)
        robot.stop()                                  # then let the frames in flight finish
        world.scheduler.run_for(2_000_000)
        wall = time.perf_counter() - wall0
        bus.shutdown()
        summary = _summary(trace, target, args.duration, world.bus.status(), wall, brain, path, args.seed)
        summary["controller_arch"] = doc.get("arch")
        progress.stage(f"{args.duration:g} s simulated in {wall:.1f} s wall; now the same controller on the ideal plant")
        summary["ideal_plant"] = ideal_plant_run(controller, robot.plant.plant.perturbation[0],
                                                 robot.plant.plant.params, args.duration)
        summary["tx_dropped"] = sum(u.tx_dropped for u in robot.mcus)
        summary["mcus"] = {u.name: {"state": u.firmware.state.name, "faults": u.firmware.faults,
                                         "eeprom_error": u.firmware.eeprom_error} for u in robot.mcus}
        if recorder is not None:
            recorder.close()
            summary["log"] = args.log
            recorder = None
        if args.plot:
            progress.stage(f"plotting {args.plot}")
            _plot(trace, target, args.plot, f"hil run: {doc.get('arch')} champion, seed {args.seed}, "
                  f"{'balanced' if summary['balanced'] else 'fell at %.3f s' % summary['fell_at_s']}")
            summary["plot"] = args.plot
    finally:
        signal.signal(signal.SIGTERM, previous)
        if recorder is not None:
            recorder.close()
        drop_world(channel)
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        state = "balanced the whole run" if summary["balanced"] else f"FELL at {summary['fell_at_s']:.3f} s"
        print(f"hil run: {summary['controller_arch']} controller {state} "
              f"({summary['duration_s']:.3f} s simulated, seed {args.seed})")
        print(f"  deviation from the 10 deg posture: mean {summary['mean_abs_deviation_deg']:.3f} deg, "
              f"max {summary['max_abs_deviation_deg']:.3f} deg; fitness {summary['fitness']:.4f}")
        print(f"  bus: {summary['frames']} frames, load {summary['bus_load_percent']:.1f} %, "
              f"{summary['error_frames']} error frames; Brain missed {summary['brain']['missing_frames']} "
              f"corner frames")
        ideal = summary["ideal_plant"]
        ideal_state = "balanced" if ideal["balanced"] else f"fell at {ideal['fell_at_s']:.3f} s"
        print(f"  the same controller on the ideal plant (no drive, no bus, same perturbation): "
              f"{ideal_state}, fitness {ideal['fitness']:.4f}")
        print(f"  {summary['realtime_factor']:.1f}x real time ({wall:.1f} s wall)")
        for node, mcu in summary["mcus"].items():
            if mcu["eeprom_error"]:
                print(f"  warning: {node}: EEPROM unreadable or corrupt, build defaults in effect")
    return 0
