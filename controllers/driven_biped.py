"""Evolution on the driven biped: a posture-shaped network on each foot of a biped robot file's
batched twin (e.g. biped15 on MuJoCo, one model per robot), the firmware, drive and sensor
kernels the HIL runs (``controllers.batched_robots``).

The task. The Brain holds every joint in POSITION at the plant's standing pose, in the per-pair
Setpoint frames the robot sends (the twin's ``position_pairs``, as ``hil.robot.wiring.
position_setpoint_frames``), at the robot file's cycle of its ankle Setpoint frames (biped15:
5 ms, the DBC's Brain loop). On each foot one network of the evolved genome (the paper's 4
corner forces -> 2 outputs, ``controllers.networks``) reads that foot's Corners frame and moves
its ankle pair: outputs (tau_x, tau_y) -> (roll, pitch) offsets from the pose, ``ANKLE_OFFSET_DEG
_PER_OUTPUT`` degrees per output unit (the net's 10-unit full scale: +-5 degrees). The right foot
is seen mirrored onto the left (corner signals ``...Left`` <-> ``...Right`` swapped, roll offset
negated), so one genome is one left-right symmetric controller. Offsets in POSITION rather than
TORQUE: the pair frames of a biped's traffic carry one mode per pair, and the ankle pair in
TORQUE would leave the ankles without the firmware's position loop the standing pose rests on.

The networks step on every plant tick (1 ms, within the CTRNN's dt <= 0.2 tau_min) on the last
Corners frame received (a frame per Setpoint cycle); their outputs go out with the next Setpoint
frames and act one tick later, as the twin's transport has it.

Disturbance: perturbation set k (eq. 4-5, ``sim.posture.dynamics.perturbation_torques``) pushes
the trunk horizontally, ``TRUNK_PUSH_N_PER_NM`` newtons per newton-metre of the posture task's
torque (about y -> along +x, about x -> along -y), so every set is a different episode.

Fitness (``controllers.fitness.upright_increment``): the integral over the time the robot is up (the
plant's latched fall: pelvis height or trunk tilt, ``sim.biped.BipedParams``) of
``d_ref / (d_ref + trunk tilt)``, over the episode length: the fraction of the episode it stayed
up times its mean posture term.
"""
from __future__ import annotations

import numpy as np

from controllers.fitness import record_falls, upright_increment
from sim.posture.dynamics import perturbation_torques

ANKLE_OFFSET_DEG_PER_OUTPUT = 0.5
TRUNK_PUSH_N_PER_NM = 25.0     # the hold alone falls in 2 of the 4 training sets of seed 0 (docs/reproduction.md)
REST_SETTLE_S = 0.5          # the standing hold before the rest corner forces are read
PLANT_KIND = "biped"


def _swap_sides(name: str) -> str:
    return name.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")


class BipedTask:
    """The frames and signals of the task on one twin, all taken from the twin."""

    def __init__(self, twin) -> None:
        self.twin = twin
        feet = twin.feet()
        if len(feet) != 2:
            raise ValueError(f"robot {twin.spec.name}: the biped task needs two feet with load cells, "
                             f"got {len(feet)}")
        self.pairs = twin.position_pairs()
        pose_deg = np.degrees(twin.plant.stand_pose_rad)
        self.hold = [pose_deg[[twin.plant.joint_index(j) for j in joints]] for _m, _p, _f, joints, _name in self.pairs]
        self.ankles = []           # per foot: (index into pairs, column of roll, column of pitch)
        self.corner_order = []     # per foot: columns of corners_n in the left foot's order
        reference = feet[0][2]
        for side, (mcu, _foot, names) in enumerate(feet):
            mapped = names if side == 0 else tuple(_swap_sides(n) for n in names)
            self.corner_order.append([mapped.index(n) for n in reference])
            self.ankles.append(self._ankle_pair(mcu))
        self.mcus = [mcu for mcu, _f, _n in feet]
        cycle_ms = max(twin.spec.traffic_ms.get(self.pairs[i][4], 0.0) for i, _r, _p in self.ankles)
        period_ms = twin.layout.period_ns * 1e-6
        self.every = max(1, int(round(cycle_ms / period_ms)))

    def _ankle_pair(self, mcu: int) -> tuple[int, int, int]:
        for i, (m, _pair, _fields, joints, _name) in enumerate(self.pairs):
            if m != mcu:
                continue
            roll = [c for c, j in enumerate(joints) if j.endswith("ankle_roll")]
            pitch = [c for c, j in enumerate(joints) if j.endswith("ankle_pitch")]
            if roll and pitch:
                return i, roll[0], pitch[0]
        raise ValueError(f"robot {self.twin.spec.name}: MCU {mcu}'s foot has no ankle roll/pitch pair frame")

    def corners(self) -> np.ndarray:
        """(2 n, 4) network inputs: row 2 r the left foot of robot r, 2 r + 1 its right foot mirrored."""
        n = self.twin.n
        out = np.empty((2 * n, 4))
        for side, mcu in enumerate(self.mcus):
            out[side::2] = self.twin.corners_n(mcu)[:, self.corner_order[side]]
        return out

    def send(self, outputs: np.ndarray | None) -> None:
        """The hold frames, the ankle pairs offset by the networks' (2 n, 2) outputs (or none)."""
        twin, n = self.twin, self.twin.n
        values = [np.broadcast_to(h, (n, h.size)).copy() for h in self.hold]
        if outputs is not None:
            for side, (i, roll, pitch) in enumerate(self.ankles):
                o = outputs[side::2] * ANKLE_OFFSET_DEG_PER_OUTPUT
                values[i][:, roll] += -o[:, 0] if side else o[:, 0]
                values[i][:, pitch] += o[:, 1]
        for (mcu, pair, fields, _j, _name), v in zip(self.pairs, values):
            twin.setpoints(mcu, pair, "POSITION", v, fields=fields)


def run_episodes_biped(arch, genomes_per_robot: np.ndarray, perturbations: np.ndarray, episode,
                       robot_factory, seed: int = 0, sensor_noise: bool = True):
    """One genome per robot (``genomes_per_robot`` (n, L), ``perturbations`` (n, 8)) on the twin of
    ``episode.robot``. Returns ``(score (n,), fall_time_s (n,), robot_steps)``."""
    pert = np.ascontiguousarray(perturbations, dtype=float)
    n = pert.shape[0]
    twin = robot_factory(episode.robot, n, seed, sensor_noise=sensor_noise)
    task = BipedTask(twin)
    controller = arch.controller(np.repeat(genomes_per_robot, 2, axis=0))   # one net per foot
    controller.reset(2 * n)
    dt = twin.spec.plant.step_us * 1e-6
    d_ref = np.radians(episode.deviation_ref_deg)
    ids = np.arange(n)
    up = np.ones(n, bool)
    score = np.zeros(n)
    fall_time = np.full(n, np.inf)
    robot_steps = 0
    reading = None
    push = np.zeros((n, 3))
    twin.start()
    for s in range(int(round(episode.episode_s / dt))):
        eps = perturbation_torques(pert, s * dt)
        push[:, 0], push[:, 1] = TRUNK_PUSH_N_PER_NM * eps[:, 1], -TRUNK_PUSH_N_PER_NM * eps[:, 0]
        twin.plant.set_trunk_force_n(push)
        twin.step()
        robot_steps += int(up.sum())
        if s % task.every == 0:
            reading = task.corners()
        out = controller.step(reading, dt)
        if s % task.every == 0:
            task.send(out)
        fallen = twin.plant.fallen
        live = up & ~fallen
        score[ids[live]] += upright_increment(twin.plant.trunk_tilt_rad[live], d_ref, dt)
        up, keep, done = record_falls(up, fallen, ids, fall_time, (s + 1) * dt)
        if done:
            break
        if keep is not None:
            feet = np.stack([2 * keep, 2 * keep + 1], axis=1).ravel()
            twin.select(keep)
            controller = controller.select(feet)
            reading = reading[feet]
            ids, up, pert, push = ids[keep], up[keep], pert[keep], push[keep]
    return score / episode.episode_s, fall_time, robot_steps


def rest_corner_forces_n(robot: str, robot_factory) -> tuple:
    """The (4,) corner forces of the robot standing on its hold, without sensor noise, after
    ``REST_SETTLE_S``: the mean of its left foot and its mirrored right (the ``--inputs rest``
    offsets of the biped task)."""
    twin = robot_factory(robot, 1, 0, sensor_noise=False)
    task = BipedTask(twin)
    twin.start()
    dt = twin.spec.plant.step_us * 1e-6
    for s in range(int(round(REST_SETTLE_S / dt))):
        twin.step()
        if s % task.every == 0:
            task.send(None)
    return tuple(float(v) for v in task.corners().mean(axis=0))
