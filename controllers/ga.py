"""The genetic algorithm of the seed paper (§3.1): tournament selection, generational replacement.

One generation: ``P`` children replace all ``P`` parents (generational replacement; ``elitism``
copies the best ``e`` unchanged, 0 by default as in the paper). Each pair of children comes from
two parents picked by tournament (the fittest of ``tournament_size`` drawn uniformly with
replacement), uniform crossover with probability ``p_crossover`` (parameter genes; structural
genes come from the first parent), Gaussian mutation of each parameter gene with probability
``p_mutation`` and standard deviation ``mutation_sigma`` (clipped to [-1, 1]), then the
architecture's structural mutation (add / remove a neuron; a no-op for fixed-size nets).
All randomness comes from the one ``numpy.random.Generator`` passed in: same state, same children.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class GaConfig:
    population: int = 50
    generations: int = 30
    tournament_size: int = 3
    p_crossover: float = 0.7
    p_mutation: float = 0.05
    mutation_sigma: float = 0.2
    elitism: int = 0
    p_add_neuron: float = 0.05
    p_remove_neuron: float = 0.05

    def __post_init__(self) -> None:
        if not isinstance(self.population, int) or self.population < 2:
            raise ValueError(f"population: must be an integer >= 2, got {self.population!r}")
        if not isinstance(self.generations, int) or self.generations < 1:
            raise ValueError(f"generations: must be an integer >= 1, got {self.generations!r}")
        if not isinstance(self.tournament_size, int) or self.tournament_size < 1:
            raise ValueError(f"tournament_size: must be an integer >= 1, got {self.tournament_size!r}")
        for name in ("p_crossover", "p_mutation", "p_add_neuron", "p_remove_neuron"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}: must be a probability in [0, 1], got {value!r}")
        if not self.mutation_sigma >= 0.0:
            raise ValueError(f"mutation_sigma: must be >= 0, got {self.mutation_sigma!r}")
        if not isinstance(self.elitism, int) or not 0 <= self.elitism < self.population:
            raise ValueError(f"elitism: must be an integer in [0, population), got {self.elitism!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def tournament_select(fitness: np.ndarray, rng: np.random.Generator, count: int,
                      tournament_size: int) -> np.ndarray:
    """Indices of ``count`` winners, each the fittest of ``tournament_size`` uniform draws
    (ties go to the first drawn)."""
    fitness = np.asarray(fitness, dtype=float)
    entrants = rng.integers(0, fitness.size, (count, tournament_size))
    return entrants[np.arange(count), np.argmax(fitness[entrants], axis=1)]


def uniform_crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator,
                      n_genes: int) -> tuple[np.ndarray, np.ndarray]:
    """Two children of parent rows ``a``, ``b`` (each (k, L)) swapping each of the first ``n_genes``
    genes with probability 1/2; the remaining (structural) genes stay with their parent."""
    swap = rng.random((a.shape[0], n_genes)) < 0.5
    c1, c2 = a.copy(), b.copy()
    c1[:, :n_genes] = np.where(swap, b[:, :n_genes], a[:, :n_genes])
    c2[:, :n_genes] = np.where(swap, a[:, :n_genes], b[:, :n_genes])
    return c1, c2


def gaussian_mutation(pop: np.ndarray, rng: np.random.Generator, n_genes: int,
                      p_mutation: float, sigma: float) -> np.ndarray:
    """Add N(0, sigma) to each of the first ``n_genes`` genes with probability ``p_mutation``; clip."""
    out = pop.copy()
    hit = rng.random((pop.shape[0], n_genes)) < p_mutation
    noise = rng.normal(0.0, sigma, (pop.shape[0], n_genes))
    out[:, :n_genes] = np.clip(out[:, :n_genes] + np.where(hit, noise, 0.0), -1.0, 1.0)
    return out


def next_generation(pop: np.ndarray, fitness: np.ndarray, rng: np.random.Generator,
                    config: GaConfig, arch) -> np.ndarray:
    """The children that replace ``pop`` (generational replacement, see the module doc)."""
    pop = np.asarray(pop, dtype=float)
    size = pop.shape[0]
    fitness = np.asarray(fitness, dtype=float)
    if fitness.shape != (size,):
        raise ValueError(f"fitness: expected shape ({size},), got {fitness.shape}")
    n_genes = arch.n_param_genes
    n_children = size - config.elitism
    n_pairs = (n_children + 1) // 2
    parents = tournament_select(fitness, rng, 2 * n_pairs, config.tournament_size)
    a, b = pop[parents[0::2]], pop[parents[1::2]]
    c1, c2 = uniform_crossover(a, b, rng, n_genes)
    cross = rng.random(n_pairs) < config.p_crossover
    c1 = np.where(cross[:, None], c1, a)
    c2 = np.where(cross[:, None], c2, b)
    children = np.empty((2 * n_pairs, pop.shape[1]))
    children[0::2], children[1::2] = c1, c2
    children = children[:n_children]
    children = gaussian_mutation(children, rng, n_genes, config.p_mutation, config.mutation_sigma)
    children = arch.structural_mutation(children, rng, config.p_add_neuron, config.p_remove_neuron)
    if config.elitism:
        elite = np.argsort(-fitness, kind="stable")[:config.elitism]
        children = np.concatenate([pop[elite], children], axis=0)
    return children
