"""Scoring a population: batched episodes on the posture plant, behind an Executor seam.

Robot ``r = i * K + k`` is individual ``i`` on perturbation set ``k`` (K sets per individual), all
starting at rest in the 10 degree posture. Each simulated step: the controller reads the corner
forces, the plant (``sim.posture``, 1 ms semi-implicit Euler) advances with the controller's
torques plus the perturbation, and the fitness integrand (``controllers.fitness``) is added for
every robot still up. A robot that falls leaves the batch; the episode ends when all have fallen.
With ``EpisodeConfig.input_delay_steps / force_noise_n / force_quantum_n`` the controller reads
the forces through the HIL sensor path of ``controllers.sensor`` (late, noisy, quantized). A
controller that reads the ankle angles too (``n_inputs == 6``, ``sensors="forces+ankle"``) gets
``(forces (4), ankle angles (2))`` per robot, the angles through the same delay line and their own
noise and quantization (``EpisodeConfig.angle_noise_deg / angle_quantum_deg``).

Two engines compute the same thing (agreement ~1e-12, tested):
- ``numpy``: the controller objects of ``controllers.networks`` and ``sim.posture.dynamics.step_numpy``
  on arrays of the robots still up (compacted whenever some fall);
- ``fused``: one numba-compiled loop per architecture that steps the controller and calls the
  plant's ``sim.posture.kernel.posture_step_inplace`` in the same compiled code.

``evaluate_population(executor, ...)`` cuts the population into fixed chunks of
``EpisodeConfig.chunk_size`` individuals, submits ``evaluate_chunk`` for each to a
``concurrent.futures.Executor`` (``InlineExecutor`` in-process by default, a process pool, or a
Dask client's executor) and joins the results in order. Chunking never depends on the executor,
so every executor gives the same numbers bit for bit.
"""
from __future__ import annotations

from concurrent.futures import Executor, Future

import numpy as np

from controllers import batched_robots
from controllers.driven import evaluate_driven
from controllers.fitness import EpisodeConfig, EpisodeResult, deviation_rad, initial_state
from controllers.genome import CtrnnArch, FfnnArch, arch_from_spec
from controllers.sensor import measure_angles_numpy, measure_numpy, noise_keys
from sim.posture import PostureParams
from sim.posture import dynamics


def run_episodes_numpy(controller, perturbations: np.ndarray, params: PostureParams,
                       episode: EpisodeConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """Plain numpy episodes for ``controller`` with one network per robot (``n = len(perturbations)``).

    Returns ``(score (n,), fall_time_s (n,), robot_steps)``.
    """
    n = perturbations.shape[0]
    kp = params.kernel_params
    dt = params.dt_s
    d_ref = np.radians(episode.deviation_ref_deg)
    target = params.target_leg_angles_rad
    controller.reset(n)
    state = initial_state(n, params)
    pert = np.ascontiguousarray(perturbations, dtype=float)
    forces = dynamics.corner_forces(state, kp)
    ids = np.arange(n)
    score = np.zeros(n)
    fall_time = np.full(n, np.inf)
    robot_steps = 0
    # the sensor path (controllers.sensor): delay line of readings, noise keys per perturbation set
    keys = noise_keys(pert)
    delay = episode.input_delay_steps
    ankle = getattr(controller, "n_inputs", 4) > 4

    def measured(step, force_noise_n, angle_noise_rad):
        f = measure_numpy(forces, keys, step, force_noise_n, episode.force_quantum_n)
        if not ankle:
            return f
        q = measure_angles_numpy(state[:, 3:5] - state[:, 1:3], keys, step, angle_noise_rad,
                                 episode.angle_quantum_rad)
        return np.concatenate([f, q], axis=1)

    hist = np.repeat(measured(0, 0.0, 0.0)[:, None, :], delay, axis=1)
    for s in range(episode.steps(params)):
        reading = forces
        if ankle and not episode.sensor_model:
            reading = np.concatenate([forces, state[:, 3:5] - state[:, 1:3]], axis=1)
        if episode.sensor_model:
            reading = measured(s, episode.force_noise_n, episode.angle_noise_rad)
            if delay:
                slot = s % delay
                reading, hist[:, slot] = hist[:, slot].copy(), reading
        torques = controller.step(reading, dt)
        fallen = np.zeros(ids.size, dtype=bool)
        dynamics.step_numpy(state, torques, pert, kp, s * dt, fallen, forces)
        robot_steps += ids.size
        up = ~fallen
        score[ids[up]] += dt * d_ref / (d_ref + deviation_rad(state[up, 3:5], target))
        if fallen.any():
            fall_time[ids[fallen]] = (s + 1) * dt
            ids, state, pert, forces = ids[up], state[up], pert[up], forces[up]
            keys, hist = keys[up], hist[up]
            if ids.size == 0:
                break
            controller = controller.select(np.flatnonzero(up))
    return score / episode.episode_s, fall_time, robot_steps


def evaluate_chunk(task: tuple) -> EpisodeResult:
    """Score one chunk: ``task = (arch_spec, genomes (p, L), perturbations (K, 8), episode dict,
    PostureParams, the driven plant's robot factory or None)``. A module-level function so process
    pools and Dask can ship it."""
    arch_spec, genomes, perturbations, episode_dict, params, robot_factory = task
    arch = arch_from_spec(arch_spec)
    episode = EpisodeConfig(**episode_dict)
    genomes = np.asarray(genomes, dtype=float)
    p, k = genomes.shape[0], perturbations.shape[0]
    pert = np.tile(perturbations, (p, 1))  # robot i*K + k gets set k
    if episode.plant == "driven":
        return evaluate_driven(arch, genomes, perturbations, episode, params, robot_factory=robot_factory)
    if episode.engine == "numpy":
        controller = arch.controller(np.repeat(genomes, k, axis=0))
        score, fall, steps = run_episodes_numpy(controller, pert, params, episode)
    else:
        from controllers import fused
        score, fall, steps = fused.run_episodes(arch, genomes, k, pert, params, episode)
    return EpisodeResult(score.reshape(p, k), fall.reshape(p, k), steps)


class InlineExecutor(Executor):
    """The default executor: runs each task at once in the calling thread."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future, as executors do
            future.set_exception(exc)
        return future


def evaluate_population(executor: Executor, arch: FfnnArch | CtrnnArch, genomes: np.ndarray,
                        perturbations: np.ndarray, episode: EpisodeConfig,
                        params: PostureParams | None = None) -> EpisodeResult:
    """Score every genome on every perturbation set through ``executor`` (see the module doc)."""
    params = PostureParams() if params is None else params
    pop = arch.validate(genomes)
    perturbations = np.asarray(perturbations, dtype=float)
    if perturbations.ndim != 2 or perturbations.shape[1] != dynamics.PERTURBATION_SIZE:
        raise ValueError(f"perturbations: expected shape (K, 8), got {perturbations.shape}")
    size = episode.chunk_size
    # the driven plant's robots: the registered factory travels with each task, so a worker
    # process builds the same batch without importing the bench itself
    robot_factory = batched_robots.registered() if episode.plant == "driven" else None
    tasks = [(arch.spec(), pop[i:i + size], perturbations, episode.to_dict(), params, robot_factory)
             for i in range(0, pop.shape[0], size)]
    futures = [executor.submit(evaluate_chunk, task) for task in tasks]
    parts = [f.result() for f in futures]
    return EpisodeResult(np.concatenate([r.score for r in parts]),
                         np.concatenate([r.fall_time_s for r in parts]),
                         sum(r.robot_steps for r in parts))
