"""Evolution checkpoints: the whole GA state after each generation, written atomically.

``DIR/checkpoint.json`` holds the run's settings, the number of finished generations, the
population to evaluate next, the state of the GA's random generator, the fitness history and the
best individual so far. It is written to a temporary file in the same directory and moved over the
old one with ``os.replace``, so a kill at any instant leaves either the previous or the new
checkpoint, never a torn one. Floats go through JSON as ``repr`` and come back bit-exact.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHECKPOINT_SCHEMA = "hil.evolve.checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.json"


@dataclass
class EvolutionState:
    """Everything needed to continue a run exactly where it stopped."""

    run: dict                      # settings: arch spec, GA config, episode config, seed, command
    generation: int                # generations finished
    population: np.ndarray         # (P, L): the population to evaluate next
    rng_state: dict                # numpy bit-generator state after breeding ``population``
    history: list = field(default_factory=list)   # one dict per finished generation
    best_genome: np.ndarray | None = None
    best_fitness: float = float("-inf")
    best_generation: int = -1

    def to_json(self) -> dict:
        return {
            "schema": CHECKPOINT_SCHEMA,
            "schema_version": CHECKPOINT_VERSION,
            "run": self.run,
            "generation": self.generation,
            "population": self.population.tolist(),
            "rng_state": self.rng_state,
            "history": self.history,
            "best": None if self.best_genome is None else {
                "genome": self.best_genome.tolist(),
                "fitness": self.best_fitness,
                "generation": self.best_generation,
            },
        }

    @classmethod
    def from_json(cls, doc: dict) -> "EvolutionState":
        if doc.get("schema") != CHECKPOINT_SCHEMA or doc.get("schema_version") != CHECKPOINT_VERSION:
            raise ValueError(
                f"checkpoint: expected schema {CHECKPOINT_SCHEMA!r} version {CHECKPOINT_VERSION}, got "
                f"{doc.get('schema')!r} version {doc.get('schema_version')!r}")
        best = doc.get("best")
        return cls(
            run=doc["run"],
            generation=int(doc["generation"]),
            population=np.array(doc["population"], dtype=float),
            rng_state=doc["rng_state"],
            history=list(doc["history"]),
            best_genome=None if best is None else np.array(best["genome"], dtype=float),
            best_fitness=float("-inf") if best is None else float(best["fitness"]),
            best_generation=-1 if best is None else int(best["generation"]),
        )


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same directory, fsync, os.replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_checkpoint(directory: Path, state: EvolutionState) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / CHECKPOINT_NAME
    atomic_write_text(path, json.dumps(state.to_json()))
    return path


def load_checkpoint(directory: Path) -> EvolutionState:
    """The state saved in ``directory``; a one-line ``ValueError`` if there is none or it is unreadable."""
    path = Path(directory) / CHECKPOINT_NAME
    if not path.is_file():
        raise ValueError(f"resume: no checkpoint at {path}")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"resume: unreadable checkpoint {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"resume: {path} is not a checkpoint")
    try:
        return EvolutionState.from_json(doc)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"resume: malformed checkpoint {path}: missing or bad field {exc}") from None
