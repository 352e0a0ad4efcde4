"""The seam between evolution and the bench: controllers never imports hil; the driven plant's
robots come from the factory hil registers, and that factory travels with every task."""
import subprocess
import sys
from concurrent.futures import Executor, Future
from pathlib import Path

import numpy as np
import pytest

import hil
from controllers import batched_robots
from controllers.evaluate import evaluate_chunk, evaluate_population
from controllers.fitness import EpisodeConfig
from controllers.genome import make_arch
from sim.posture import PostureParams


def test_evolution_and_its_engines_import_without_the_bench():
    code = ("import sys, controllers.evolution, controllers.executors, controllers.fused, controllers.champion, "
            "controllers.lqg, controllers.ekf; print(sorted({m.split('.')[0] for m in sys.modules} & {'hil', 'can'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[2]).stdout
    assert out.strip() == "[]"


def test_importing_hil_registers_its_twin():
    assert batched_robots.registered() is hil.batched_twin


class _Refused(Exception):
    pass


def _refusing_factory(robot, n, seed, **kwargs):
    raise _Refused((robot, n, seed, sorted(kwargs)))


class _Recording(Executor):
    def __init__(self):
        self.tasks = []

    def submit(self, fn, /, *args, **kwargs):
        self.tasks.append(args[0])
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:
            future.set_exception(exc)
        return future


def test_the_registered_factory_travels_with_each_task_and_builds_the_batch():
    arch = make_arch("ctrnn", n_neurons=8, sensors="forces+ankle")
    genomes = arch.random(np.random.default_rng(0), 2)
    sets = np.zeros((1, 8))
    episode = EpisodeConfig(episode_s=0.01, plant="driven")
    executor = _Recording()
    previous = batched_robots.registered()
    batched_robots.register(_refusing_factory)
    try:
        with pytest.raises(_Refused) as raised:
            evaluate_population(executor, arch, genomes, sets, episode, PostureParams())
    finally:
        batched_robots.register(previous)
    assert executor.tasks[0][-1] is _refusing_factory
    assert raised.value.args[0] == ("posture_leg", 2, 0, ["perturbation", "sensor_noise"])
    with pytest.raises(_Refused):     # a worker uses the task's factory, not its own registry
        evaluate_chunk(executor.tasks[0])


def test_no_registered_robot_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(batched_robots, "_factory", None)
    with pytest.raises(ValueError, match="plant driven: no batched robot is registered"):
        batched_robots.registered()
    with pytest.raises(TypeError, match="expected a callable"):
        batched_robots.register("hil.robot.twin.Twin")
