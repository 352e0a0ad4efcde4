"""hil.robot.twin (the batched twin of a robot file) and controllers.driven (evolution's episodes on it)."""
import numpy as np
import pytest

from controllers.driven import evaluate_driven, run_episodes_driven
from controllers.fitness import EpisodeConfig
from controllers.genome import CtrnnArch
from hil.robot.twin import Twin
from sim.posture import PostureParams

PERT = np.array([0.3, 2.0, -0.2, 3.0, 0.4, 1.5, 0.3, 2.5])
FIELDS = ("AnklePitch_Torque", "AnkleRoll_Torque")


def _drive(twin, ticks, tau_y=-6.81):
    for _ in range(ticks):
        twin.setpoints(0, 0, "TORQUE", np.tile([tau_y, 0.0], (twin.n, 1)), fields=FIELDS)
        twin.step()


def test_a_robot_file_the_twin_cannot_batch_is_a_one_line_error_naming_the_field():
    import dataclasses
    from hil.robot import load_robot_spec
    spec = load_robot_spec("posture_leg")
    for plant, match in ((dataclasses.replace(spec.plant, kind="cartpole"), r"\[plant\] kind = 'cartpole'"),
                         (dataclasses.replace(spec.plant, options={**spec.plant.options, "backend": "numpy"}),
                          r"\[plant\] backend = 'numpy'")):
        with pytest.raises(ValueError, match=r"robot posture_leg: " + match) as info:
            Twin(dataclasses.replace(spec, plant=plant), 2)
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="n must be"):
        Twin("posture_leg", 0)
    with pytest.raises(ValueError, match="perturbation and leg_angles_rad are the posture plant's"):
        Twin("biped15", 1, perturbation=np.zeros((1, 8)))


def test_select_keeps_the_rows_as_they_were():
    """Without sensor noise robots cut out of a batch go on as a batch of just them would."""
    perts = np.stack([PERT, -PERT, 0.5 * PERT])
    a = Twin("posture_leg", 3, 0, perturbation=perts, sensor_noise=False)
    b = Twin("posture_leg", 2, 0, perturbation=perts[[2, 0]], sensor_noise=False)
    for t in (a, b):
        t.start()
        _drive(t, 40)
    a.select([2, 0])
    for t in (a, b):
        _drive(t, 40, tau_y=-4.0)
    np.testing.assert_array_equal(a.plant.state, b.plant.state)
    np.testing.assert_array_equal(a.arrays.F, b.arrays.F)
    np.testing.assert_array_equal(a.corners_n(0), b.corners_n(0))
    with pytest.raises(ValueError, match="index"):
        a.select([2])


def test_setpoints_are_packed_as_the_brain_packs_them():
    twin = Twin("posture_leg", 2, 0, perturbation=np.stack([PERT, PERT]))
    twin.start()
    twin.step()
    twin.setpoints(0, 0, "TORQUE", [[1.2345, -70.0], [100.0, 0.0011]], fields=FIELDS)
    twin.step()
    from mcu_emulator.core import SETPOINT
    # 0.002 Nm raw, the DBC's +-60 Nm span, then the firmware's 20 Nm torque limit (clamped: counted)
    assert twin.arrays.F[SETPOINT, :, :2].tolist() == [[1.234, -20.0], [20.0, 0.002]]
    assert twin.clamped_setpoints.tolist() == [1, 1]
    with pytest.raises(ValueError, match="carries"):
        twin.setpoints(0, 0, "TORQUE", [[1.0], [1.0]], fields=("Nope",))


def test_run_episodes_driven_scores_and_fall_times():
    arch = CtrnnArch(n_neurons=6)
    ctl = arch.controller(arch.random(np.random.default_rng(0), 4))
    score, fall, steps = run_episodes_driven(ctl, np.tile(PERT, (4, 1)), PostureParams(),
                                             EpisodeConfig(episode_s=0.3, plant="driven"))
    assert score.shape == fall.shape == (4,)
    assert np.all((score >= 0) & (score <= 1))
    assert np.all(np.isinf(fall) | (fall <= 0.3))
    # each robot is counted until it falls
    assert steps == int(np.rint(np.minimum(fall, 0.3) / 1e-3).sum())


def test_a_controller_that_reads_the_pots_skips_the_boot_frame():
    """As the Brain: the first step is on tick 1's Corners with tick 0's JointState."""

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
    run_episodes_driven(ctl, PERT[None], PostureParams(), EpisodeConfig(episode_s=0.005, plant="driven"))
    assert len(ctl.inputs) == 3                      # on the Corners of ticks 1..3 (tick 4's is never used)
    twin = Twin("posture_leg", 1, 0, perturbation=PERT[None])
    twin.start()
    twin.step()
    pots = np.radians(twin.joint_positions_deg(0, 0, ("AnkleRoll_Position", "AnklePitch_Position")))
    twin.step()
    np.testing.assert_array_equal(ctl.inputs[0], np.hstack([twin.corners_n(0), pots]))


def test_evaluate_driven_lays_out_individuals_by_sets():
    arch = CtrnnArch(n_neurons=6)
    genomes = arch.random(np.random.default_rng(1), 2)
    sets = np.stack([PERT, -PERT])
    episode = EpisodeConfig(episode_s=0.2, plant="driven")
    res = evaluate_driven(arch, genomes, sets, episode, sensor_noise=False)
    assert res.score.shape == res.fall_time_s.shape == (2, 2)
    # individual 1 on set 0 is robot 2 of the batch: without noise the same as scoring it alone
    score, fall, _ = run_episodes_driven(arch.controller(genomes[1:2]), sets[0:1], PostureParams(),
                                         episode, sensor_noise=False)
    assert res.score[1, 0] == score[0] and res.fall_time_s[1, 0] == fall[0]
    with pytest.raises(ValueError, match="perturbations"):
        evaluate_driven(arch, genomes, np.zeros((2, 7)), episode)
    with pytest.raises(ValueError, match="params: the driven plant's posture model is robot posture_leg's"):
        evaluate_driven(arch, genomes, sets, episode, PostureParams(leg_mass_kg=6.0))
