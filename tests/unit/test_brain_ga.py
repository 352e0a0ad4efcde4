"""GA operators: tournament selection, crossover, mutation, generational replacement, determinism."""
import numpy as np
import pytest

from controllers.ga import GaConfig, gaussian_mutation, next_generation, tournament_select, uniform_crossover
from controllers.genome import CtrnnArch, FfnnArch


def test_tournament_prefers_fitter_individuals():
    rng = np.random.default_rng(0)
    fitness = np.arange(100, dtype=float)  # individual i has fitness i
    picks = tournament_select(fitness, rng, 20000, 3)
    # tournament of 3 from 100: P(winner = i) ~ 3 i^2 / 100^3, mean ~ 74.6 vs 49.5 for uniform picks
    assert 72.0 < picks.mean() < 77.0
    assert (picks >= 50).mean() > 0.85
    # size 1 is uniform selection
    uniform = tournament_select(fitness, rng, 20000, 1)
    assert 47.0 < uniform.mean() < 52.0


def test_tournament_winner_is_best_entrant():
    rng = np.random.default_rng(5)
    fitness = rng.normal(size=30)
    state = rng.bit_generator.state
    winners = tournament_select(fitness, rng, 50, 4)
    rng.bit_generator.state = state
    entrants = rng.integers(0, 30, (50, 4))
    np.testing.assert_array_equal(fitness[winners], fitness[entrants].max(axis=1))


def test_crossover_keeps_genes_from_parents_and_structure_from_first():
    rng = np.random.default_rng(1)
    a, b = np.zeros((5, 10)), np.ones((5, 10))
    c1, c2 = uniform_crossover(a, b, rng, n_genes=7)
    np.testing.assert_array_equal(c1 + c2, np.ones((5, 10)) * np.r_[np.ones(7), np.ones(3)])
    np.testing.assert_array_equal(c1[:, 7:], 0.0)
    np.testing.assert_array_equal(c2[:, 7:], 1.0)
    assert 0 < c1[:, :7].sum() < 35


def test_mutation_clipped_and_only_parameter_genes():
    rng = np.random.default_rng(2)
    pop = np.full((50, 12), 0.95)
    out = gaussian_mutation(pop, rng, n_genes=8, p_mutation=1.0, sigma=1.0)
    assert np.all(out <= 1.0) and np.all(out >= -1.0)
    np.testing.assert_array_equal(out[:, 8:], 0.95)
    assert np.all(out[:, :8] != 0.95)


def test_generational_replacement_and_elitism():
    arch = CtrnnArch(6)
    rng = np.random.default_rng(3)
    pop = arch.random(rng, 10)
    fitness = rng.random(10)
    children = next_generation(pop, fitness, rng, GaConfig(population=10, elitism=0), arch)
    assert children.shape == pop.shape
    elite = next_generation(pop, fitness, rng, GaConfig(population=10, elitism=2), arch)
    np.testing.assert_array_equal(elite[0], pop[np.argmax(fitness)])
    np.testing.assert_array_equal(elite[1], pop[np.argsort(fitness)[-2]])


@pytest.mark.parametrize("arch", [FfnnArch(2), CtrnnArch(7), CtrnnArch(9, variable=True)])
def test_same_seed_same_children(arch):
    def breed(seed):
        rng = np.random.default_rng(seed)
        pop = arch.random(rng, 9)
        fit = rng.random(9)
        for _ in range(5):
            pop = next_generation(pop, fit, rng, GaConfig(population=9), arch)
        return pop
    assert breed(4).tobytes() == breed(4).tobytes()
    assert breed(4).tobytes() != breed(5).tobytes()


def test_ga_config_rejects_bad_values():
    for kwargs, name in [({"population": 1}, "population"), ({"p_mutation": 1.5}, "p_mutation"),
                         ({"elitism": 50, "population": 50}, "elitism"), ({"tournament_size": 0}, "tournament_size")]:
        with pytest.raises(ValueError, match=name):
            GaConfig(**kwargs)
