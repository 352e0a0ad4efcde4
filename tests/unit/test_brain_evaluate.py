"""Evaluation: numpy engine against the public plant, fused numba against numpy, early exit."""
import math

import numpy as np
import pytest

from controllers.evaluate import InlineExecutor, evaluate_population, run_episodes_numpy
from controllers.fitness import EpisodeConfig, draw_perturbations
from controllers.genome import CtrnnArch, FfnnArch
from sim.posture import PostureParams, PosturePlant

PARAMS = PostureParams()


def _population(arch, n, seed, scale=1.0):
    pop = arch.random(np.random.default_rng(seed), n)
    pop[:, :arch.n_param_genes] *= scale
    return pop


def test_numpy_engine_matches_a_plain_loop_over_the_public_plant():
    arch = CtrnnArch(7)
    genomes = _population(arch, 3, 0, scale=0.3)
    pert = draw_perturbations(np.random.default_rng(1), 3, PARAMS)
    episode = EpisodeConfig(episode_s=0.6, engine="numpy")
    score, fall, _ = run_episodes_numpy(arch.controller(genomes), pert, PARAMS, episode)
    # the same thing by hand, no compaction: PosturePlant + controller, integrand while up
    plant = PosturePlant(PARAMS, n=3, perturbation=pert)
    ctl = arch.controller(genomes)
    ctl.reset(3)
    d_ref = math.radians(1.0)
    want = np.zeros(3)
    want_fall = np.full(3, np.inf)
    for s in range(600):
        was_up = ~plant.fallen
        plant.step(ctl.step(plant.corner_forces_n, PARAMS.dt_s))
        leg = plant.leg_angles_rad
        dev = np.hypot(leg[:, 0], leg[:, 1] - math.radians(10.0))
        up = ~plant.fallen
        want[up] += 1e-3 * d_ref / (d_ref + dev[up])
        want_fall[was_up & plant.fallen] = (s + 1) * 1e-3
    np.testing.assert_allclose(score, want / 0.6, rtol=1e-12)
    np.testing.assert_array_equal(fall, want_fall)


# Random genomes close violently unstable loops through the foot springs: a rounding-level
# difference (einsum vs loop summation order) grows ~30x per 10 ms, so engines are compared over
# 20 ms for random genomes (and over whole episodes for an evolved, stable champion in
# tests/integration/test_brain_evolve_cli.py).
@pytest.mark.parametrize("arch", [CtrnnArch(8), CtrnnArch(10, variable=True), FfnnArch(0), FfnnArch(3)])
def test_fused_kernel_matches_numpy(arch):
    genomes = _population(arch, 6, 2)
    pert = draw_perturbations(np.random.default_rng(3), 2, PARAMS)
    runs = {engine: evaluate_population(InlineExecutor(), arch, genomes, pert,
                                        EpisodeConfig(episode_s=0.02, engine=engine, chunk_size=4), PARAMS)
            for engine in ("numpy", "fused")}
    np.testing.assert_allclose(runs["fused"].score, runs["numpy"].score, rtol=1e-9)
    np.testing.assert_array_equal(runs["fused"].fall_time_s, runs["numpy"].fall_time_s)
    assert runs["fused"].robot_steps == runs["numpy"].robot_steps


def test_fused_and_numpy_identical_first_steps():
    arch = CtrnnArch(8)
    genomes = _population(arch, 4, 9)
    pert = draw_perturbations(np.random.default_rng(3), 2, PARAMS)
    runs = [evaluate_population(InlineExecutor(), arch, genomes, pert,
                                EpisodeConfig(episode_s=0.003, engine=engine), PARAMS)
            for engine in ("numpy", "fused")]
    np.testing.assert_array_equal(runs[0].score, runs[1].score)


def test_fallen_robots_leave_the_batch():
    arch = CtrnnArch(6)
    genomes = _population(arch, 4, 6)
    pert = draw_perturbations(np.random.default_rng(7), 2, PARAMS)
    episode = EpisodeConfig(episode_s=3.0, engine="fused")
    result = evaluate_population(InlineExecutor(), arch, genomes, pert, episode, PARAMS)
    fell = np.isfinite(result.fall_time_s)
    assert fell.any()
    # robot-steps simulated = sum of each robot's time up (a fall's step counts)
    up_steps = np.where(fell, np.round(result.fall_time_s * 1000), 3000).sum()
    assert result.robot_steps == int(up_steps)
    assert np.all(result.score[fell] <= result.fall_time_s[fell] / 3.0)
    assert np.all((result.score >= 0) & (result.score <= 1))


def test_held_posture_scores_near_one():
    # a controller is not needed to check the integrand: the foot-fixed, perturbation-free leg
    # held by the exact static torque stays put -> score 1 (through the numpy engine).
    class Static:
        def reset(self, n):
            self.n = n

        def step(self, forces, dt_s):
            return np.tile([0.0, -5.0 * 9.81 * 0.8 * math.sin(math.radians(10.0))], (self.n, 1))

    params = PostureParams(foot_fixed=True)
    score, fall, steps = run_episodes_numpy(Static(), np.zeros((2, 8)), params, EpisodeConfig(episode_s=0.5))
    np.testing.assert_allclose(score, 1.0, atol=1e-6)
    assert np.all(np.isinf(fall)) and steps == 1000


def test_bad_perturbation_shape():
    arch = CtrnnArch(6)
    with pytest.raises(ValueError, match="perturbations"):
        evaluate_population(InlineExecutor(), arch, _population(arch, 2, 0), np.zeros((2, 7)),
                            EpisodeConfig(episode_s=0.01))


def test_fused_cache_is_flushed_when_the_plant_source_changes():
    from controllers import fused
    from sim.numba_cache import flush_if_sources_changed, source_hash, stamp_path
    marker = stamp_path(fused._CACHED, fused._STAMP_NAME)
    marker.write_text("stale")
    flushed = []
    original = [d._cache.flush for d in fused._CACHED]
    try:
        for d in fused._CACHED:
            d._cache.flush = lambda d=d: flushed.append(d)
        assert flush_if_sources_changed(fused._CACHED, fused._CACHE_SOURCES, fused._STAMP_NAME)
    finally:
        for d, f in zip(fused._CACHED, original):
            d._cache.flush = f
    assert flushed == list(fused._CACHED)
    assert marker.read_text() == source_hash(fused._CACHE_SOURCES)
    # the stamp matches now: nothing flushed again
    assert not flush_if_sources_changed(fused._CACHED, fused._CACHE_SOURCES, fused._STAMP_NAME)
    assert len(flushed) == 2


def test_the_robot_kernels_cache_stamp_covers_the_dbc(tmp_path):
    # the firmware core compiles the DBC's bits and scales in as constants: an edited robot.dbc
    # must flush the cached kernels, as an edited source does
    import dbc
    from hil.robot import kernels
    from sim.numba_cache import data_file, source_hash
    assert str(dbc.DEFAULT_DBC_PATH) in [m.__file__ for m in kernels.CACHE_SOURCES]
    copy = tmp_path / "robot.dbc"
    copy.write_bytes(dbc.DEFAULT_DBC_PATH.read_bytes())
    before = source_hash([data_file(copy)])
    copy.write_bytes(copy.read_bytes().replace(b"OPERATIONAL", b"OPERATING__", 1))
    assert source_hash([data_file(copy)]) != before
