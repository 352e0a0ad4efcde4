"""Structural mutation of the variable-size CTRNN keeps every genome valid."""
import numpy as np
from hypothesis import given, settings, strategies as st

from controllers.networks import MIN_NEURONS
from controllers.ga import GaConfig, next_generation
from controllers.genome import CtrnnArch


@settings(max_examples=25, deadline=None)
@given(n_max=st.integers(6, 12), seed=st.integers(0, 2**32 - 1),
       p_add=st.floats(0, 1), p_remove=st.floats(0, 1), rounds=st.integers(1, 6))
def test_structural_mutation_keeps_genomes_valid(n_max, seed, p_add, p_remove, rounds):
    arch = CtrnnArch(n_max, variable=True)
    rng = np.random.default_rng(seed)
    pop = arch.random(rng, 8)
    arch.validate(pop)
    for _ in range(rounds):
        before = arch.n_neurons_active(pop)
        pop = arch.structural_mutation(pop, rng, p_add, p_remove)
        arch.validate(pop)
        after = arch.n_neurons_active(pop)
        assert np.all(np.abs(after - before) <= 1) and np.all(after >= MIN_NEURONS)
        assert np.all(after <= n_max)
        # decoding and one controller step work for every genome
        ctl = arch.controller(pop)
        ctl.reset(8)
        assert np.all(np.isfinite(ctl.step(np.full((8, 4), 14.7), 0.001)))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_ga_generations_keep_var_genomes_valid(seed):
    arch = CtrnnArch(10, variable=True)
    rng = np.random.default_rng(seed)
    pop = arch.random(rng, 12)
    cfg = GaConfig(population=12, p_add_neuron=0.5, p_remove_neuron=0.5, p_mutation=0.3)
    for _ in range(4):
        pop = next_generation(pop, rng.random(12), rng, cfg, arch)
        arch.validate(pop)


def test_structural_mutation_adds_and_removes():
    arch = CtrnnArch(10, variable=True)
    rng = np.random.default_rng(0)
    pop = arch.random(rng, 200)
    grown = arch.structural_mutation(pop, rng, 1.0, 0.0)
    shrunk = arch.structural_mutation(pop, rng, 0.0, 1.0)
    full = arch.n_neurons_active(pop) == 10
    minimal = arch.n_neurons_active(pop) == MIN_NEURONS
    np.testing.assert_array_equal(arch.n_neurons_active(grown)[~full], arch.n_neurons_active(pop)[~full] + 1)
    np.testing.assert_array_equal(arch.n_neurons_active(shrunk)[~minimal], arch.n_neurons_active(pop)[~minimal] - 1)
