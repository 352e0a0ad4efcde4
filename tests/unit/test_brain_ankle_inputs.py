"""Beyond the paper: CTRNNs that read the four corner forces and the two ankle angles
(``sensors="forces+ankle"``): scaling, both engines through the sensor path, the champion file."""
import json
import math

import numpy as np
import pytest

from controllers import sensor
from controllers.champion import (
    bundled_champion_path, champion_document, controller_from_document, dumps_champion, load_controller)
from controllers.networks import FORCE_INPUT_NAMES
from controllers.evaluate import InlineExecutor, evaluate_population
from controllers.fitness import EpisodeConfig, draw_perturbations
from controllers.genome import arch_from_spec, make_arch, rest_ankle_angles_rad, rest_corner_forces_n
from hil.cli import main
from sim.posture import PostureParams, PosturePlant

PARAMS = PostureParams()
REST_X = np.array([list(rest_corner_forces_n()) + list(rest_ankle_angles_rad())])


def _ankle_arch(name="ctrnn", **kw):
    return make_arch(name, inputs="rest", sensors="forces+ankle", **kw)


def test_rest_ankle_angles_are_leg_minus_foot_of_the_rest_posture():
    plant = PosturePlant(PARAMS, n=1, perturbation=0)
    np.testing.assert_allclose(rest_ankle_angles_rad(), plant.ankle_angles_rad[0], atol=1e-15)
    qx, qy = rest_ankle_angles_rad()
    assert qx == 0.0 and 5.0 < math.degrees(qy) < 6.0   # 10 deg leg pitch minus the foot's ~4.3 deg


def test_spec_round_trip_genome_layout_and_old_specs():
    arch = _ankle_arch()
    assert arch.n_neurons == 8 and arch.genome_length == make_arch("ctrnn", inputs="rest").genome_length + 16
    spec = arch.spec()
    assert spec["sensors"] == "forces+ankle" and spec["ankle_ref_rad"] == math.radians(1.0)
    assert arch_from_spec(json.loads(json.dumps(spec))) == arch
    old = make_arch("ctrnn", inputs="rest").spec()
    assert "sensors" not in old and not arch_from_spec(old).reads_ankle
    assert _ankle_arch("ctrnn-var").genome_length == 12 * 12 + 2 * 12 + 1 + 24 + 12
    with pytest.raises(ValueError, match="CTRNN"):
        make_arch("ffnn", sensors="forces+ankle")
    with pytest.raises(ValueError, match="sensors"):
        make_arch("ctrnn", sensors="ankle")


def test_ankle_inputs_enter_every_neuron_with_their_weights():
    arch = _ankle_arch(ankle_scale_deg=0.5)
    n = arch.n_neurons
    genome = np.zeros(arch.genome_length)
    genome[n * n + n:n * n + 2 * n] = -1.0       # tau 5 ms everywhere
    genome[n * n + 2 * n] = 0.0                  # gain 1
    v = genome[n * n + 2 * n + 1:].reshape(n, 2)
    v[4] = [-0.25, 0.0]                          # weight -2 of the roll input into output neuron 4
    v[5] = [0.0, 0.125]                          # weight +1 of the pitch input into output neuron 5
    ctl = arch.controller(genome)
    ctl.reset(1)
    x = REST_X.copy()
    x[0, 4] += math.radians(0.1)                 # 0.1 deg = 0.2 input units at 0.5 deg per unit
    x[0, 5] -= math.radians(0.05)
    out = ctl.step(x, 1e-3)
    alpha = -math.expm1(-1e-3 / 0.005)
    np.testing.assert_allclose(out[0], 10.0 * alpha * np.tanh([-2.0 * 0.2, 1.0 * -0.1]), rtol=1e-12)
    assert np.all(ctl.state[0, 0, [0, 1, 2, 3, 6, 7]] == 0.0)   # no other neuron is driven
    assert ctl.n_inputs == 6 and ctl.input_names[:4] == FORCE_INPUT_NAMES
    assert ctl.input_names[4:] == ("ankle_angle_x_rad", "ankle_angle_y_rad")
    with pytest.raises(ValueError, match="expected shape"):
        ctl.step(REST_X[:, :4], 1e-3)


def _gentle(arch, p, seed):
    genomes = arch.random(np.random.default_rng(seed), p)
    genomes[:, :arch.n_param_genes] *= 0.3
    return genomes


@pytest.mark.parametrize("name", ["ctrnn", "ctrnn-var"])
def test_engines_agree_plain_and_through_the_sensor_path(name):
    arch = _ankle_arch(name, n_neurons=9)
    genomes = _gentle(arch, 4, 3)
    sets = draw_perturbations(np.random.default_rng(4), 2, PARAMS)
    paths = [dict(), dict(input_delay_steps=2, force_noise_n=0.01, force_quantum_n=0.02, angle_noise_deg=0.02,
                          angle_quantum_deg=0.05)]
    scores = []
    for path in paths:
        runs = [evaluate_population(InlineExecutor(), arch, genomes, sets,
                                    EpisodeConfig(episode_s=0.3, engine=e, chunk_size=3, **path), PARAMS)
                for e in ("numpy", "fused")]
        np.testing.assert_allclose(runs[1].score, runs[0].score, rtol=1e-9)
        np.testing.assert_array_equal(runs[1].fall_time_s, runs[0].fall_time_s)
        assert runs[1].robot_steps == runs[0].robot_steps > 8 * 50
        scores.append(runs[0].score)
    assert not np.array_equal(scores[0], scores[1])


def test_angle_sensor_numpy_matches_njit_and_quantizes_to_the_bus_step():
    keys = sensor.noise_keys(draw_perturbations(np.random.default_rng(1), 3, PARAMS))
    angles = np.random.default_rng(2).normal(0.0, 0.1, (3, 2))
    q = math.radians(0.05)
    got = sensor.measure_angles_numpy(angles, keys, 17, math.radians(0.02), q)
    want = [[sensor.measure_angle(angles[r, j], keys[r], 17, j, math.radians(0.02), q) for j in range(2)]
            for r in range(3)]
    np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(got / q, np.round(got / q), atol=1e-9)
    # the angle noise is not the force noise of the same key, step and index
    forces = sensor.measure_numpy(np.zeros((3, 4)), keys, 17, 1.0, 0.0)[:, :2]
    assert not np.allclose(sensor.measure_angles_numpy(np.zeros((3, 2)), keys, 17, 1.0, 0.0), forces)


def test_episode_config_angle_fields():
    assert "angle_quantum_deg" not in EpisodeConfig().to_dict()
    ep = EpisodeConfig(angle_quantum_deg=0.05)
    assert ep.to_dict()["angle_quantum_deg"] == 0.05 and ep.sensor_model
    assert EpisodeConfig(**ep.to_dict()) == ep
    with pytest.raises(ValueError, match="angle_noise_deg"):
        EpisodeConfig(angle_noise_deg=-1.0)


def test_champion_file_version_2_records_the_inputs(tmp_path):
    arch = _ankle_arch()
    genome = _gentle(arch, 1, 8)[0]
    doc = champion_document(arch, genome, seed=1, fitness={"train": 0.5, "heldout": None}, ga={}, episode={},
                            command=None)
    assert doc["schema_version"] == 2 and doc["inputs"] == ["corner_forces_n", "ankle_angles_rad"]
    path = tmp_path / "c.json"
    path.write_text(dumps_champion(doc))
    ctl, _ = load_controller(path)
    ref = arch.controller(genome)
    ctl.reset(1), ref.reset(1)
    x = REST_X + [[0.3, -0.2, 0.1, 0.0, 0.004, -0.003]]
    for _ in range(5):
        np.testing.assert_array_equal(ctl.step(x, 1e-3), ref.step(x, 1e-3))
    assert ctl.input_names == ref.input_names and ctl.n_inputs == 6
    bad = dict(doc, inputs=["ankle_angles_rad"])
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="inputs"):
        load_controller(path)


def test_version_1_files_load_as_forces_only():
    ctl, doc = load_controller(bundled_champion_path())
    assert doc["schema_version"] == 1 and "inputs" not in doc
    assert ctl.n_inputs == 4 and ctl.input_names == FORCE_INPUT_NAMES and ctl.sensors == "forces"
    forces_only = make_arch("ctrnn", inputs="rest")
    doc = champion_document(forces_only, forces_only.random(np.random.default_rng(0), 1)[0], seed=0,
                            fitness={}, ga={}, episode={}, command=None)
    assert doc["schema_version"] == 1 and "inputs" not in doc
    assert controller_from_document(doc).n_inputs == 4


def test_cli_sensors_flags(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evolve", "--sensors", "forces+ankle", "--ankle-scale-deg", "0.5", "--population", "4",
                 "--generations", "1", "--episode-s", "0.2", "--train-sets", "1", "--heldout-sets", "1",
                 "--input-delay-steps", "1", "--angle-quantum-deg", "0.05", "--out", str(out)]) == 0
    ctl, doc = load_controller(out / "champion.json")
    assert doc["inputs"] == ["corner_forces_n", "ankle_angles_rad"] and ctl.n_inputs == 6
    assert "--sensors forces+ankle --ankle-scale-deg 0.5" in doc["command"]
    assert "--angle-noise-deg 0.0 --angle-quantum-deg 0.05" in doc["command"]
    assert doc["episode"]["angle_quantum_deg"] == 0.05
    capsys.readouterr()
    for argv, words in ((["--arch", "ffnn", "--sensors", "forces+ankle"], "CTRNN"),
                        (["--angle-quantum-deg", "0.05"], "forces+ankle"),
                        (["--ankle-scale-deg", "0.5"], "forces+ankle")):
        assert main(["evolve", "--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err


def test_leg_p_design_holds_the_posture_and_seeds_the_population():
    from controllers.designed import designed_population, leg_angle_p_genome
    from controllers.evolution import RunSettings, initial_state
    from controllers.ga import GaConfig
    arch = _ankle_arch()
    genome = leg_angle_p_genome(arch)
    sets = np.vstack([np.zeros((1, 8)), draw_perturbations(np.random.default_rng(1), 3, PARAMS)])
    r = evaluate_population(InlineExecutor(), arch, genome[None], sets, EpisodeConfig(episode_s=3.0), PARAMS)
    assert r.survived.all() and r.score[0, 0] > 0.9          # held within ~0.1 deg without perturbation
    random = evaluate_population(InlineExecutor(), arch, arch.random(np.random.default_rng(0), 4), sets,
                                 EpisodeConfig(episode_s=3.0), PARAMS)
    assert not random.survived.any()
    pop = designed_population(arch, np.random.default_rng(0), 5, 0.02)
    assert np.array_equal(pop[0], genome) and np.all(np.abs(pop) <= 1.0)
    assert 0.0 < np.abs(pop[1:] - genome).max() < 0.2
    settings = RunSettings(arch_spec=arch.spec(), ga=GaConfig(population=5, generations=1),
                           episode=EpisodeConfig(), seed=3, init="leg-p", init_sigma=0.02)
    assert np.array_equal(initial_state(settings).population[0], genome)
    assert RunSettings.from_json(settings.to_json()) == settings
    plain = RunSettings(arch_spec=arch.spec(), ga=GaConfig(), episode=EpisodeConfig(), seed=3)
    assert "init" not in plain.to_json()
    with pytest.raises(ValueError, match="leg-p"):
        leg_angle_p_genome(make_arch("ctrnn", inputs="rest"))


def test_cli_init_flags(tmp_path, capsys):
    for argv, words in ((["--init", "leg-p"], "forces+ankle"),
                        (["--init-sigma", "0.1"], "init_sigma"),
                        (["--sensors", "forces+ankle", "--init", "leg-p", "--init-sigma", "-1"], "init_sigma")):
        assert main(["evolve", "--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err
