"""Evolution runs: determinism, checkpoint/resume, process pool and Dask equal to in-process."""
import numpy as np
import pytest

from controllers.champion import dumps_champion
from controllers.checkpoint import load_checkpoint
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.evolution import RunSettings, run_evolution
from controllers.executors import open_executor
from controllers.fitness import EpisodeConfig, draw_perturbations
from controllers.ga import GaConfig
from controllers.genome import CtrnnArch
from sim.posture import PostureParams


def _settings(arch="ctrnn-var", seed=3, generations=5):
    spec = {"arch": arch, "n_neurons": 8}
    return RunSettings(arch_spec=spec, ga=GaConfig(population=8, generations=generations),
                       episode=EpisodeConfig(episode_s=0.5, n_train_sets=2, n_heldout_sets=3, chunk_size=3),
                       seed=seed)


def test_same_seed_same_champion_byte_for_byte():
    a = run_evolution(_settings())
    b = run_evolution(_settings())
    c = run_evolution(_settings(seed=4))
    assert dumps_champion(a.champion) == dumps_champion(b.champion)
    assert dumps_champion(a.champion) != dumps_champion(c.champion)
    assert a.state.history == b.state.history
    assert len(a.state.history) == 5


@pytest.mark.parametrize("k", [1, 3])
def test_resume_from_checkpoint_ends_with_the_same_champion(tmp_path, k):
    settings = _settings()
    whole = run_evolution(settings, checkpoint_dir=tmp_path / "whole")
    part = run_evolution(settings, checkpoint_dir=tmp_path / "part", stop_after=k)
    assert not part.finished and part.champion is None
    state = load_checkpoint(tmp_path / "part")
    assert state.generation == k
    resumed = run_evolution(settings, state=state, checkpoint_dir=tmp_path / "part")
    assert dumps_champion(resumed.champion) == dumps_champion(whole.champion)
    assert resumed.state.history == whole.state.history
    final = load_checkpoint(tmp_path / "part")
    assert final.generation == 5 and final.population.tobytes() == whole.state.population.tobytes()


def test_resume_with_other_settings_is_refused(tmp_path):
    run_evolution(_settings(), checkpoint_dir=tmp_path, stop_after=1)
    with pytest.raises(ValueError, match="resume"):
        run_evolution(_settings(seed=9), state=load_checkpoint(tmp_path))


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no checkpoint"):
        load_checkpoint(tmp_path)


def _evaluation(executor):
    params = PostureParams()
    arch = CtrnnArch(7)
    genomes = arch.random(np.random.default_rng(0), 7)
    pert = draw_perturbations(np.random.default_rng(1), 2, params)
    return evaluate_population(executor, arch, genomes, pert,
                               EpisodeConfig(episode_s=0.4, chunk_size=2), params)


@pytest.mark.slow
def test_process_pool_equals_in_process():
    inline = _evaluation(InlineExecutor())
    with open_executor(workers=2) as pool:
        pooled = _evaluation(pool)
    assert pooled.score.tobytes() == inline.score.tobytes()
    assert pooled.fall_time_s.tobytes() == inline.fall_time_s.tobytes()


@pytest.mark.slow
def test_dask_local_cluster_equals_in_process():
    distributed = pytest.importorskip("distributed")
    inline = _evaluation(InlineExecutor())
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1", scheduler_port=0,
                                  dashboard_address=None) as cluster:
        url = cluster.scheduler_address.replace("tcp://", "dask://")
        with open_executor(url) as executor:
            remote = _evaluation(executor)
            run_remote = run_evolution(_settings(generations=2), executor=executor)
    assert remote.score.tobytes() == inline.score.tobytes()
    run_inline = run_evolution(_settings(generations=2))
    assert dumps_champion(run_remote.champion) == dumps_champion(run_inline.champion)


def test_unreachable_dask_scheduler_is_a_one_line_error():
    import socket
    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ValueError) as err:
        with open_executor(f"dask://127.0.0.1:{port}", timeout_s=0.5):
            pass
    assert "no Dask scheduler answers" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match="dask://HOST:PORT"):
        with open_executor("http://x"):
            pass
