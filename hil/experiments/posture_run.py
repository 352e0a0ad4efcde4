"""``hil run``'s experiment: the whole HIL posture experiment (paper §3.1) over the simulated CAN
bus, lockstep, and the same controller on the paper's ideal plant.

The Brain (``hil.brain.runtime``, a python-can program on the in-process ``hilsim`` bus) reads the
foot's corner forces, steps the controller and sends ankle torque setpoints; the emulated MCU
firmware turns them into motor currents through its 10 kHz current loop, the LMD18200 PDUs drive
the two lead-screw actuators of the differential ankle, the load cells and pots are read through
their ADCs, and the paper's posture model moves. ``run_posture_experiment`` returns the summary
``hil run --json`` prints; the CLI (``hil.cli.run``) checks the arguments and prints it, and the
reality gap (``hil.experiments.reality_gap``) calls it seed by seed.
"""
from __future__ import annotations

import math
import time
import uuid

import can
import numpy as np

import dbc
from hil.brain.runtime import PostureBrain
from hil.record import Recorder
from hil.robot import build_robot
from hil.world import drop_world, get_world
from sim.posture import PosturePlant


class SilentProgress:
    """No progress reports (the reality gap reports its own runs)."""

    def stage(self, text: str) -> None:
        pass

    def start_run(self) -> None:
        pass

    def advance(self, sim_s: float) -> None:
        pass

    def close(self) -> None:
        pass


class _Trace:
    """Per plant step: leg angles, delivered and commanded ankle torques, corner forces."""

    def __init__(self, robot, brain_torques, steps: int) -> None:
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


def summary_of(trace: _Trace, target_deg: tuple[float, float], duration_s: float, bus_status: dict,
             wall_s: float, brain, controller_path: str, seed: int) -> dict:
    n = trace.n
    up = n if trace.fell_at_s is None else int(np.searchsorted(trace.t[:n], trace.fell_at_s))
    leg = trace.leg_deg[:max(up, 1)]
    dev = np.hypot(leg[:, 0] - target_deg[0], leg[:, 1] - target_deg[1])
    # the paper's fitness (controllers.fitness): integrated d_ref / (d_ref + d), d_ref = 1 deg, to the fall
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


def plot_run(trace: _Trace, target_deg, path: str, title: str) -> None:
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


def run_posture_experiment(controller, doc: dict, controller_path: str, spec, duration_s: float, seed: int,
                           log: str | None = None, plot: str | None = None, eeprom_dir=None,
                           progress=None) -> dict:
    """Run ``controller`` (loaded from ``controller_path``, its document ``doc``) on robot ``spec``
    (a posture plant) for ``duration_s`` simulated seconds with perturbation and noise seed
    ``seed``; optionally record every frame to ``log`` and plot to ``plot`` (PNG). ``progress``
    gets ``stage``/``start_run``/``advance``/``close`` calls (default: none). Returns the summary."""
    progress = SilentProgress() if progress is None else progress
    channel = f"hil-run-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, seed)
    recorder = None
    try:
        progress.stage(f"building {spec.name} (MCU firmware, drives, plant; the first run compiles kernels)")
        robot = build_robot(world, spec, seed=seed, eeprom_dir=eeprom_dir)
        if log:
            try:
                recorder = Recorder(log, channel="hil-run").attach(world.bus)  # same seed, same file
            except ValueError as exc:
                raise ValueError(f"--log {log}: {exc}") from None
        bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
        steps = int(round(duration_s / (spec.plant.step_us * 1e-6)))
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
            while done < duration_s - 1e-12:
                step_s = min(chunk, duration_s - done)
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
        summary = summary_of(trace, target, duration_s, world.bus.status(), wall, brain, controller_path, seed)
        summary["controller_arch"] = doc.get("arch")
        progress.stage(f"{duration_s:g} s simulated in {wall:.1f} s wall; now the same controller on the ideal plant")
        summary["ideal_plant"] = ideal_plant_run(controller, robot.plant.plant.perturbation[0],
                                                 robot.plant.plant.params, duration_s)
        summary["tx_dropped"] = sum(u.tx_dropped for u in robot.mcus)
        summary["mcus"] = {u.name: {"state": u.firmware.state.name, "faults": u.firmware.faults,
                                         "eeprom_error": u.firmware.eeprom_error} for u in robot.mcus}
        if recorder is not None:
            recorder.close()
            summary["log"] = log
            recorder = None
        if plot:
            progress.stage(f"plotting {plot}")
            plot_run(trace, target, plot, f"hil run: {doc.get('arch')} champion, seed {seed}, "
                  f"{'balanced' if summary['balanced'] else 'fell at %.3f s' % summary['fell_at_s']}")
            summary["plot"] = plot
    finally:
        if recorder is not None:
            recorder.close()
        drop_world(channel)
    return summary
