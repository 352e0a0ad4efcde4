"""The full HIL posture bench driven by a python-can Brain, for comparing the driven plant (controllers.driven)
with it: the robot file posture_leg with a fixed perturbation, built as ``hil run`` builds it."""
from __future__ import annotations

import dataclasses
import uuid

import numpy as np


class ScriptedController:
    """A "controller" for PostureBrain: ``fn(k, forces (1, 4)) -> (tau_x, tau_y)`` at step k;
    keeps the readings it was given."""

    def __init__(self, fn) -> None:
        self.fn, self.k, self.seen = fn, 0, []

    def reset(self, n=None) -> None:
        self.k, self.seen = 0, []

    def step(self, forces, dt_s):
        f = np.array(forces, dtype=float).reshape(-1, 4)
        self.seen.append(f[0].copy())
        out = self.fn(self.k, f)
        self.k += 1
        return np.asarray(out, dtype=float).reshape(1, 2)


def _run(controller, perturbation, steps: int, seed: int):
    import can
    import dbc
    from hil.brain.runtime import PostureBrain
    from hil.robot import build_robot, load_robot_spec
    from hil.world import drop_world, get_world

    spec = load_robot_spec("posture_leg")
    options = {**spec.plant.options, "perturbation": [float(v) for v in perturbation]}
    spec = dataclasses.replace(spec, plant=dataclasses.replace(spec.plant, options=options))
    channel = f"driven-cmp-{uuid.uuid4().hex[:8]}"
    world = get_world(channel, 1_000_000, seed)
    try:
        robot = build_robot(world, spec, seed=seed)
        bus = can.Bus(interface="hilsim", channel=channel, bitrate=1_000_000)
        brain = PostureBrain(bus, controller, dbc.load(), clock=lambda: bus.sim_time_s)
        plant = robot.plant.plant
        legs, fell = [], [None]

        def record(t_ns):
            legs.append(plant.leg_angles_rad[0].copy())
            if fell[0] is None and plant.fallen[0]:
                fell[0] = plant.t_s
        robot.on_step.append(record)
        brain.start()
        # one run() call for the whole span (a loop of 0.1 s run() calls hung here once under
        # pytest; not reproduced outside it, cause unknown)
        brain.run(steps * 1e-3)
        world.scheduler.run_until(steps * 1_000_000)
        done = steps
        bus.shutdown()
        return np.array(legs[:done]), fell[0], brain.stats
    finally:
        drop_world(channel)


def run_hil(fn, perturbation, steps: int, seed: int = 0):
    """(leg angles (steps, 2), readings the Brain got (steps, 4), BrainStats) for a scripted
    torque sequence ``fn(k, forces) -> (tau_x, tau_y)``."""
    ctl = ScriptedController(fn)
    legs, _fell, stats = _run(ctl, perturbation, steps, seed)
    return legs, np.array(ctl.seen), stats


def run_hil_controller(controller, perturbation, episode_s: float, seed: int = 0) -> float:
    """Time up (s, the episode length if it never fell) of a real controller on the full HIL."""
    steps = int(round(episode_s * 1000))
    _legs, fell, _stats = _run(controller, perturbation, steps, seed)
    return float(episode_s if fell is None else fell)
