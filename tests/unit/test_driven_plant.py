"""hil.brain.driven_plant: the batched posture plant behind the firmware, the drive and the sensors."""
import math

import numpy as np
import pytest

from hil.brain.driven_plant import DrivenPosturePlant, run_episodes_driven
from sim.posture import PostureParams, PosturePlant

PERT = np.array([0.3, 2.0, -0.2, 3.0, 0.4, 1.5, 0.3, 2.5])
HOLD_Y = -6.81 * 0.3          # a third of the static hold torque: the leg tips back slowly


def _script(k):
    t = k * 1e-3
    return np.array([0.3 * math.sin(2 * math.pi * 2 * t), HOLD_Y + math.sin(2 * math.pi * 3 * t)])


def _drive(plant, steps):
    legs = np.empty((steps, plant.n, 2))
    for k in range(steps):
        plant.step(np.tile(_script(k), (plant.n, 1)))
        legs[k] = plant.leg_angles_rad
    return legs


def test_boot_reading_then_calibrated_packed_forces():
    p = DrivenPosturePlant(n=2, seed=0, perturbation=0)
    for _ in range(2):   # the boot tick's Corners frame (the MCU samples at its boot tick), the next
        f, true = p.corner_forces_n, p.true_corner_forces_n
        assert np.all(true > 1.0)                                 # the robot stands on the plate
        assert np.all(np.abs(f - true) < 0.2)                     # 0.061 N counts, ~0.02 N noise
        raw = f / 0.02
        np.testing.assert_allclose(raw, np.rint(raw), atol=1e-9)  # DBC packing, 0.02 N per raw
        p.step(np.zeros((2, 2)))


def test_command_acts_one_tick_late_and_first_tick_is_braked():
    a = DrivenPosturePlant(n=1, seed=0, perturbation=0, sensor_noise=False)
    b = DrivenPosturePlant(n=1, seed=0, perturbation=0, sensor_noise=False)
    a.step([[0.0, 5.0]])          # tick 0: the MCU boots, bridges braked: no current either way
    b.step([[0.0, 0.0]])
    assert np.all(a.motor_currents_a == 0.0)
    np.testing.assert_array_equal(a.state, b.state)
    a.step([[0.0, 0.0]])          # tick 1: a's 5 Nm of tick 0 now drives the pitch actuators
    b.step([[0.0, 0.0]])
    assert np.all(a.motor_currents_a > 0.1)               # both actuators of the pair push pitch
    assert not np.array_equal(a.state, b.state)
    a.step([[0.0, 0.0]])
    b.step([[0.0, 0.0]])
    assert a.leg_angles_rad[0, 1] > b.leg_angles_rad[0, 1]   # +tau_y drives the leg angle b up


def test_no_setpoint_keeps_the_bridges_braked():
    """step(None): the Brain skipped the tick (no JointState yet); the MCU has had no setpoint and
    stays braked (the firmware's MODE_OFF), then a command acts one tick after it was sent."""
    a, braked = (DrivenPosturePlant(n=1, seed=0, perturbation=0, sensor_noise=False) for _ in range(2))
    a.step(None)                                         # tick 0: booting
    braked.step(None)
    a.step([[0.0, 5.0]])                                 # tick 1: no setpoint has arrived yet
    braked.step(None)
    np.testing.assert_array_equal(a.state, braked.state)
    np.testing.assert_array_equal(a.motor_currents_a, braked.motor_currents_a)
    a.step([[0.0, 0.0]])                                 # tick 2: a's 5 Nm of tick 1 drives
    braked.step(None)
    assert np.all(a.motor_currents_a > 0.1)
    assert np.all(np.abs(braked.motor_currents_a) < 0.5)  # only what the moving leg induces


def test_torque_commands_are_clamped_to_the_firmware_limit():
    a = DrivenPosturePlant(n=1, seed=0, perturbation=0, sensor_noise=False)
    b = DrivenPosturePlant(n=1, seed=0, perturbation=0, sensor_noise=False)
    for cmd_a, cmd_b in (([0.0, 100.0], [0.0, 20.0]), ([0.0, 0.0], [0.0, 0.0])):
        a.step([cmd_a])
        b.step([cmd_b])
    np.testing.assert_array_equal(a.state, b.state)      # 100 Nm -> the 20 Nm torque_limit_nm


def test_batched_equals_single_runs_and_is_deterministic():
    perts = np.stack([PERT, -PERT, 0.5 * PERT])
    batch = DrivenPosturePlant(n=3, seed=7, perturbation=perts)
    legs = _drive(batch, 150)
    for r in range(3):
        single = DrivenPosturePlant(n=1, seed=7, perturbation=perts[r:r + 1])
        np.testing.assert_array_equal(_drive(single, 150)[:, 0], legs[:, r])
    again = DrivenPosturePlant(n=3, seed=7, perturbation=perts)
    np.testing.assert_array_equal(_drive(again, 150), legs)
    other = DrivenPosturePlant(n=3, seed=8, perturbation=perts)
    assert not np.array_equal(_drive(other, 150), legs)   # the seed keys the sensor noise


def test_fused_engine_agrees_with_the_bank_engine():
    fused = DrivenPosturePlant(n=2, seed=3, perturbation=np.stack([PERT, -PERT]))
    bank = DrivenPosturePlant(n=2, seed=3, perturbation=np.stack([PERT, -PERT]), engine="bank")
    lf, lb = _drive(fused, 200), _drive(bank, 200)
    # the same equations; the fused kernel multiplies by reciprocals (last-bit differences that
    # can move an ADC count), so agreement is close, not bit for bit
    np.testing.assert_allclose(lf, lb, atol=1e-7)
    assert fused.fast_path_misses == bank.fast_path_misses == 0


def test_the_drive_changes_the_motion_the_ideal_plant_predicts():
    """The same open-loop torques through the drive give another trajectory (the reality gap)."""
    ideal = PosturePlant(n=1, perturbation=PERT)
    driven = DrivenPosturePlant(n=1, seed=0, perturbation=PERT[None])
    for k in range(800):
        ideal.step(_script(k)[None])
    legs = _drive(driven, 800)
    assert abs(math.degrees(ideal.leg_angles_rad[0, 1] - legs[-1, 0, 1])) > 1.0


def test_select_keeps_robots_bit_for_bit():
    perts = np.stack([PERT, -PERT, 0.5 * PERT])
    a = DrivenPosturePlant(n=3, seed=1, perturbation=perts)
    b = DrivenPosturePlant(n=1, seed=1, perturbation=perts[2:3])
    for k in range(60):
        if k == 30:
            a.select([2])
        a.step(np.tile(_script(k), (a.n, 1)))
        b.step(_script(k)[None])
    assert a.n == 1
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.corner_forces_n, b.corner_forces_n)


def test_run_episodes_driven_scores_and_fall_times():
    from hil.brain.fitness import EpisodeConfig
    from hil.brain.genome import CtrnnArch
    arch = CtrnnArch(n_neurons=6)
    genomes = arch.random(np.random.default_rng(0), 4)
    ctl = arch.controller(genomes)
    score, fall, steps = run_episodes_driven(ctl, np.tile(PERT, (4, 1)), PostureParams(),
                                             EpisodeConfig(episode_s=0.3))
    assert score.shape == fall.shape == (4,)
    assert np.all((score >= 0) & (score <= 1))
    assert np.all(np.isinf(fall) | (fall <= 0.3))
    # each robot is stepped until it falls (fallen robots leave the batch)
    assert steps == int(np.rint(np.minimum(fall, 0.3) / 1e-3).sum())


def test_run_episodes_driven_skips_the_boot_frame_for_a_controller_that_reads_the_pots():
    """As the Brain: the first step is on tick 1's Corners with tick 0's JointState."""
    from hil.brain.fitness import EpisodeConfig

    class Recorder:
        n_inputs = 6

        def __init__(self):
            self.inputs = []

        def reset(self, n):
            pass

        def step(self, x, dt):
            self.inputs.append(np.array(x))
            return np.zeros((x.shape[0], 2))

    ctl = Recorder()
    run_episodes_driven(ctl, PERT[None], PostureParams(), EpisodeConfig(episode_s=0.005))
    assert len(ctl.inputs) == 4                      # ticks 1..4 of 5
    plant = DrivenPosturePlant(n=1, seed=0, perturbation=PERT[None])
    rest_pots = plant.ankle_readings_rad.copy()
    plant.step(None)
    np.testing.assert_array_equal(ctl.inputs[0], np.hstack([plant.corner_forces_n, rest_pots]))


@pytest.mark.parametrize("kwargs, word", [
    ({"n": 0}, "n"), ({"n": 1.5}, "n"), ({"params": "x"}, "params"), ({"engine": "gpu"}, "engine"),
    ({"seed": -1}, "seed"), ({"perturbation": np.zeros((2, 8))}, "perturbation"),
    ({"sensor_noise": 1}, "sensor_noise"), ({"robot": "biped15"}, "robot"),
    ({"params": PostureParams(dt_s=0.002)}, "params"),
])
def test_bad_construction_names_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        DrivenPosturePlant(**kwargs)


@pytest.mark.parametrize("torques", [np.zeros((2, 2)), np.zeros(2), [[np.nan, 0.0]], "x", [[1.0, np.inf]]])
def test_bad_torques_name_the_argument(torques):
    p = DrivenPosturePlant(n=1, seed=0)
    with pytest.raises(ValueError, match="torques_nm"):
        p.step(torques)


def test_select_rejects_bad_indices():
    p = DrivenPosturePlant(n=2, seed=0)
    with pytest.raises(ValueError, match="index"):
        p.select([2])


def test_reset_starts_over_bit_for_bit():
    p = DrivenPosturePlant(n=2, seed=4, perturbation=np.stack([PERT, -PERT]))
    boot = p.corner_forces_n.copy()
    first = _drive(p, 40)
    p.reset(perturbation=np.stack([PERT, -PERT]))
    np.testing.assert_array_equal(p.corner_forces_n, boot)
    np.testing.assert_array_equal(_drive(p, 40), first)
    p.select([0])
    with pytest.raises(ValueError, match="reset"):
        p.reset()


def test_evaluate_driven_lays_out_individuals_by_sets():
    from hil.brain.driven_plant import evaluate_driven
    from hil.brain.fitness import EpisodeConfig
    from hil.brain.genome import CtrnnArch
    arch = CtrnnArch(n_neurons=6)
    genomes = arch.random(np.random.default_rng(1), 2)
    sets = np.stack([PERT, -PERT])
    episode = EpisodeConfig(episode_s=0.2)
    res = evaluate_driven(arch, genomes, sets, episode)
    assert res.score.shape == res.fall_time_s.shape == (2, 2)
    # individual 1 on set 0 is robot 2 of the batch: the same as scoring it alone
    score, fall, _ = run_episodes_driven(arch.controller(genomes[1:2]), sets[0:1], PostureParams(), episode)
    assert res.score[1, 0] == score[0] and res.fall_time_s[1, 0] == fall[0]
    with pytest.raises(ValueError, match="perturbations"):
        evaluate_driven(arch, genomes, np.zeros((2, 7)), episode)
    with pytest.raises(ValueError, match="episode"):   # the drive's own sensors, not a second path
        evaluate_driven(arch, genomes, sets, EpisodeConfig(episode_s=0.2, input_delay_steps=2))


def test_ankle_readings_are_the_previous_ticks_pots_as_the_hil_brain_gets_them():
    import math
    from hil.brain.driven_plant import DrivenPosturePlant
    from sim.posture import PostureParams
    plant = DrivenPosturePlant(PostureParams(), n=2, seed=0, perturbation=0)
    at_rest = plant.ankle_readings_rad.copy()              # the first JointState: pots at rest
    before = plant.state[:, 3:5] - plant.state[:, 1:3]
    np.testing.assert_allclose(at_rest, before, atol=np.radians(0.5))
    plant.step(np.zeros((2, 2)))
    got = np.degrees(plant.ankle_readings_rad)
    # 0.05 deg packing of a 340 deg pot with its +-1 % S-bow: within ~7 % of the angle + 0.1 deg
    np.testing.assert_allclose(got, np.degrees(before), atol=0.1 + 0.07 * np.abs(np.degrees(before)).max())
    assert np.all(np.abs(np.round(got / 0.05) * 0.05 - got) < 1e-9)
    assert math.isclose(float(got[0, 1]), float(got[1, 1]))
