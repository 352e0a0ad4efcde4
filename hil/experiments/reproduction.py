"""Tables and leg-angle plots for docs/reproduction.md from finished ``hil evolve`` runs.

    python -m hil.experiments.reproduction RUN_DIR [RUN_DIR ...] --png docs/reproduction_leg_angles.png [--json]

For every run directory (``champion.json`` from ``hil evolve``) it prints the champion's size,
training fitness and held-out results; then it simulates the best champion of each architecture
and the reference controllers on the same held-out perturbation set through the public
``PosturePlant`` and plots their leg angles (about x and y) against time. References: the
full-state LQR, the force-only LQG (``controllers.lqg``: Kalman filter on the four corner forces +
the LQR gain; the leg roll predicted open loop), the same LQG handed the true roll (a diagnostic),
both also through the HIL sensor path (2 ms late, 0.02 N quantization), an extended Kalman
filter on the exact nonlinear model (``controllers.ekf``), the constant static torque and
perturbation oracles.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from controllers import ekf, lqg, lqr
from controllers.champion import load_controller
from controllers.evaluate import run_episodes_numpy
from controllers.evolution import RunSettings, heldout_perturbations
from controllers.fitness import EpisodeConfig
from controllers.ga import GaConfig
from controllers.genome import arch_from_spec
from sim.posture import PostureParams, PosturePlant


def _settings(doc: dict) -> RunSettings:
    return RunSettings(arch_spec=doc["arch_spec"], ga=GaConfig(**doc["ga"]),
                       episode=EpisodeConfig(**doc["episode"]), seed=doc["seed"])


def leg_trace(controller, perturbation: np.ndarray, params: PostureParams, seconds: float):
    """(t_s, leg angles (steps, 2) in degrees, fall time or None) of one robot."""
    plant = PosturePlant(params, n=1, perturbation=perturbation[None, :])
    controller.reset(1)
    steps = int(round(seconds / params.dt_s))
    legs = np.full((steps, 2), np.nan)
    fall = None
    for s in range(steps):
        plant.step(controller.step(plant.corner_forces_n, params.dt_s))
        legs[s] = np.degrees(plant.leg_angles_rad[0])
        if plant.fallen[0]:
            fall = (s + 1) * params.dt_s
            break
    return np.arange(1, steps + 1) * params.dt_s, legs, fall


class FullStateLqr:
    """The LQR reference with the controller interface, reading the plant's state directly."""

    def __init__(self, plant_getter, params: PostureParams) -> None:
        self._k = lqr.lqr_gain(params)
        self._x0, self._u0 = lqr.operating_point(params)
        self._plant = plant_getter

    def reset(self, n: int) -> None:
        pass

    def step(self, corner_forces_n, dt_s):
        return self._u0 - (self._plant().state - self._x0) @ self._k.T


class StaticHold:
    """No feedback: the constant ankle torque that holds the rest posture (a baseline)."""

    def __init__(self, params: PostureParams) -> None:
        self._u0 = lqr.operating_point(params)[1]
        self._n = 1

    def reset(self, n: int) -> None:
        self._n = n

    def select(self, nets) -> "StaticHold":
        out = StaticHold.__new__(StaticHold)
        out._u0, out._n = self._u0, len(nets)
        return out

    def step(self, corner_forces_n, dt_s):
        return np.tile(self._u0, (self._n, 1))


def static_hold_heldout(params: PostureParams, sets: np.ndarray, episode_s: float) -> dict:
    score, fall, _ = run_episodes_numpy(StaticHold(params), sets, params, EpisodeConfig(episode_s=episode_s))
    return {"success_rate": float(np.isinf(fall).mean()), "mean_score": float(score.mean()),
            "mean_time_up_s": float(np.where(np.isinf(fall), episode_s, fall).mean())}


def perturbation_oracle_heldout(params: PostureParams, sets: np.ndarray, episode_s: float,
                                lag_steps: int) -> dict:
    """An oracle that knows the perturbation torque exactly, ``lag_steps`` plant steps late, and
    cancels it on top of the static torque (no leg feedback): how precisely a controller would
    have to infer the perturbation to balance without seeing the leg."""
    from sim.posture import dynamics
    u0 = lqr.operating_point(params)[1]
    plant = PosturePlant(params, n=sets.shape[0], perturbation=sets)
    fall = np.full(sets.shape[0], np.inf)
    for s in range(int(round(episode_s / params.dt_s))):
        plant.step(u0 - dynamics.perturbation_torques(sets, max(s - lag_steps, 0) * params.dt_s))
        fall[plant.fallen & np.isinf(fall)] = (s + 1) * params.dt_s
    return {"lag_steps": lag_steps, "success_rate": float(np.isinf(fall).mean()),
            "mean_time_up_s": float(np.where(np.isinf(fall), episode_s, fall).mean())}


def lqr_heldout(params: PostureParams, sets: np.ndarray, episode_s: float) -> dict:
    legs, fallen = lqr.run_full_state(lqr.lqr_gain(params), sets, params, episode_s)
    dev = np.degrees(np.hypot(legs[..., 0] - params.target_leg_angles_rad[0],
                              legs[..., 1] - params.target_leg_angles_rad[1]))
    d_ref = math.radians(1.0)
    score = (d_ref / (d_ref + np.radians(dev))).mean(axis=0)
    return {"success_rate": float((~fallen).mean()), "mean_score": float(score.mean()),
            "max_abs_deviation_deg": float(dev.max()), "mean_abs_deviation_deg": float(dev.mean())}


def summarise(run_dirs: list[Path]) -> list[dict]:
    rows = []
    for run in run_dirs:
        _ctl, doc = load_controller(run / "champion.json")
        held = doc["fitness"]["heldout"]
        sizes = doc["sizes"]
        rows.append({"run": str(run), "arch": doc["arch"], "seed": doc["seed"],
                     "neurons": sizes.get("n_neurons", 4 + sizes.get("n_hidden", 0) + 2),
                     "train": doc["fitness"]["train"], "heldout_mean": held["mean_score"],
                     "heldout_success": held["success_rate"], "earliest_fall_s": held["earliest_fall_s"],
                     "episode_s": doc["episode"]["episode_s"], "doc": doc})
    return rows


def mean_time_up(doc: dict, params: PostureParams) -> float:
    """Mean time up (s) of a champion over its run's held-out sets (the episode if it never fell)."""
    sets = heldout_perturbations(_settings(doc), params)
    arch = arch_from_spec(doc["arch_spec"])
    genomes = np.repeat(np.array(doc["genome"], dtype=float)[None, :], sets.shape[0], axis=0)
    episode = EpisodeConfig(**dict(doc["episode"], engine="numpy"))
    _score, fall, _ = run_episodes_numpy(arch.controller(genomes), sets, params, episode)
    return float(np.where(np.isinf(fall), episode.episode_s, fall).mean())


SENSOR_PATHS = (
    ("plain", {}),
    ("1 ms late + 0.02 N steps", {"input_delay_steps": 1, "force_quantum_n": 0.02}),
    ("2 ms late + 0.01 N noise + 0.02 N steps",
     {"input_delay_steps": 2, "force_noise_n": 0.01, "force_quantum_n": 0.02}),
)


def sensor_path_times(doc: dict, params: PostureParams) -> dict:
    """Mean time up (s) of a champion on its run's held-out sets through each of SENSOR_PATHS
    (``controllers.sensor``), whatever sensor path it was evolved with."""
    from controllers.evaluate import InlineExecutor, evaluate_population
    sets = heldout_perturbations(_settings(doc), params)
    arch = arch_from_spec(doc["arch_spec"])
    genome = np.array(doc["genome"], dtype=float)[None, :]
    base = {k: v for k, v in doc["episode"].items()
            if k not in ("input_delay_steps", "force_noise_n", "force_quantum_n")}
    out = {}
    for label, kw in SENSOR_PATHS:
        res = evaluate_population(InlineExecutor(), arch, genome, sets, EpisodeConfig(**base, **kw), params)
        out[label] = float(np.where(res.survived[0], base["episode_s"], res.fall_time_s[0]).mean())
    return out


def plot(rows: list[dict], params: PostureParams, png: Path, seconds: float) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    best = {}
    for row in rows:
        if row["arch"] not in best or row["heldout_mean"] > best[row["arch"]]["heldout_mean"]:
            best[row["arch"]] = row
    first = next(iter(best.values()))["doc"]
    perturbation = heldout_perturbations(_settings(first), params)[0]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    falls = {}
    holder = {}
    lqr_ctl = FullStateLqr(lambda: holder["plant"], params)
    plant = PosturePlant(params, n=1, perturbation=perturbation[None, :])
    holder["plant"] = plant
    steps = int(round(seconds / params.dt_s))
    lqr_legs = np.empty((steps, 2))
    for s in range(steps):
        plant.step(lqr_ctl.step(plant.corner_forces_n, params.dt_s))
        lqr_legs[s] = np.degrees(plant.leg_angles_rad[0])
    t = np.arange(1, steps + 1) * params.dt_s
    lqr_fall = None if not plant.fallen[0] else float("nan")
    traces = {"LQR (full state)": (t, lqr_legs, lqr_fall),
              "LQG (forces only)": lqg.leg_trace_lqg(perturbation, params, seconds, roll="model"),
              "constant static torque": leg_trace(StaticHold(params), perturbation, params, seconds)}
    for arch, row in sorted(best.items()):
        controller, _ = load_controller(Path(row["run"]) / "champion.json")
        traces[f"{arch} (seed {row['seed']})"] = leg_trace(controller, perturbation, params, seconds)
    for label, (tt, legs, fall) in traces.items():
        falls[label] = fall
        suffix = "" if fall is None else f", falls at {fall:.2f} s"
        axes[0].plot(tt, legs[:, 0], label=label + suffix)
        axes[1].plot(tt, legs[:, 1], label=label + suffix)
    axes[0].set_ylabel("leg about x, deg")
    axes[1].set_ylabel("leg about y, deg")
    axes[1].axhline(math.degrees(params.target_leg_angles_rad[1]), color="k", lw=0.5, ls=":")
    axes[1].set_xlabel("time, s")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_ylim(-50, 50)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("best champion of each architecture, held-out perturbation set 0")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return falls


LQG_VARIANTS = (
    ("LQG, forces only (roll predicted open loop)", {"roll": "model"}),
    ("LQG, forces only, 2 ms late, 0.02 N steps", {"roll": "model", "delay_steps": 2, "quantum_n": 0.02}),
    ("LQG, forces + true roll (diagnostic)", {"roll": "true"}),
    ("LQG, forces + true roll, 2 ms late, 0.02 N steps", {"roll": "true", "delay_steps": 2, "quantum_n": 0.02}),
)


EKF_VARIANTS = (
    ("EKF on the exact nonlinear model, forces only, noise-free", {}),
    ("EKF on the exact nonlinear model, forces only, 0.02 N steps", {"force_noise_n": 0.01, "quantum_n": 0.02}),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--png", type=Path, default=None)
    parser.add_argument("--seconds", type=float, default=5.0, help="length of the plotted traces")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--sensor-paths", action="store_true",
                        help="only the table of each champion's mean time up through the HIL sensor paths")
    args = parser.parse_args(argv)
    params = PostureParams()
    rows = summarise(args.runs)
    if args.sensor_paths:
        labels = [label for label, _ in SENSOR_PATHS]
        print("| run | arch | seed | " + " | ".join(labels) + " |")
        print("|---|---|---|" + "---|" * len(labels))
        for row in rows:
            times = sensor_path_times(row["doc"], params)
            print(f"| {Path(row['run']).name} | {row['arch']} | {row['seed']} | "
                  + " | ".join(f"{times[label]:.2f}" for label in labels) + " |")
        return 0
    for row in rows:
        row["mean_time_up_s"] = mean_time_up(row["doc"], params)
    first = rows[0]["doc"]
    episode_s = first["episode"]["episode_s"]
    seen, sets = set(), []
    for row in rows:  # the held-out sets of every seed among the runs
        if row["seed"] not in seen:
            seen.add(row["seed"])
            sets.append(heldout_perturbations(_settings(row["doc"]), params))
    sets = np.concatenate(sets)
    ref = lqr_heldout(params, sets, episode_s)
    hold = static_hold_heldout(params, sets, episode_s)
    oracles = [perturbation_oracle_heldout(params, sets, episode_s, lag) for lag in (0, 1, 10)]
    lqgs = {}
    for label, kw in LQG_VARIANTS:
        r = lqg.run_lqg(sets, params, episode_s, **kw)
        r.pop("fall_times_s")
        lqgs[label] = r
    for label, kw in EKF_VARIANTS:
        r = ekf.run_ekf(sets, params, episode_s, **kw)
        r.pop("fall_times_s")
        lqgs[label] = r
    falls = plot(rows, params, args.png, args.seconds) if args.png else {}
    table = [{k: v for k, v in row.items() if k != "doc"} for row in rows]
    if args.json:
        print(json.dumps({"runs": table, "lqr": ref, "static_hold": hold, "perturbation_oracles": oracles, "lqg": lqgs, "n_reference_sets": int(sets.shape[0]),
                          "plot_falls": falls}, indent=1))
    else:
        print("| arch | seed | neurons | train fitness | held-out mean | held-out success | mean time up (s) |")
        print("|---|---|---|---|---|---|---|")
        for r in table:
            print(f"| {r['arch']} | {r['seed']} | {r['neurons']} | {r['train']:.4f} | {r['heldout_mean']:.4f} | "
                  f"{r['heldout_success'] * 100:.0f}% | {r['mean_time_up_s']:.2f} |")
        up = f"{episode_s:.2f}" if ref["success_rate"] == 1.0 else "-"
        print(f"| constant static torque (no feedback) | - | - | - | {hold['mean_score']:.4f} | "
              f"{hold['success_rate'] * 100:.0f}% | {hold['mean_time_up_s']:.2f} |")
        print(f"| LQR (full state) | - | - | - | {ref['mean_score']:.4f} | {ref['success_rate'] * 100:.0f}% | {up} |")
        for label, r in lqgs.items():
            print(f"| {label} | - | - | - | - | {r['success_rate'] * 100:.0f}% | {r['mean_time_up_s']:.2f} |")
        for o in oracles:
            print(f"| perturbation oracle, {o['lag_steps']} ms late (no leg feedback) | - | - | - | - | "
                  f"{o['success_rate'] * 100:.0f}% | {o['mean_time_up_s']:.2f} |")
        print(f"\nreferences on the {sets.shape[0]} held-out sets of seeds {sorted(seen)}")
        print(f"\nLQR max |deviation| {ref['max_abs_deviation_deg']:.2f} deg, mean {ref['mean_abs_deviation_deg']:.2f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
