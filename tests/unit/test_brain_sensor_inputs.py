"""Input scaling around the rest load, settled initial neuron states, and the sensor path
(delay, noise, quantization) of the batched evaluation."""
import json
import math

import numpy as np
import pytest

from controllers import libm, sensor
from controllers.champion import champion_document, dumps_champion, load_controller
from controllers.networks import initial_outputs
from controllers.evaluate import InlineExecutor, evaluate_population, run_episodes_numpy
from controllers.fitness import EpisodeConfig, draw_perturbations
from controllers.genome import make_arch, rest_corner_forces_n
from sim.posture import PostureParams

PARAMS = PostureParams()


def test_rest_inputs_are_zero_at_the_rest_posture():
    rest = rest_corner_forces_n()
    np.testing.assert_allclose(rest, [26.0716, 3.3584, 3.3584, 26.0716], atol=1e-4)
    arch = make_arch("ffnn", inputs="rest")
    genome = np.zeros((1, arch.genome_length))
    genome[0, 0] = 0.5  # tau_x = 10 Nm * tanh(4 * u_0)
    ctl = arch.controller(genome)
    ctl.reset(1)
    assert ctl.step(np.array([rest]), 0.001)[0, 0] == 0.0
    one_newton_more = np.array([rest]) + np.array([[1.0, 0, 0, 0]])
    assert ctl.step(one_newton_more, 0.001)[0, 0] == pytest.approx(10.0 * math.tanh(4.0))


def test_share_inputs_keep_the_old_scaling():
    arch = make_arch("ctrnn", inputs="share")
    assert arch.spec() == {"arch": "ctrnn", "n_neurons": 8}
    p = arch.decode(arch.random(np.random.default_rng(0), 2))
    np.testing.assert_allclose(p.offsets_n, [6 * 9.81 / 4] * 4)


def test_settled_initial_outputs_follow_the_network_from_zero():
    arch = make_arch("ctrnn", inputs="rest", settle_s=0.05)
    genomes = arch.random(np.random.default_rng(2), 3)
    p = arch.decode(genomes)
    x = np.zeros((3, 8))
    alpha = -libm.expm1(-1e-3 / p.taus_s)     # the C library's, as the controllers compute it
    for _ in range(50):
        z = np.einsum("mj,mij->mi", x, p.weights) + p.biases
        x = x + alpha * (libm.tanh(p.gains[:, None] * z) - x)
    np.testing.assert_allclose(initial_outputs(p), x, rtol=1e-12, atol=1e-15)
    ctl = arch.controller(genomes)
    ctl.reset(6)
    np.testing.assert_array_equal(ctl.state[:, 1], x)
    assert not np.allclose(x, 0.0)


def test_champion_file_keeps_offsets_and_settling(tmp_path):
    arch = make_arch("ctrnn", inputs="rest", settle_s=0.1)
    genome = arch.random(np.random.default_rng(4), 1)[0]
    doc = champion_document(arch, genome, seed=0, fitness={"train": 0.1, "heldout": None}, ga={},
                            episode={}, command=None)
    path = tmp_path / "c.json"
    path.write_text(dumps_champion(doc))
    assert json.loads(path.read_text())["parameters"]["force_offset_n"] == list(rest_corner_forces_n())
    loaded, _ = load_controller(path)
    direct = arch.controller(genome[None])
    loaded.reset(1)
    direct.reset(1)
    forces = np.array([rest_corner_forces_n()]) + 0.3
    for _ in range(5):
        np.testing.assert_array_equal(loaded.step(forces, 1e-3), direct.step(forces, 1e-3))


def test_noise_is_standard_normal_and_the_same_in_numpy_and_numba():
    keys = sensor.noise_keys(draw_perturbations(np.random.default_rng(0), 3, PARAMS))
    assert len(set(keys.tolist())) == 3
    forces = np.full((3, 4), 10.0)
    draws = np.array([sensor.measure_numpy(forces, keys, s, 1.0, 0.0) - 10.0 for s in range(3000)])
    assert abs(draws.mean()) < 0.05 and abs(draws.std() - 1.0) < 0.05
    for s in (0, 7, 2999):
        njit = [[sensor.measure(10.0, keys[r], s, j, 1.0, 0.0) for j in range(4)] for r in range(3)]
        np.testing.assert_array_equal(np.array(njit), sensor.measure_numpy(forces, keys, s, 1.0, 0.0))
    q = sensor.measure_numpy(np.array([[1.009, 1.011, -0.031, 0.0]]), keys[:1], 0, 0.0, 0.02)
    np.testing.assert_allclose(q, [[1.0, 1.02, -0.04, 0.0]])


class _Recorder:
    """A controller that records what it reads and holds the static torque."""

    def __init__(self, log):
        self.log = log

    def reset(self, n):
        self.n = n

    def select(self, nets):
        return self

    def step(self, forces, dt_s):
        self.log.append(np.array(forces))
        return np.tile([0.0, -6.8117], (forces.shape[0], 1))


def test_delay_line_hands_the_controller_the_reading_of_d_steps_ago():
    sets = draw_perturbations(np.random.default_rng(1), 2, PARAMS)
    plain, late = [], []
    run_episodes_numpy(_Recorder(plain), sets, PARAMS, EpisodeConfig(episode_s=0.05))
    run_episodes_numpy(_Recorder(late), sets, PARAMS, EpisodeConfig(episode_s=0.05, input_delay_steps=3))
    for s in range(3):
        np.testing.assert_allclose(late[s], np.tile(rest_corner_forces_n(), (2, 1)), atol=1e-12)
    for s in range(3, 50):
        np.testing.assert_array_equal(late[s], plain[s - 3])


def _gentle(arch, count):
    """Nets with small random weights whose tau_y output sits at the static -6.81 Nm: they read
    the forces but stay up for a while (gain gene 0 = b 1; the output tanh(8 g) = -0.681)."""
    genomes = arch.random(np.random.default_rng(5), count) * 0.002
    hold = math.atanh(-0.681) / 8.0
    if arch.name == "ffnn":
        genomes[:, arch.genome_length - 2:] = [0.0, hold]
    else:
        n = arch.n_neurons
        genomes[:, n * n + 2 * n] = 0.0
        genomes[:, n * n + 4:n * n + 6] = [0.0, hold]
        genomes[:, n * n + n + 5] = -1.0  # tau 5 ms
    return genomes


@pytest.mark.parametrize("arch_name", ["ctrnn", "ffnn"])
def test_engines_agree_through_the_sensor_path(arch_name):
    arch = make_arch(arch_name, inputs="rest", settle_s=0.02 if arch_name == "ctrnn" else 0.0)
    genomes = _gentle(arch, 4)
    sets = draw_perturbations(np.random.default_rng(6), 2, PARAMS)
    ep = dict(episode_s=0.6, input_delay_steps=2, force_noise_n=0.05, force_quantum_n=0.02)
    runs = [evaluate_population(InlineExecutor(), arch, genomes, sets, EpisodeConfig(engine=e, **ep), PARAMS)
            for e in ("numpy", "fused")]
    np.testing.assert_allclose(runs[1].score, runs[0].score, rtol=1e-9)
    np.testing.assert_array_equal(runs[1].fall_time_s, runs[0].fall_time_s)
    assert runs[0].robot_steps > 8 * 100
    plain = evaluate_population(InlineExecutor(), arch, genomes, sets, EpisodeConfig(episode_s=0.6), PARAMS)
    assert not np.array_equal(plain.score, runs[1].score)


def test_episode_config_rejects_bad_sensor_settings():
    for bad in (dict(input_delay_steps=-1), dict(input_delay_steps=1.5), dict(force_noise_n=-0.1),
                dict(force_quantum_n=float("nan"))):
        with pytest.raises(ValueError):
            EpisodeConfig(**bad)
