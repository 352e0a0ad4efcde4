"""One evolution run: seeded GA over the posture plant, a checkpoint per generation, a champion.

Randomness: one ``numpy.random.Generator`` seeded with ``seed`` makes the initial population and
drives the GA; the run's training perturbation sets come from ``default_rng([seed, 1])`` (fixed for
the whole run, so fitness values are comparable across generations) and the held-out sets that
re-test the champion from ``default_rng([seed, 2])``. Nothing reads the wall clock, so a run is a
pure function of its settings, and a run resumed from any checkpoint ends bit-identical to an
uninterrupted one.

The champion is the best individual ever evaluated (highest training fitness; the earliest one on
ties), re-tested at the end on ``n_heldout_sets`` perturbation sets it never saw.

Each generation's history row carries a ``digest`` of that generation (``generation_digest``: the
population evaluated and the fitness it got), and the champion document keeps the whole history,
so a re-run can be checked generation by generation: the first generations in seconds
(tests/integration/test_champions_regenerate.py), the whole run with ``python -m
hil.cli.regenerate``, and a run that parts says in which generation.
"""
from __future__ import annotations

from concurrent.futures import Executor
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from controllers.champion import champion_document
from controllers.designed import designed_population
from controllers.checkpoint import EvolutionState, save_checkpoint
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.fitness import EpisodeConfig, draw_perturbations
from controllers.ga import GaConfig, next_generation
from controllers.libm import libm_fingerprint
from controllers.genome import arch_from_spec
from sim.posture import PostureParams

TRAIN_STREAM = 1
HELDOUT_STREAM = 2


@dataclass(frozen=True)
class RunSettings:
    """What defines a run (and must match on resume)."""

    arch_spec: dict
    ga: GaConfig
    episode: EpisodeConfig
    seed: int
    command: str | None = None
    # Initial population (controllers.designed): "random" (the paper's GA), or "leg-p" = the
    # hand-made leg-angle controller plus N(0, init_sigma) on every gene (forces + ankle CTRNNs).
    init: str = "random"
    init_sigma: float = 0.1

    def __post_init__(self) -> None:
        from controllers.options import INIT_MODES
        if self.init not in INIT_MODES:
            raise ValueError(f"init: expected one of {', '.join(INIT_MODES)}, got {self.init!r}")
        if not (np.isfinite(self.init_sigma) and self.init_sigma >= 0):
            raise ValueError(f"init_sigma: must be a non-negative number, got {self.init_sigma!r}")

    def to_json(self) -> dict:
        doc = {"arch_spec": dict(self.arch_spec), "ga": self.ga.to_dict(),
               "episode": self.episode.to_dict(), "seed": self.seed, "command": self.command}
        if self.init != "random":   # older runs' settings stay as they were
            doc["init"], doc["init_sigma"] = self.init, float(self.init_sigma)
        return doc

    @classmethod
    def from_json(cls, doc: dict) -> "RunSettings":
        return cls(arch_spec=dict(doc["arch_spec"]), ga=GaConfig(**doc["ga"]),
                   episode=EpisodeConfig(**doc["episode"]), seed=int(doc["seed"]),
                   command=doc.get("command"), init=doc.get("init", "random"),
                   init_sigma=float(doc.get("init_sigma", 0.1)))


@dataclass
class GenerationReport:
    """Handed to the progress callback after every generation."""

    generation: int        # 1-based count of finished generations
    generations: int
    best: float
    mean: float
    best_ever: float
    robot_steps: int
    evaluations: int


@dataclass
class EvolutionResult:
    state: EvolutionState
    champion: dict | None         # the champion document (None while the run is unfinished)
    finished: bool


def training_perturbations(settings: RunSettings, params: PostureParams) -> np.ndarray:
    rng = np.random.default_rng([settings.seed, TRAIN_STREAM])
    return draw_perturbations(rng, settings.episode.n_train_sets, params)


def heldout_perturbations(settings: RunSettings, params: PostureParams) -> np.ndarray:
    rng = np.random.default_rng([settings.seed, HELDOUT_STREAM])
    return draw_perturbations(rng, settings.episode.n_heldout_sets, params)


def initial_state(settings: RunSettings) -> EvolutionState:
    arch = arch_from_spec(settings.arch_spec)
    rng = np.random.default_rng(settings.seed)
    if settings.init == "leg-p":
        population = designed_population(arch, rng, settings.ga.population, settings.init_sigma)
    else:
        population = arch.random(rng, settings.ga.population)
    return EvolutionState(run=settings.to_json(), generation=0, population=population,
                          rng_state=rng.bit_generator.state)


def check_resumable(state: EvolutionState, settings: RunSettings) -> None:
    """One-line ValueError naming the field when ``state`` cannot continue the run ``settings``."""
    try:
        same = RunSettings.from_json(state.run) == settings
    except (KeyError, TypeError) as exc:
        raise ValueError(f"resume: bad checkpoint: run: malformed settings ({type(exc).__name__}: {exc})") from None
    if not same:
        raise ValueError("resume: the checkpoint was made with different run settings")
    arch = arch_from_spec(settings.arch_spec)
    try:
        state.check_against_run(settings.ga.population, arch.genome_length, settings.ga.generations)
    except ValueError as exc:
        raise ValueError(f"resume: bad checkpoint: {exc}") from None
    try:
        arch.validate(state.population)          # genes in range, structural genes 0 or 1
    except ValueError as exc:
        raise ValueError(f"resume: bad checkpoint: population: {exc}") from None


def run_evolution(settings: RunSettings, *, executor: Executor | None = None,
                  state: EvolutionState | None = None, checkpoint_dir: Path | None = None,
                  on_generation: Callable[[GenerationReport], None] | None = None,
                  stop_after: int | None = None,
                  params: PostureParams | None = None) -> EvolutionResult:
    """Run (or continue ``state``) to ``settings.ga.generations`` generations.

    ``stop_after``: stop once this many generations are finished (the checkpoint is written, no
    champion yet), as an interrupted run would.
    """
    params = PostureParams() if params is None else params
    executor = InlineExecutor() if executor is None else executor
    arch = arch_from_spec(settings.arch_spec)
    if state is None:
        state = initial_state(settings)
    else:
        check_resumable(state, settings)
    rng = np.random.default_rng()
    rng.bit_generator.state = state.rng_state
    train = training_perturbations(settings, params)
    total = settings.ga.generations
    while state.generation < total:
        if stop_after is not None and state.generation >= stop_after:
            return EvolutionResult(state, None, False)
        result = evaluate_population(executor, arch, state.population, train, settings.episode, params)
        fitness = result.fitness
        best_i = int(np.argmax(fitness))
        if fitness[best_i] > state.best_fitness:
            state.best_fitness = float(fitness[best_i])
            state.best_genome = state.population[best_i].copy()
            state.best_generation = state.generation
        state.history.append(_history_row(state.generation, fitness, result, arch, state.population))
        state.generation += 1
        if state.generation < total:
            state.population = next_generation(state.population, fitness, rng, settings.ga, arch)
        state.rng_state = rng.bit_generator.state
        if checkpoint_dir is not None:
            save_checkpoint(checkpoint_dir, state)
        if on_generation is not None:
            on_generation(GenerationReport(state.generation, total, float(fitness[best_i]),
                                           float(fitness.mean()), state.best_fitness,
                                           result.robot_steps, fitness.size * train.shape[0]))
    return EvolutionResult(state, make_champion(settings, state, executor, params), True)


def generation_digest(population: np.ndarray, fitness: np.ndarray) -> str:
    """The first 16 hex digits of SHA-256 over the population's genes and their fitness (float64,
    little-endian, row-major): equal digests = the same individuals scored the same, to the bit."""
    digest = hashlib.sha256(np.ascontiguousarray(population, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(fitness, dtype="<f8").tobytes())
    return digest.hexdigest()[:16]


def _history_row(generation: int, fitness: np.ndarray, result, arch, population) -> dict:
    row = {"generation": generation, "best": float(fitness.max()), "mean": float(fitness.mean()),
           "median": float(np.median(fitness)), "survived_all": int(result.survived.all(axis=1).sum()),
           "robot_steps": int(result.robot_steps), "digest": generation_digest(population, fitness)}
    if arch.name == "ctrnn-var":
        sizes = arch.n_neurons_active(population)
        row["neurons_mean"] = float(sizes.mean())
        row["neurons_best"] = int(sizes[int(np.argmax(fitness))])
    return row


def heldout_test(settings: RunSettings, genome: np.ndarray, executor: Executor,
                 params: PostureParams) -> dict:
    """The champion on the held-out perturbation sets: mean score, success rate (no fall over the
    whole episode), earliest fall."""
    arch = arch_from_spec(settings.arch_spec)
    sets = heldout_perturbations(settings, params)
    result = evaluate_population(executor, arch, genome[None, :], sets, settings.episode, params)
    falls = result.fall_time_s[0]
    return {"n_sets": int(sets.shape[0]), "mean_score": float(result.score[0].mean()),
            "success_rate": float(result.survived[0].mean()),
            "earliest_fall_s": None if np.isinf(falls).all() else float(falls.min()),
            "episode_s": settings.episode.episode_s}


def make_champion(settings: RunSettings, state: EvolutionState, executor: Executor,
                  params: PostureParams) -> dict:
    arch = arch_from_spec(settings.arch_spec)
    heldout = heldout_test(settings, state.best_genome, executor, params)
    fitness = {"train": state.best_fitness, "train_generation": state.best_generation,
               "heldout": heldout}
    doc = champion_document(arch, state.best_genome, seed=settings.seed, fitness=fitness,
                            ga=settings.ga.to_dict(), episode=settings.episode.to_dict(),
                            command=settings.command, history=state.history)
    doc["libm_fingerprint"] = libm_fingerprint()
    return doc
