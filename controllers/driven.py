"""Evolution on the driven plant: controllers scored on the batched twin of a posture robot file
(the bench's ``hil.robot.twin.Twin``, registered in ``controllers.batched_robots``), the same
firmware, drive and sensor kernels the HIL runs.

Each episode steps a twin of ``n`` robots as ``hil run`` steps its robot and Brain
(hil.brain.runtime): the MCU boots at tick 0 and the Brain's NMT START arrives in its period;
the controller steps on each Corners frame (tick k's, at the DBC's 0.02 N) and its (tau_x,
tau_y) go out in a TORQUE ``Setpoint0`` (ankle pitch = tau_y, ankle roll = tau_x, packed at the
DBC's 0.002 Nm and limited to its span) that acts at tick k + 1. A controller that also reads the
ankle pots gets them from the JointState0 frame, which follows the Corners frame it steps on, so
one tick older; it skips the boot Corners frame (no JointState yet) and its first setpoint acts at
tick 2. The fitness integrand is ``controllers.evaluate``'s.

Robots that fall stay in the twin (frozen by the plant) until a quarter of the batch has fallen;
then the batch is cut down to those still up. The noise a robot meets depends on its place in the
batch (one Generator per twin, seeded by ``seed``): the same seed and batch give the same result.
"""
from __future__ import annotations

import numpy as np

from controllers import batched_robots
from controllers.driven_biped import PLANT_KIND as BIPED_KIND, run_episodes_biped
from controllers.fitness import EpisodeResult, deviation_rad, record_falls
from sim.posture import PostureParams

ANKLE_FIELDS = ("AnkleRoll_Position", "AnklePitch_Position")     # (about x, about y), JointState0
TORQUE_FIELDS = ("AnklePitch_Torque", "AnkleRoll_Torque")        # Setpoint0 TORQUE: (tau_y, tau_x)


def run_episodes_driven(controller, perturbations: np.ndarray, params, episode, seed: int = 0,
                        robot="posture_leg", sensor_noise: bool = True,
                        robot_factory=None) -> tuple[np.ndarray, np.ndarray, int]:
    """``controllers.evaluate.run_episodes_numpy`` on the twin of ``robot``: one network per robot
    (``n = len(perturbations)``), the same fitness integrand; ``seed`` and ``sensor_noise`` as
    the twin's. Returns ``(score (n,), fall_time_s (n,), robot_steps)`` (robot steps: steps of
    robots still up). ``robot_factory`` builds the batch (default: the registered one,
    ``controllers.batched_robots``)."""
    if episode.sensor_model:
        raise ValueError("episode: the driven plant has its own sensor path; input_delay_steps, "
                         "force_noise_n and force_quantum_n must be 0")
    pert = np.ascontiguousarray(perturbations, dtype=float)
    if pert.ndim != 2 or pert.shape[1] != 8:
        raise ValueError(f"perturbations: expected shape (n, 8), got {pert.shape}")
    n = pert.shape[0]
    factory = batched_robots.registered() if robot_factory is None else robot_factory
    twin = factory(robot, n, seed, perturbation=pert, sensor_noise=sensor_noise)
    if params != twin.plant.params:
        raise ValueError(f"params: the driven plant's posture model is robot {twin.spec.name}'s "
                         f"(PostureParams(dt_s={twin.plant.params.dt_s})), not the one given")
    dt = params.dt_s
    d_ref = np.radians(episode.deviation_ref_deg)
    target = params.target_leg_angles_rad
    controller.reset(n)
    ids = np.arange(n)               # robot of each batch row
    up = np.ones(n, bool)            # batch rows still up
    score = np.zeros(n)
    fall_time = np.full(n, np.inf)
    robot_steps = 0
    ankle = getattr(controller, "n_inputs", 4) == 6     # forces + ankle pots (champion schema 2)
    ankle_prev = None
    twin.start()
    for s in range(episode.steps(params)):
        if s > 0:        # the controller on tick s - 1's frames; its setpoint acts at tick s
            forces = twin.corners_n(0)
            if not ankle:
                x = forces
            elif ankle_prev is not None:
                x = np.hstack([forces, ankle_prev])
            else:
                x = None             # the boot Corners frame: no JointState yet
            if ankle:
                ankle_prev = np.radians(twin.joint_positions_deg(0, 0, ANKLE_FIELDS))
            if x is not None:
                out = controller.step(x, dt)
                twin.setpoints(0, 0, "TORQUE", out[:, ::-1], fields=TORQUE_FIELDS)
        twin.step()
        robot_steps += int(up.sum())
        fallen = twin.plant.fallen
        live = up & ~fallen
        score[ids[live]] += dt * d_ref / (d_ref + deviation_rad(twin.plant.state[live, 3:5], target))
        up, keep, done = record_falls(up, fallen, ids, fall_time, (s + 1) * dt)
        if done:
            break
        if keep is not None:
            twin.select(keep)
            controller = controller.select(keep)
            ids, up = ids[keep], up[keep]
            if ankle_prev is not None:
                ankle_prev = ankle_prev[keep]
    return score / episode.episode_s, fall_time, robot_steps


def driven_task(robot: str, robot_factory=None, arch=None) -> str:
    """The task the GA evolves ``robot`` on: the plant kind of its robot file ("posture": this
    module's, "biped": ``controllers.driven_biped``), read through the factory's ``spec`` (a factory
    without one batches posture robots only); a one-line error naming the robot when there is
    none, or when ``arch`` reads what that task does not give."""
    factory = batched_robots.registered() if robot_factory is None else robot_factory
    describe = getattr(factory, "spec", None)
    if describe is None:
        return "posture"
    spec = describe(robot)
    kind = spec.plant.kind
    if kind == "posture":
        return kind
    if kind != BIPED_KIND:
        raise ValueError(f"robot {spec.name}: the GA has no task for a {kind!r} plant (it has posture "
                         f"and {BIPED_KIND})")
    fd = sorted(name for name in spec.traffic_ms if name.endswith("_Setpoints"))
    if fd:
        raise ValueError(f"robot {spec.name}: the GA has no task for it: its traffic sends the CAN FD "
                         f"{fd[0]}, the biped task the per-pair Setpoint frames")
    if arch is not None and getattr(arch, "reads_ankle", False):
        raise ValueError(f"sensors: the biped task on robot {spec.name} reads the corner forces only "
                         "(--sensors forces)")
    return kind


def evaluate_driven(arch, genomes: np.ndarray, perturbations: np.ndarray, episode, params=None,
                    seed: int = 0, sensor_noise: bool = True, robot_factory=None):
    """Score genomes (P, L) on perturbation sets (K, 8) on the driven plant, robot ``i * K + k``
    = individual i on set k (as ``controllers.evaluate.evaluate_chunk``), on the task of
    ``episode.robot`` (``driven_task``). Returns an ``EpisodeResult``."""
    params = PostureParams() if params is None else params
    genomes = arch.validate(genomes)
    perturbations = np.asarray(perturbations, dtype=float)
    if perturbations.ndim != 2 or perturbations.shape[1] != 8:
        raise ValueError(f"perturbations: expected shape (K, 8), got {perturbations.shape}")
    p, k = genomes.shape[0], perturbations.shape[0]
    factory = batched_robots.registered() if robot_factory is None else robot_factory
    if driven_task(episode.robot, factory, arch) == "posture":
        controller = arch.controller(np.repeat(genomes, k, axis=0))
        score, fall, steps = run_episodes_driven(controller, np.tile(perturbations, (p, 1)), params,
                                                 episode, seed, robot=episode.robot,
                                                 sensor_noise=sensor_noise, robot_factory=factory)
    else:
        score, fall, steps = run_episodes_biped(arch, np.repeat(genomes, k, axis=0),
                                                np.tile(perturbations, (p, 1)), episode, factory,
                                                seed, sensor_noise=sensor_noise)
    return EpisodeResult(score.reshape(p, k), fall.reshape(p, k), steps)
