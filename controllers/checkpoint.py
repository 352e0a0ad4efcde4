"""Evolution checkpoints: the whole GA state after each generation, written atomically.

``DIR/checkpoint.json`` holds the run's settings, the number of finished generations, the
population to evaluate next, the state of the GA's random generator, the fitness history and the
best individual so far. It is written to a temporary file in the same directory and moved over the
old one with ``os.replace``, so a kill at any instant leaves either the previous or the new
checkpoint, never a torn one. Floats go through JSON as ``repr`` and come back bit-exact.

A ``checksum`` field (SHA-256 of the rest of the document as canonical JSON: sorted keys, no
spaces) detects hand edits and damage; a checkpoint written before checksums existed is still
accepted, with a warning, after the same field checks. Every field is checked on load (types,
finite numbers, a numpy PCG64 state) and against the run's settings before a resume
(``check_against_run``), so a wrong checkpoint is a one-line error naming the field, never a
traceback in the middle of a generation.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

CHECKPOINT_SCHEMA = "hil.evolve.checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.json"
CHECKSUM_FIELD = "checksum"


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
        """The state in ``doc``; ValueError naming the first bad field (``field: problem``)."""
        if doc.get("schema") != CHECKPOINT_SCHEMA or doc.get("schema_version") != CHECKPOINT_VERSION:
            raise ValueError(
                f"schema: expected {CHECKPOINT_SCHEMA!r} version {CHECKPOINT_VERSION}, got "
                f"{doc.get('schema')!r} version {doc.get('schema_version')!r}")
        for name in ("run", "generation", "population", "rng_state", "history"):
            if name not in doc:
                raise ValueError(f"{name}: missing")
        if not isinstance(doc["run"], dict):
            raise ValueError("run: not an object")
        history = doc["history"]
        if not isinstance(history, list) or not all(isinstance(row, dict) for row in history):
            raise ValueError("history: not a list of objects")
        for i, row in enumerate(history):
            for key in ("best", "mean", "median"):
                if key in row:
                    _finite(row[key], f"history[{i}].{key}")
        best = doc.get("best")
        if best is not None and not isinstance(best, dict):
            raise ValueError("best: not an object")
        return cls(
            run=doc["run"],
            generation=_count(doc["generation"], "generation"),
            population=_finite_array(doc["population"], 2, "population"),
            rng_state=_pcg64_state(doc["rng_state"]),
            history=list(history),
            best_genome=None if best is None else _finite_array(best.get("genome"), 1, "best.genome"),
            best_fitness=float("-inf") if best is None else _finite(best.get("fitness"), "best.fitness"),
            best_generation=-1 if best is None else _count(best.get("generation"), "best.generation"),
        )

    def check_against_run(self, population: int, genome_length: int, generations: int) -> None:
        """ValueError naming the field where this state cannot be the run with these settings."""
        if self.generation > generations:
            raise ValueError(f"generation: {self.generation} is past the run's {generations} generations")
        if self.population.shape != (population, genome_length):
            raise ValueError(f"population: {self.population.shape[0]} individuals of {self.population.shape[1]} "
                             f"genes, the run's settings make {population} of {genome_length}")
        if len(self.history) != self.generation:
            raise ValueError(f"history: {len(self.history)} rows for {self.generation} finished generations")
        if self.best_genome is None:
            if self.generation > 0:
                raise ValueError(f"best: missing after {self.generation} finished generations")
            return
        if self.best_genome.shape != (genome_length,):
            raise ValueError(f"best.genome: {self.best_genome.size} genes, the run's genomes have {genome_length}")
        if self.best_generation >= self.generation:
            raise ValueError(f"best.generation: {self.best_generation} is not one of the "
                             f"{self.generation} finished generations")


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name}: expected an integer >= 0, got {value!r}")
    return value


def _finite(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    return float(value)


def _finite_array(value, ndim: int, name: str) -> np.ndarray:
    shape = "a list of numbers" if ndim == 1 else "a list of equally long lists of numbers"
    if not isinstance(value, list):
        raise ValueError(f"{name}: expected {shape}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {shape}") from None
    if array.ndim != ndim or array.size == 0:
        raise ValueError(f"{name}: expected {shape}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: holds a non-finite number (NaN or infinity)")
    return array


def _pcg64_state(value) -> dict:
    """A state numpy's PCG64 accepts (what ``default_rng`` uses), else ValueError."""
    try:
        np.random.PCG64().state = value
    except (TypeError, ValueError, KeyError, OverflowError):
        raise ValueError("rng_state: not a numpy PCG64 bit-generator state") from None
    return value


def content_checksum(doc: dict) -> str:
    """SHA-256 of ``doc`` without its checksum, as canonical JSON (sorted keys, no spaces)."""
    body = {k: v for k, v in doc.items() if k != CHECKSUM_FIELD}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def _umask() -> int:
    """The process's umask (os.umask can only be read by setting it, so set it back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same directory, fsync, os.replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file 0600; a result file gets the mode open() would give it (0644
        # under the usual umask 022), so others who may read the folder may read the run.
        os.fchmod(fd, 0o666 & ~_umask())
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
    doc = state.to_json()
    doc[CHECKSUM_FIELD] = content_checksum(doc)
    atomic_write_text(path, json.dumps(doc))
    return path


def load_checkpoint(directory: Path, warn: Callable[[str], None] | None = None) -> EvolutionState:
    """The state saved in ``directory``; a one-line ``ValueError`` if there is none, it is
    unreadable, its checksum does not match or a field is wrong. ``warn`` gets one line for a
    checkpoint without a checksum (written before checksums; accepted)."""
    path = Path(directory) / CHECKPOINT_NAME
    if not path.is_file():
        raise ValueError(f"resume: no checkpoint at {path}; give the folder a run wrote (hil evolve prints it "
                         "at start, e.g. runs/evolve-ctrnn-<timestamp>)")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"resume: unreadable checkpoint {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"resume: {path} is not a checkpoint")
    if CHECKSUM_FIELD in doc:
        if doc[CHECKSUM_FIELD] != content_checksum(doc):
            raise ValueError(f"resume: bad checkpoint {path}: {CHECKSUM_FIELD}: does not match the content "
                             "(edited by hand or damaged)")
    elif warn is not None:
        warn(f"{path} has no {CHECKSUM_FIELD} (written by an older version): its fields are checked, "
             "hand edits cannot be detected")
    try:
        return EvolutionState.from_json(doc)
    except ValueError as exc:
        raise ValueError(f"resume: bad checkpoint {path}: {exc}") from None
