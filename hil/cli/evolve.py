"""``hil evolve``: evolve a posture controller with the paper's GA (see controllers.evolution).

Writes into ``--out DIR`` (default ``runs/evolve-<arch>-<YYYYmmdd-HHMMSS>`` in the working
directory, printed at start): ``checkpoint.json`` (after every generation, atomically),
``champion.json`` (schema ``hil.controller`` v1, v2 with ``--sensors forces+ankle``; see
controllers.champion) and ``fitness.png``.
``--resume DIR`` continues a run from its checkpoint with the settings stored there.
``--inputs`` picks the network input scaling (default ``rest``: deviations from the rest-posture
corner forces, 1 N per unit); ``--input-delay-steps/--force-noise-n/--force-quantum-n`` evolve
through the HIL sensor path (controllers.sensor). ``--sensors forces+ankle`` (beyond the paper,
CTRNNs): the controller also reads the two ankle joint angles (``--ankle-scale-deg`` per unit input
around the rest posture's; ``--angle-quantum-deg 0.05`` / ``--angle-noise-deg`` on their sensor
path). ``--plant driven --robot NAME|PATH`` evolves on that robot file's batched twin (default
posture_leg; a biped such as biped15: controllers.driven_biped). See docs/reproduction.md.
"""
from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

from hil.cli import build_parser, example

# Only the numpy-free names at import: `hil --help` lists them; the run imports the rest.
from controllers.options import (
    ARCH_NAMES, DEFAULT_BIPED_EPISODE_S, DEFAULT_EPISODE_S, DEFAULT_HELDOUT_SETS, DEFAULT_ROBOT,
    DEFAULT_TRAIN_SETS, ENGINES, INIT_MODES, INPUT_MODES, PLANTS, SENSORS,
)

DEFAULT_OUT_ROOT = "runs"

# Run-defining options: (dest, flag, default). They make the run; the rest only say how to run it.
RUN_OPTIONS = (
    ("arch", "--arch", "ctrnn"),
    ("neurons", "--neurons", None),
    ("hidden", "--hidden", 0),
    ("population", "--population", 50),
    ("generations", "--generations", 30),
    ("seed", "--seed", 0),
    ("episode_s", "--episode-s", DEFAULT_EPISODE_S),
    ("train_sets", "--train-sets", DEFAULT_TRAIN_SETS),
    ("heldout_sets", "--heldout-sets", DEFAULT_HELDOUT_SETS),
    ("tournament", "--tournament", 3),
    ("elitism", "--elitism", 0),
    ("engine", "--engine", "fused"),
    ("inputs", "--inputs", "rest"),
    ("force_scale_n", "--force-scale-n", None),
    ("input_delay_steps", "--input-delay-steps", 0),
    ("force_noise_n", "--force-noise-n", 0.0),
    ("force_quantum_n", "--force-quantum-n", 0.0),
    ("sensors", "--sensors", "forces"),
    ("ankle_scale_deg", "--ankle-scale-deg", None),
    ("angle_noise_deg", "--angle-noise-deg", 0.0),
    ("angle_quantum_deg", "--angle-quantum-deg", 0.0),
    ("init", "--init", "random"),
    ("init_sigma", "--init-sigma", 0.1),
    ("plant", "--plant", "ideal"),
    ("robot", "--robot", DEFAULT_ROBOT),
)


def add_subparser(subparsers) -> None:
    p = subparsers.add_parser("evolve", help="evolve a posture controller (GA, paper §3.1)",
                              description="Evolve a posture controller with the paper's GA (tournament "
                                          "selection, generational replacement) on the posture plant.",
                              **example("hil evolve --arch ctrnn --population 20 --generations 5",
                                        "hil evolve --arch ffnn --population 20 --generations 5 --out runs/ffnn",
                                        note="the first writes runs/evolve-ctrnn-<timestamp>; continue a run "
                                             "with --resume DIR"))
    p.add_argument("--arch", choices=ARCH_NAMES, default=None, help="controller architecture (default ctrnn)")
    p.add_argument("--neurons", type=int, default=None,
                   help="CTRNN neurons (ctrnn, default 8) or the maximum (ctrnn-var, default 12)")
    p.add_argument("--hidden", type=int, default=None, help="FFNN hidden neurons (default 0, as in the paper)")
    p.add_argument("--population", type=int, default=None, help="individuals per generation (default 50)")
    p.add_argument("--generations", type=int, default=None, help="generations (default 30)")
    p.add_argument("--seed", type=int, default=None, help="GA seed (default 0)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output directory: checkpoint, champion, plot (default: a new "
                        f"{DEFAULT_OUT_ROOT}/evolve-<arch>-<YYYYmmdd-HHMMSS>, printed at start)")
    p.add_argument("--episode-s", type=float, default=None, help=f"episode length, s (default {DEFAULT_EPISODE_S:g})")
    p.add_argument("--train-sets", type=int, default=None,
                   help=f"perturbation sets per individual (default {DEFAULT_TRAIN_SETS})")
    p.add_argument("--heldout-sets", type=int, default=None,
                   help=f"held-out sets for the champion's re-test (default {DEFAULT_HELDOUT_SETS})")
    p.add_argument("--tournament", type=int, default=None, help="tournament size (default 3)")
    p.add_argument("--elitism", type=int, default=None, help="elite copied unchanged (default 0, as in the paper)")
    p.add_argument("--engine", choices=ENGINES, default=None, help="evaluation engine (default fused)")
    p.add_argument("--inputs", choices=INPUT_MODES, default=None,
                   help="network input scaling: rest = (F - rest-posture forces) / scale (default), "
                        "share = F / 14.71 N - 1")
    p.add_argument("--force-scale-n", type=float, default=None,
                   help="input scale, N per unit input (default 1 for --inputs rest, 14.71 for share)")
    p.add_argument("--input-delay-steps", type=int, default=None, metavar="D",
                   help="reality gap: the controller reads the forces D plant steps (ms) late (default 0)")
    p.add_argument("--force-noise-n", type=float, default=None, metavar="N",
                   help="reality gap: Gaussian force noise, standard deviation in N (default 0)")
    p.add_argument("--force-quantum-n", type=float, default=None, metavar="N",
                   help="reality gap: force quantization step in N, e.g. 0.02 (default 0 = none)")
    p.add_argument("--sensors", choices=SENSORS, default=None,
                   help="what the controller reads: forces = the four corner forces (default, the paper); "
                        "forces+ankle = also the two ankle joint angles (CTRNNs; inputs to neurons 6-7)")
    p.add_argument("--ankle-scale-deg", type=float, default=None, metavar="DEG",
                   help="ankle input scale, degrees per unit input around the rest ankle angles (default 1)")
    p.add_argument("--angle-noise-deg", type=float, default=None, metavar="DEG",
                   help="reality gap: Gaussian ankle-angle noise, standard deviation in degrees (default 0)")
    p.add_argument("--angle-quantum-deg", type=float, default=None, metavar="DEG",
                   help="reality gap: ankle-angle quantization step in degrees, e.g. 0.05 (the bus; default 0)")
    p.add_argument("--init", choices=INIT_MODES, default=None,
                   help="initial population: random (default, the paper) or leg-p = the hand-made leg-angle "
                        "controller (controllers.designed; needs --sensors forces+ankle) plus noise")
    p.add_argument("--init-sigma", type=float, default=None, metavar="S",
                   help="--init leg-p: standard deviation of the noise added to every gene (default 0.1)")
    p.add_argument("--plant", choices=PLANTS, default=None,
                   help="score on the ideal plant (default, the paper) or driven: the HIL's firmware "
                        "torque mode, lead-screw drive, CAN delay and sensors (controllers.driven, on the robot file's batched twin)")
    p.add_argument("--robot", default=None, metavar="NAME|PATH",
                   help=f"--plant driven: the robot file to evolve on (default {DEFAULT_ROBOT}); a biped "
                        "(biped15) holds its standing pose and the network moves both ankles "
                        f"(controllers.driven_biped; episodes default to {DEFAULT_BIPED_EPISODE_S:g} s)")
    p.add_argument("--workers", type=int, default=None, help="evaluate in a pool of N processes")
    p.add_argument("--executor", default=None, metavar="URL", help="evaluate on a Dask cluster: dask://HOST:PORT")
    p.add_argument("--executor-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the Dask scheduler to answer (default 5)")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR", help="continue the run saved in DIR")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_do_evolve)


def _settings_from_args(args) -> RunSettings:
    from controllers.evolution import RunSettings
    from controllers.fitness import EpisodeConfig
    from controllers.ga import GaConfig
    from controllers.genome import make_arch
    values = {dest: (default if getattr(args, dest) is None else getattr(args, dest))
              for dest, _flag, default in RUN_OPTIONS}
    if values["robot"] != DEFAULT_ROBOT and values["plant"] != "driven":
        raise ValueError(f"robot: --robot {values['robot']} needs --plant driven (the ideal plant is the "
                         "paper's posture leg)")
    task = "posture"
    if values["plant"] == "driven":
        from controllers.driven import driven_task
        task = driven_task(values["robot"])
    if task != "posture" and args.episode_s is None:
        values["episode_s"] = DEFAULT_BIPED_EPISODE_S
    arch = make_arch(values["arch"], n_hidden=values["hidden"], n_neurons=values["neurons"],
                     inputs=values["inputs"], force_scale_n=values["force_scale_n"],
                     sensors=values["sensors"], ankle_scale_deg=values["ankle_scale_deg"])
    if task != "posture":
        from dataclasses import replace
        from controllers.driven import driven_task
        from controllers.driven_biped import rest_corner_forces_n
        driven_task(values["robot"], arch=arch)
        if values["inputs"] == "rest":     # the biped's own rest load, not the posture leg's
            arch = replace(arch, force_offset_n=rest_corner_forces_n(values["robot"],
                                                                      batched_robots_factory()))
    if values["sensors"] == "forces" and (values["angle_noise_deg"] or values["angle_quantum_deg"]):
        raise ValueError("sensors: --angle-noise-deg/--angle-quantum-deg need --sensors forces+ankle")
    ga = GaConfig(population=values["population"], generations=values["generations"],
                  tournament_size=values["tournament"], elitism=values["elitism"])
    episode = EpisodeConfig(episode_s=values["episode_s"], n_train_sets=values["train_sets"],
                            n_heldout_sets=values["heldout_sets"], engine=values["engine"],
                            input_delay_steps=values["input_delay_steps"],
                            force_noise_n=float(values["force_noise_n"]),
                            force_quantum_n=float(values["force_quantum_n"]),
                            angle_noise_deg=float(values["angle_noise_deg"]),
                            angle_quantum_deg=float(values["angle_quantum_deg"]),
                            plant=values["plant"], robot=values["robot"])
    if args.out is None:
        raise ValueError("out: --out DIR is required here (or --resume DIR)")
    parts = ["hil", "evolve", "--arch", arch.name]
    if arch.name == "ffnn":
        parts += ["--hidden", str(arch.n_hidden)]
    else:
        parts += ["--neurons", str(arch.n_neurons)]
    parts += ["--population", str(ga.population), "--generations", str(ga.generations),
              "--seed", str(values["seed"]), "--episode-s", repr(episode.episode_s),
              "--train-sets", str(episode.n_train_sets), "--heldout-sets", str(episode.n_heldout_sets),
              "--tournament", str(ga.tournament_size), "--elitism", str(ga.elitism),
              "--engine", episode.engine, "--inputs", values["inputs"]]
    if values["force_scale_n"] is not None:
        parts += ["--force-scale-n", repr(float(values["force_scale_n"]))]
    if values["sensors"] != "forces":
        parts += ["--sensors", values["sensors"]]
        if values["ankle_scale_deg"] is not None:
            parts += ["--ankle-scale-deg", repr(float(values["ankle_scale_deg"]))]
    if episode.sensor_model:
        parts += ["--input-delay-steps", str(episode.input_delay_steps),
                  "--force-noise-n", repr(episode.force_noise_n),
                  "--force-quantum-n", repr(episode.force_quantum_n)]
        if values["sensors"] != "forces":
            parts += ["--angle-noise-deg", repr(episode.angle_noise_deg),
                      "--angle-quantum-deg", repr(episode.angle_quantum_deg)]
    if episode.plant != "ideal":
        parts += ["--plant", episode.plant]
    if episode.robot != DEFAULT_ROBOT:
        parts += ["--robot", episode.robot]
    if values["init"] != "random":
        parts += ["--init", values["init"], "--init-sigma", repr(float(values["init_sigma"]))]
    elif args.init_sigma is not None:
        raise ValueError("init_sigma: only with --init leg-p")
    parts += ["--out", str(args.out)]
    settings = RunSettings(arch_spec=arch.spec(), ga=ga, episode=episode, seed=int(values["seed"]),
                           command=shlex.join(parts), init=values["init"],
                           init_sigma=float(values["init_sigma"]))
    if settings.init == "leg-p":
        from controllers.designed import leg_angle_p_genome
        leg_angle_p_genome(arch)   # a one-line error now rather than after the executor starts
    return settings


def batched_robots_factory():
    """The registered batched robot (the twin ``import hil`` registers)."""
    from controllers import batched_robots
    return batched_robots.registered()


def settings_from_command(command: str) -> RunSettings:
    """The run settings of a recorded ``hil evolve ...`` command line (a champion's ``command``)."""
    argv = shlex.split(command)
    if argv[:2] != ["hil", "evolve"]:
        raise ValueError(f"command: expected 'hil evolve ...', got {command!r}")
    return _settings_from_args(build_parser().parse_args(argv[1:]))


def default_out_dir(arch: str, stamp: str, root: Path = Path(DEFAULT_OUT_ROOT)) -> Path:
    """``root/evolve-<arch>-<stamp>``, with ``-2``, ``-3``, ... when that folder already exists."""
    base = root / f"evolve-{arch}-{stamp}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def _check_resume_flags(args) -> None:
    given = [flag for dest, flag, _default in RUN_OPTIONS if getattr(args, dest) is not None]
    if args.out is not None and args.out != args.resume:
        given.append("--out")
    if given:
        raise ValueError(f"resume: {', '.join(given)} cannot be changed on --resume "
                         "(the run's settings come from its checkpoint)")


class _Progress:
    """tqdm bar on a terminal; one plain line per generation otherwise (logs, pipes)."""

    def __init__(self, settings: RunSettings, done: int) -> None:
        self._total = settings.ga.generations
        self._t0 = time.perf_counter()
        self._evals = 0
        self._bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm
            self._bar = tqdm(total=self._total, initial=done, desc=f"evolve {settings.arch_spec['arch']}",
                             unit="gen", file=sys.stderr)

    def __call__(self, report: GenerationReport) -> None:
        self._evals += report.evaluations
        rate = self._evals / max(time.perf_counter() - self._t0, 1e-9)
        stats = {"best": f"{report.best:.4f}", "mean": f"{report.mean:.4f}",
                 "best_ever": f"{report.best_ever:.4f}", "evals/s": f"{rate:.1f}"}
        if self._bar is not None:
            self._bar.set_postfix(stats, refresh=False)
            self._bar.update(1)
        else:
            print(f"generation {report.generation}/{report.generations} "
                  + " ".join(f"{k} {v}" for k, v in stats.items()), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _do_evolve(args) -> int:
    from controllers.champion import dumps_champion
    from controllers.checkpoint import CHECKPOINT_NAME, atomic_write_text, load_checkpoint
    from controllers.evolution import RunSettings, check_resumable, run_evolution
    from controllers.executors import open_executor
    from hil.plots import plot_fitness_curve
    if args.resume is not None:
        _check_resume_flags(args)
        state = load_checkpoint(args.resume, warn=lambda text: print(f"hil evolve: warning: {text}",
                                                                        file=sys.stderr))
        try:
            settings = RunSettings.from_json(state.run)
        except (KeyError, TypeError) as exc:
            raise ValueError(f"resume: malformed run settings in {args.resume / CHECKPOINT_NAME}: {exc}") from None
        check_resumable(state, settings)   # before an executor starts
        out = args.resume
    else:
        if args.out is None:
            args.out = default_out_dir(args.arch or "ctrnn", time.strftime("%Y%m%d-%H%M%S"))
            print(f"hil evolve: writing the run to {args.out} (choose with --out DIR; continue it with "
                  f"--resume {args.out})", file=sys.stderr, flush=True)
        settings = _settings_from_args(args)
        state = None
        out = args.out
        if (out / CHECKPOINT_NAME).exists():
            raise ValueError(f"out: {out} already holds a run; continue it with --resume {out}")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with open_executor(args.executor, args.workers, timeout_s=args.executor_timeout) as executor:
        progress = _Progress(settings, 0 if state is None else state.generation)
        try:
            result = run_evolution(settings, executor=executor, state=state, checkpoint_dir=out,
                                   on_generation=progress)
        finally:
            progress.close()
    champion = result.champion
    champion_path = out / "champion.json"
    atomic_write_text(champion_path, dumps_champion(champion))
    robot = settings.episode.robot
    title = f"hil evolve --arch {champion['arch']} --seed {settings.seed}"
    plot_path = plot_fitness_curve(result.state.history, out / "fitness.png",
                                   title if robot == DEFAULT_ROBOT else f"{title} --robot {robot}")
    heldout = champion["fitness"]["heldout"]
    summary = {
        "arch": champion["arch"], "sizes": champion["sizes"], "seed": settings.seed,
        "generations": settings.ga.generations, "population": settings.ga.population,
        "fitness_train": champion["fitness"]["train"], "heldout": heldout,
        "champion": str(champion_path), "fitness_png": str(plot_path),
        "robot_steps": int(sum(row["robot_steps"] for row in result.state.history)),
        "elapsed_s": time.perf_counter() - t0, "command": settings.command,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"champion {champion['arch']} ({champion['sizes'].get('n_neurons', champion['sizes'].get('n_hidden'))}"
              f" {'neurons' if champion['arch'] != 'ffnn' else 'hidden'}): train fitness "
              f"{summary['fitness_train']:.4f}, held-out mean {heldout['mean_score']:.4f}, "
              f"success {heldout['success_rate'] * 100:.0f}% of {heldout['n_sets']} sets")
        print(f"wrote {champion_path} and {plot_path}")
    return 0
