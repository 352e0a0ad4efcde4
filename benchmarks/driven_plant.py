"""The driven posture plant (controllers.driven on the twin): cost per robot-step and the reality gap.

    python benchmarks/driven_plant.py [--quick] [--sets 20] [--episode-s 20] [--hil-sets 3]

1. Cost, side by side in one run: the ideal batched plant (sim.posture, numba), the driven plant
   (the batched twin of posture_leg, hil.robot.twin) at n = 1, 100, 400, a CTRNN of 8 neurons at
   n = 400 (the rest of an evaluation), and the full HIL (`hil run` path, n = 1) per simulated ms.
   CPU seconds (time.process_time), best of several repeats: the machine is shared.
2. The bundled champion (controllers/champions/posture_ctrnn.json) on the held-out perturbation sets of
   its run (seed 2, stream 2): time up (s, capped at the episode) in the ideal plant, the ideal
   plant with the champion's own sensor path (delay, noise, quantization), the driven plant, and
   on ``--hil-sets`` of them the full HIL over the simulated CAN bus.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np


def _best(fn, repeats: int, inner: int) -> float:
    fn()
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(inner):
            fn()
        best = min(best, (time.process_time() - t0) / inner)
    return best


def cost(quick: bool) -> dict:
    from controllers.genome import CtrnnArch
    from hil.robot.twin import Twin
    from sim.posture import PosturePlant
    rows = {}
    reps, inner = (3, 10) if quick else (7, 30)
    for n in (1, 100, 400):
        tau = np.tile([0.0, -6.81], (n, 1))
        ideal = PosturePlant(n=n, seed=1, backend="numba")
        twin = Twin("posture_leg", n, 1)
        twin.start()

        def twin_tick(twin=twin, tau=tau):
            twin.setpoints(0, 0, "TORQUE", tau[:, ::-1], fields=("AnklePitch_Torque", "AnkleRoll_Torque"))
            twin.step()
            twin.corners_n(0)
        row = {"ideal_us": _best(lambda: ideal.step(tau), reps, inner) / n * 1e6,
               "driven_us": _best(twin_tick, reps, inner) / n * 1e6}
        if n == 400:
            arch = CtrnnArch(n_neurons=8)
            ctl = arch.controller(arch.random(np.random.default_rng(0), n))
            ctl.reset(n)
            f = np.full((n, 4), 15.0)
            row["ctrnn8_us"] = _best(lambda: ctl.step(f, 1e-3), reps, inner) / n * 1e6
        rows[n] = row
    rows["hil_us_per_ms"] = hil_cost(0.3 if quick else 1.0)
    return rows


def hil_cost(duration_s: float) -> float:
    """CPU per simulated ms of the full HIL with a scripted TORQUE Brain (tests' harness)."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "integration"))
    from _driven_hil import run_hil
    pert = np.zeros(8)
    run_hil(lambda k, f: (0.0, -6.81), pert, 20)
    t0 = time.process_time()
    steps = int(round(duration_s * 1000))
    run_hil(lambda k, f: (0.0, -6.81), pert, steps)
    return (time.process_time() - t0) / steps * 1e6


def champion_gap(n_sets: int, episode_s: float, hil_sets: int) -> dict:
    from controllers.champion import bundled_champion_path, load_controller
    from controllers.driven import run_episodes_driven
    from controllers.evaluate import run_episodes_numpy
    from controllers.evolution import HELDOUT_STREAM
    from controllers.fitness import EpisodeConfig, draw_perturbations
    from sim.posture import PostureParams
    params = PostureParams()
    path = bundled_champion_path()
    controller, doc = load_controller(path)
    seed = int(doc.get("seed", 2)) if isinstance(doc.get("seed"), int) else 2
    sets = draw_perturbations(np.random.default_rng([seed, HELDOUT_STREAM]), n_sets, params)

    def many():
        controller.reset(None)
        return controller.select(np.zeros(n_sets, dtype=np.int64))

    ep = doc.get("episode", {})
    plain = EpisodeConfig(episode_s=episode_s, engine="numpy")
    own = EpisodeConfig(episode_s=episode_s, engine="numpy",
                        input_delay_steps=int(ep.get("input_delay_steps", 0)),
                        force_noise_n=float(ep.get("force_noise_n", 0.0)),
                        force_quantum_n=float(ep.get("force_quantum_n", 0.0)))
    out = {"champion": str(path), "command": doc.get("command"), "sets": n_sets, "episode_s": episode_s}
    for name, cfg in (("ideal", plain), ("ideal_with_sensor_path", own)):
        score, fall, _ = run_episodes_numpy(many(), sets, params, cfg)
        out[name] = _summary(score, fall, episode_s)
    t0 = time.process_time()
    score, fall, steps = run_episodes_driven(many(), sets, params, plain, seed=0)
    out["driven"] = _summary(score, fall, episode_s)
    out["driven"]["cpu_s"] = time.process_time() - t0
    if hil_sets:
        sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "integration"))
        from _driven_hil import run_hil_controller
        ups = []
        for k in range(min(hil_sets, n_sets)):
            ctl, _ = load_controller(path)
            ups.append(run_hil_controller(ctl, sets[k], episode_s))
        out["hil_first_sets_time_up_s"] = ups
        out["driven_first_sets_time_up_s"] = out["driven"]["time_up_s"][:len(ups)]
    return out


def evolve_quick(generations: int, population: int, episode_s: float, n_sets: int,
                 hil_sets: int, seed: int, out_path: str | None) -> dict:
    """A GA run (controllers.ga, tournament 3, generational) scored on the driven plant
    (``evaluate_driven``), then its champion on the held-out sets: ideal, driven, full HIL."""
    from controllers.driven import evaluate_driven, run_episodes_driven
    from controllers.evaluate import run_episodes_numpy
    from controllers.evolution import HELDOUT_STREAM, TRAIN_STREAM
    from controllers.fitness import EpisodeConfig, draw_perturbations
    from controllers.ga import GaConfig, next_generation
    from controllers.genome import make_arch
    from sim.posture import PostureParams
    params = PostureParams()
    arch = make_arch("ctrnn", n_neurons=8, inputs="rest")
    ga = GaConfig(population=population, generations=generations, tournament_size=3, elitism=0)
    episode = EpisodeConfig(episode_s=episode_s, n_train_sets=4, engine="numpy")
    train = draw_perturbations(np.random.default_rng([seed, TRAIN_STREAM]), 4, params)
    rng = np.random.default_rng(seed)
    pop = arch.random(rng, population)
    best_fit, best_genome, history = -1.0, None, []
    t0 = time.process_time()
    steps = 0
    for g in range(generations):
        res = evaluate_driven(arch, pop, train, episode, params, seed=seed)
        fit = res.fitness
        steps += res.robot_steps
        i = int(np.argmax(fit))
        if fit[i] > best_fit:
            best_fit, best_genome = float(fit[i]), pop[i].copy()
        history.append(round(float(fit[i]), 4))
        print(f"generation {g + 1}/{generations}: best {fit[i]:.4f} mean {fit.mean():.4f} "
              f"best time up {np.minimum(res.fall_time_s[i], episode_s).mean():.2f} s "
              f"cpu {time.process_time() - t0:.0f} s", file=sys.stderr, flush=True)
        pop = next_generation(pop, fit, rng, ga, arch)
    cpu = time.process_time() - t0
    if out_path:
        np.save(out_path, best_genome)
    sets = draw_perturbations(np.random.default_rng([seed, HELDOUT_STREAM]), n_sets, params)
    one = best_genome[None]
    out = {"generations": generations, "population": population, "episode_s": episode_s,
           "seed": seed, "train_best_history": history, "evolution_cpu_s": round(cpu, 1),
           "evolution_robot_steps": steps, "best_train_fitness": best_fit}
    plain = EpisodeConfig(episode_s=episode_s, engine="numpy")
    score, fall, _ = run_episodes_numpy(arch.controller(np.repeat(one, n_sets, axis=0)), sets, params, plain)
    out["ideal"] = _summary(score, fall, episode_s)
    score, fall, _ = run_episodes_driven(arch.controller(np.repeat(one, n_sets, axis=0)), sets, params,
                                         plain, seed=0)
    out["driven"] = _summary(score, fall, episode_s)
    if hil_sets:
        sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "integration"))
        from _driven_hil import run_hil_controller
        out["hil_first_sets_time_up_s"] = [run_hil_controller(arch.controller(one), sets[k], episode_s)
                                           for k in range(min(hil_sets, n_sets))]
    return out


def _summary(score, fall, episode_s) -> dict:
    up = np.minimum(fall, episode_s)
    return {"time_up_s": [round(float(x), 3) for x in up], "mean_time_up_s": round(float(up.mean()), 3),
            "median_time_up_s": round(float(np.median(up)), 3),
            "survived": int(np.isinf(fall).sum()), "mean_score": round(float(score.mean()), 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sets", type=int, default=20)
    ap.add_argument("--episode-s", type=float, default=20.0)
    ap.add_argument("--hil-sets", type=int, default=3)
    ap.add_argument("--skip-cost", action="store_true")
    ap.add_argument("--skip-gap", action="store_true")
    ap.add_argument("--evolve-generations", type=int, default=0,
                    help="also evolve a CTRNN-8 on the driven plant for this many generations")
    ap.add_argument("--evolve-population", type=int, default=100)
    ap.add_argument("--evolve-seed", type=int, default=11)
    ap.add_argument("--evolve-out", default=None, help="save the evolved champion genome (.npy)")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, load {os.getloadavg()[0]:.2f}")
    if not args.skip_cost:
        c = cost(args.quick)
        print("cost per robot-step (CPU us, best of repeats):")
        for n in (1, 100, 400):
            r = c[n]
            extra = "".join(f"  {k} {v:.3f}" for k, v in r.items() if k not in ("ideal_us", "driven_us"))
            print(f"  n={n:4d}: ideal {r['ideal_us']:.3f}  driven(twin) {r['driven_us']:.3f}  "
                  f"ratio {r['driven_us'] / r['ideal_us']:.1f}x{extra}")
        r = c[400]
        print(f"  full HIL, n=1: {c['hil_us_per_ms']:.1f} us per simulated ms "
              f"= {c['hil_us_per_ms'] / r['driven_us']:.0f}x the driven plant at n=400")
        per = r["driven_us"] + r["ctrnn8_us"]
        worst = 100 * 100 * 4 * 20_000
        print(f"  100 gen x 100 pop x 4 sets x 20 s = {worst:.1e} robot-steps if none falls: "
              f"<= {worst * per * 1e-6 / 60:.0f} CPU min at {per:.2f} us (plant + CTRNN-8)")
    if not args.skip_gap:
        g = champion_gap(args.sets, args.episode_s, args.hil_sets)
        print(json.dumps(g))
    if args.evolve_generations:
        e = evolve_quick(args.evolve_generations, args.evolve_population, args.episode_s, args.sets,
                         args.hil_sets, args.evolve_seed, args.evolve_out)
        print(json.dumps(e))


if __name__ == "__main__":
    main()
