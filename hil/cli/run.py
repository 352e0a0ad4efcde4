"""``hil run``: the whole HIL posture experiment (paper §3.1) over the simulated CAN bus, lockstep.

    hil run [--controller FILE] [--duration S] [--seed N] [--json] [--log FILE] [--plot PNG]
            [--eeprom-dir DIR]

The Brain (``hil.brain.runtime``, a python-can program on the in-process ``hilsim`` bus) reads the
foot's corner forces, steps the evolved controller and sends ankle torque setpoints; the emulated
MCU firmware turns them into motor currents through its 10 kHz current loop, the LMD18200 PDUs
drive the two lead-screw actuators of the differential ankle, the load cells and pots are read
through their ADCs, and the paper's posture model moves (``hil.experiments.posture_run``). Default
controller: the bundled CTRNN ``controllers/champions/posture_ctrnn_hil.json`` (corner forces +
ankle pots, evolved by ``hil evolve --plant driven``; the file records the command and seed).
"""
from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path

from hil.cli import CliError, add_eeprom_dir_argument, checked_eeprom_dir, example

DEFAULT_DURATION_S = 20.0


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the HIL posture experiment (the main job)",
                              description=__doc__.split("\n\n")[0],
                              **example("hil run --duration 5 --plot run.png"))
    p.add_argument("--controller", metavar="FILE",
                   help="controller JSON (default: the bundled controllers/champions/posture_ctrnn_hil.json)")
    p.add_argument("--duration", metavar="S", type=float, default=DEFAULT_DURATION_S,
                   help=f"simulated seconds (default {DEFAULT_DURATION_S:g})")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbation and sensor noise (default 0)")
    p.add_argument("--robot", default="posture_leg", help="robot file (default posture_leg)")
    p.add_argument("--log", metavar="FILE", help="write every CAN frame (.asc, .blf, .log)")
    p.add_argument("--plot", metavar="PNG", help="leg angles, ankle torques and corner forces")
    add_eeprom_dir_argument(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_do_run)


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
    from controllers.champion import BUNDLED_HIL, bundled_champion_path, load_controller
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    path = args.controller or str(bundled_champion_path(BUNDLED_HIL))
    try:
        controller, doc = load_controller(path)
    except (ValueError, OSError, KeyError) as exc:
        raise CliError(f"--controller {path}: {exc}") from None
    return path, controller, doc


def _do_run(args) -> int:
    from hil.experiments.posture_run import run_posture_experiment
    from hil.robot import load_robot_spec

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

    # SIGTERM takes the same way out as Ctrl-C, so the log is flushed and closed (nothing lost)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        summary = run_posture_experiment(controller, doc, path, spec, args.duration, args.seed, log=args.log,
                                         plot=args.plot, eeprom_dir=eeprom_dir,
                                         progress=_Progress(args.duration))
    finally:
        signal.signal(signal.SIGTERM, previous)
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
        print(f"  {summary['realtime_factor']:.1f}x real time ({summary['wall_s']:.1f} s wall)")
        for node, mcu in summary["mcus"].items():
            if mcu["eeprom_error"]:
                print(f"  warning: {node}: EEPROM unreadable or corrupt, build defaults in effect")
    return 0
