"""Real-time factor of the 15-DOF MuJoCo biped at a 1 ms step (goal: >= 20x real time).

Three loops side by side, each simulating the same stance for SIM_S seconds, best of REPEATS:
  raw mj_step      - MuJoCo alone (the floor under everything else),
  plant            - BipedPlant.step with the torques of a recorded PD run replayed open loop
                     (same contact configuration as standing, no controller cost),
  plant + PD       - BipedPlant.step with the joint-PD baseline computing torques in the loop.

    python benchmarks/biped_step.py
"""

from __future__ import annotations

import os
import platform
import time

import mujoco
import numpy as np

from sim.biped import BipedParams, BipedPlant, JointPDGains, pd_torques, standing_pose_rad

SIM_S = 5.0
REPEATS = 3


def _record_pd_torques(n: int) -> np.ndarray:
    plant, gains, target = BipedPlant(), JointPDGains(), standing_pose_rad()
    out = np.empty((n, 15))
    for i in range(n):
        out[i] = pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, target, gains)
        plant.step(out[i])
    return out


def _time_raw(torques: np.ndarray) -> float:
    plant = BipedPlant()
    m, d = plant._model, plant._data
    t0 = time.perf_counter()
    for tau in torques:
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


def _time_plant(torques: np.ndarray) -> float:
    plant = BipedPlant()
    t0 = time.perf_counter()
    for tau in torques:
        plant.step(tau)
    elapsed = time.perf_counter() - t0
    assert not plant.fallen
    return elapsed


def _time_plant_pd(n: int) -> float:
    plant, gains, target = BipedPlant(), JointPDGains(), standing_pose_rad()
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, target, gains))
    elapsed = time.perf_counter() - t0
    assert not plant.fallen
    return elapsed


def main() -> None:
    dt = BipedParams().dt_s
    n = int(round(SIM_S / dt))
    print(f"machine: {platform.platform()} | {platform.processor() or platform.machine()} | "
          f"{os.cpu_count()} CPUs | Python {platform.python_version()} | MuJoCo {mujoco.__version__}")
    print(f"step {dt * 1e3:g} ms, {SIM_S:g} s simulated per loop, best of {REPEATS}")
    torques = _record_pd_torques(n)
    rows = [("raw mj_step", min(_time_raw(torques) for _ in range(REPEATS))),
            ("plant (open-loop PD torques)", min(_time_plant(torques) for _ in range(REPEATS))),
            ("plant + PD in the loop", min(_time_plant_pd(n) for _ in range(REPEATS)))]
    raw = rows[0][1]
    print(f"{'loop':<30} {'us/step':>8} {'x real time':>12} {'cost / raw':>11}")
    for name, elapsed in rows:
        print(f"{name:<30} {elapsed / n * 1e6:8.1f} {SIM_S / elapsed:12.1f} {elapsed / raw:11.2f}")
    worst = SIM_S / rows[-1][1]
    print(f"goal >= 20x real time with PD in the loop: {'met' if worst >= 20 else 'NOT met'} ({worst:.1f}x)")


if __name__ == "__main__":
    main()
