"""Evaluation throughput of the posture GA, side by side in one run, and the time of a full run.

1. Robot-steps per second for the same CTRNN population on the same perturbation sets:
   a per-individual pure-Python loop (controller in plain Python, the plant's per-robot
   ``posture_step_inplace.py_func``), the numpy batched engine and the fused numba engine.
   The horizon is short enough that no robot falls, so all three simulate the same robot-steps.
2. A CTRNN run of population 100 x 100 generations x 20 s episodes (4 perturbation sets each),
   timed for real with the fused engine on one core, and the worst case (no robot ever falls)
   extrapolated from the measured fused throughput.

    python benchmarks/evolve_eval.py [--quick]
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np

from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.evolution import RunSettings, run_evolution
from controllers.fitness import EpisodeConfig, draw_perturbations, initial_state
from controllers.ga import GaConfig
from controllers.genome import make_arch
from sim.posture import PostureParams, dynamics
from sim.posture.kernel import posture_step_inplace


def python_loop(arch, genomes, pert_sets, params, episode) -> tuple[np.ndarray, int]:
    """One individual and one perturbation set at a time, every equation in plain Python."""
    p = arch.decode(genomes)
    kp = params.kernel_params
    dt = params.dt_s
    steps = episode.steps(params)
    d_ref = math.radians(episode.deviation_ref_deg)
    ta, tb = params.target_leg_angles_rad
    n = p.n_neurons_max
    off = p.offsets_n.tolist()
    scores = np.zeros((genomes.shape[0], pert_sets.shape[0]))
    robot_steps = 0
    step_one = posture_step_inplace.py_func
    for i in range(genomes.shape[0]):
        w = p.masked_weights[i].tolist()
        bias = p.biases[i].tolist()
        alpha = (-np.expm1(-dt / p.taus_s[i]) * p.active[i]).tolist()
        gain = float(p.gains[i])
        for k in range(pert_sets.shape[0]):
            state = initial_state(1, params)
            pert = pert_sets[k:k + 1].copy()
            forces = dynamics.corner_forces(state, kp)
            fallen = np.zeros(1, dtype=bool)
            torques = np.zeros((1, 2))
            x = [0.0] * n
            score = 0.0
            for s in range(steps):
                f = forces[0].tolist()
                new = []
                for a in range(n):
                    z = sum(x[j] * w[a][j] for j in range(n)) + bias[a]
                    if a < 4:
                        z += (f[a] - off[a]) / p.force_ref_n
                    new.append(x[a] + alpha[a] * (math.tanh(gain * z) - x[a]))
                x = new
                torques[0, 0] = p.torque_scale_nm * x[4]
                torques[0, 1] = p.torque_scale_nm * x[5]
                step_one(state, torques, pert, kp, s * dt, fallen, forces)
                robot_steps += 1
                if fallen[0]:
                    break
                score += dt * d_ref / (d_ref + math.hypot(state[0, 3] - ta, state[0, 4] - tb))
            scores[i, k] = score / episode.episode_s
    return scores, robot_steps


def throughput(quick: bool) -> dict:
    params = PostureParams()
    arch = make_arch("ctrnn", inputs="rest")   # hil evolve's default CTRNN (8 neurons)
    n_ind, n_sets = (25, 4) if quick else (100, 4)
    genomes = arch.random(np.random.default_rng(0), n_ind)
    # random nets whose output neurons hold the static torque (0, -6.81 Nm) whatever the hidden
    # and input neurons do (no weights into neurons 4, 5): nobody falls within the horizon
    nn = arch.n_neurons
    genomes[:, 4 * nn:6 * nn] = 0.0                      # weights into neurons 4 and 5
    genomes[:, nn * nn + 2 * nn] = 0.0                   # gain b = 1
    genomes[:, nn * nn + 4] = 0.0                        # bias of neuron 4: tau_x = 0
    genomes[:, nn * nn + 5] = math.atanh(-0.681) / 8.0   # bias of neuron 5: tau_y -> -6.81 Nm
    genomes[:, nn * nn + nn + 4:nn * nn + nn + 6] = -1.0  # their time constants at 5 ms
    pert = draw_perturbations(np.random.default_rng(1), n_sets, params)
    horizon = 0.1  # no robot of this population falls this early
    out = {}
    for engine in ("numpy", "fused"):
        ep = EpisodeConfig(episode_s=horizon, engine=engine, chunk_size=n_ind)
        evaluate_population(InlineExecutor(), arch, genomes[:2], pert, ep, params)  # warm-up / JIT
        t0 = time.perf_counter()
        res = evaluate_population(InlineExecutor(), arch, genomes, pert, ep, params)
        out[engine] = (res.robot_steps / (time.perf_counter() - t0), res)
    n_py = max(2, n_ind // 10)
    ep = EpisodeConfig(episode_s=horizon)
    t0 = time.perf_counter()
    py_scores, py_steps = python_loop(arch, genomes[:n_py], pert, params, ep)
    py_rate = py_steps / (time.perf_counter() - t0)
    assert out["fused"][1].robot_steps == n_ind * n_sets * round(horizon / params.dt_s), "a robot fell"
    np.testing.assert_allclose(py_scores, out["fused"][1].score[:n_py], rtol=1e-9)
    return {"robots": n_ind * n_sets, "python": py_rate, "numpy": out["numpy"][0], "fused": out["fused"][0]}


def full_run(quick: bool) -> dict:
    pop, gens = (100, 10) if quick else (100, 100)
    settings = RunSettings(arch_spec=make_arch("ctrnn", inputs="rest").spec(),
                           ga=GaConfig(population=pop, generations=gens),
                           episode=EpisodeConfig(episode_s=20.0, n_train_sets=4), seed=1)
    t0 = time.perf_counter()
    result = run_evolution(settings)
    elapsed = time.perf_counter() - t0
    steps = sum(row["robot_steps"] for row in result.state.history)
    return {"population": pop, "generations": gens, "elapsed_s": elapsed, "robot_steps": steps,
            "worst_case_robot_steps": pop * 4 * 20000 * gens,
            "best_fitness": result.state.best_fitness}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    args = parser.parse_args()
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}")
    t = throughput(args.quick)
    print(f"\nthroughput, CTRNN 8 neurons, {t['robots']} robots, 100 ms horizon (robot-steps/s):")
    for name in ("python", "numpy", "fused"):
        print(f"  {name:7s} {t[name]:12.0f}   {1e6 / t[name]:8.3f} us/robot-step   "
              f"x{t[name] / t['python']:7.1f} vs python")
    r = full_run(args.quick)
    worst = r["worst_case_robot_steps"] / t["fused"]
    print(f"\nCTRNN run population {r['population']} x {r['generations']} generations x 20 s episodes x 4 sets, "
          f"fused, one core:")
    print(f"  measured {r['elapsed_s']:.1f} s for {r['robot_steps']:.3e} robot-steps "
          f"(robots leave the batch when they fall; best fitness {r['best_fitness']:.4f})")
    print(f"  worst case (no robot ever falls, {r['worst_case_robot_steps']:.2e} robot-steps) at the "
          f"measured fused rate: {worst:.0f} s = {worst / 60:.1f} min")


if __name__ == "__main__":
    main()
