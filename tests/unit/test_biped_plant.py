"""Unit tests of the 15-DOF MuJoCo biped plant: interface, conventions, statics, bad input."""

import math

import mujoco
import numpy as np
import pytest

from sim.biped import (CORNER_NAMES, JOINT_NAMES, BipedParams, BipedPlant, JointPDGains, pd_torques,
                       standing_pose_rad)


def _hold_stance(plant: BipedPlant, n_steps: int) -> None:
    target, gains = standing_pose_rad(plant.params.stance_knee_rad), JointPDGains()
    for _ in range(n_steps):
        plant.step(pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, target, gains))


def test_interface_shapes_and_time():
    plant = BipedPlant(BipedParams(), seed=0)
    assert plant.joint_names == JOINT_NAMES and len(JOINT_NAMES) == 15
    assert plant.joint_angles_rad.shape == (15,)
    assert plant.joint_velocities_rad_s.shape == (15,)
    assert plant.corner_forces_n.shape == (2, 4)
    assert plant.corner_positions_m.shape == (2, 4, 3)
    assert plant.t_s == 0.0 and plant.fallen is False
    for _ in range(250):
        plant.step(np.zeros(15))
    assert plant.t_s == pytest.approx(0.25, abs=1e-12)


def test_joint_order_matches_the_model_file():
    plant = BipedPlant()
    m = plant._model
    names_at_qpos = {int(m.jnt_qposadr[j]): mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                     for j in range(m.njnt)}
    assert tuple(names_at_qpos[int(a)] for a in plant._qpos_adr) == JOINT_NAMES


def test_body_within_the_brief_and_table_1():
    plant = BipedPlant()
    assert 15.0 <= plant.mass_kg <= 25.0
    lo, hi = plant.joint_limits_rad.T
    assert np.all(lo < hi)
    assert np.all(plant.torque_limits_nm > 0.0) and np.all(plant.armature_kg_m2 > 0.0)
    # standing height about 1 m: the trunk box top is 0.32 m above the pelvis origin
    assert 0.95 <= plant.pelvis_height_m + 0.09 + 0.32 <= 1.15


def test_reset_places_the_feet_flat_on_the_floor_left_foot_left():
    plant = BipedPlant()
    corners = plant.corner_positions_m
    assert np.allclose(corners[..., 2], 0.01, atol=1e-9)  # pad radius 10 mm, bottom on z = 0
    assert np.all(corners[0, :, 1] > 0.0) and np.all(corners[1, :, 1] < 0.0)
    fl, fr, rl, rr = (CORNER_NAMES.index(c) for c in ("fl", "fr", "rl", "rr"))
    for foot in (0, 1):
        assert corners[foot, fl, 0] > corners[foot, rl, 0] and corners[foot, fl, 1] > corners[foot, fr, 1]
        assert corners[foot, fr, 0] > corners[foot, rr, 0] and corners[foot, rl, 1] > corners[foot, rr, 1]


def test_sign_conventions_hip_pitch_forward_and_ankle_roll_lifts_left_edge():
    pose = standing_pose_rad(0.3)
    pose[JOINT_NAMES.index("l_hip_pitch")] -= 0.4  # negative hip pitch: thigh forward
    pose[JOINT_NAMES.index("l_ankle_pitch")] += 0.4
    plant = BipedPlant()
    plant.reset(joint_angles_rad=pose)
    c = plant.corner_positions_m
    assert c[0, :, 0].mean() > c[1, :, 0].mean() + 0.05
    pose = standing_pose_rad(0.3)
    pose[JOINT_NAMES.index("l_ankle_roll")] = 0.2  # positive roll about +x lifts the +y edge
    plant.reset(joint_angles_rad=pose)
    c = plant.corner_positions_m[0]
    left_edge = c[[CORNER_NAMES.index("fl"), CORNER_NAMES.index("rl")], 2]
    right_edge = c[[CORNER_NAMES.index("fr"), CORNER_NAMES.index("rr")], 2]
    assert np.all(left_edge > right_edge + 0.01)


def test_positive_knee_torque_flexes_the_knee():
    plant = BipedPlant()
    _hold_stance(plant, 300)
    knee = JOINT_NAMES.index("l_knee")
    q0 = plant.joint_angles_rad[knee]
    tau = pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, standing_pose_rad(0.3),
                     JointPDGains())
    tau[knee] += 20.0
    for _ in range(20):
        plant.step(tau)
    assert plant.joint_angles_rad[knee] > q0 + 1e-3


def test_corner_forces_carry_the_body_weight_and_centre_of_pressure_under_the_com():
    plant = BipedPlant()
    _hold_stance(plant, 2000)
    forces = plant.corner_forces_n
    assert np.all(forces > 0.0)
    assert forces.sum() == pytest.approx(plant.body_weight_n, rel=0.01)
    assert forces[0].sum() == pytest.approx(forces[1].sum(), rel=0.01)  # symmetric stance
    cop = (forces[..., None] * plant.corner_positions_m).sum(axis=(0, 1)) / forces.sum()
    assert cop[:2] == pytest.approx(plant.com_m[:2], abs=2e-3)  # statics: CoP below the CoM


def test_without_control_it_collapses_and_fallen_latches():
    plant = BipedPlant()
    for _ in range(3000):
        plant.step(np.zeros(15))
    assert plant.fallen
    plant.reset()
    assert not plant.fallen and plant.t_s == 0.0


def test_torques_beyond_the_drive_limit_are_clipped():
    a, b = BipedPlant(), BipedPlant()
    over = np.zeros(15)
    over[JOINT_NAMES.index("l_knee")] = 1e6
    at_limit = over.copy()
    at_limit[JOINT_NAMES.index("l_knee")] = a.torque_limits_nm[JOINT_NAMES.index("l_knee")]
    for _ in range(50):
        a.step(over)
        b.step(at_limit)
    assert np.array_equal(a.joint_angles_rad, b.joint_angles_rad)


def test_same_seed_same_run_byte_for_byte():
    params = BipedParams(initial_joint_noise_rad=0.02)
    runs = []
    for seed in (7, 7, 8):
        plant = BipedPlant(params, seed=seed)
        _hold_stance(plant, 200)
        runs.append((plant.joint_angles_rad.tobytes(), plant.corner_forces_n.tobytes()))
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_parameter_overrides_reach_the_model():
    plant = BipedPlant(BipedParams(armature_kg_m2=(0.0,) * 15, damping_nm_s_per_rad=(2.0,) * 15,
                                   dt_s=0.0005))
    assert np.all(plant.armature_kg_m2 == 0.0) and np.all(plant.damping_nm_s_per_rad == 2.0)
    plant.step(np.zeros(15))
    assert plant.t_s == pytest.approx(0.0005)


@pytest.mark.parametrize("kwargs, word", [
    ({"dt_s": 0.0}, "dt_s"), ({"dt_s": -0.001}, "dt_s"), ({"dt_s": math.nan}, "dt_s"),
    ({"model_path": "/nonexistent/biped.xml"}, "model_path"),
    ({"stance_knee_rad": -0.1}, "stance_knee_rad"),
    ({"initial_joint_noise_rad": -1.0}, "initial_joint_noise_rad"),
    ({"fallen_pelvis_height_m": 0.0}, "fallen_pelvis_height_m"),
    ({"fallen_tilt_rad": 4.0}, "fallen_tilt_rad"),
    ({"armature_kg_m2": (1.0,) * 14}, "armature_kg_m2"),
    ({"damping_nm_s_per_rad": (-1.0,) * 15}, "damping_nm_s_per_rad"),
])
def test_bad_params_give_a_one_line_error_naming_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word) as info:
        BipedParams(**kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("torques", [np.zeros(14), np.zeros((2, 15)), np.full(15, np.nan),
                                     np.r_[np.zeros(14), np.inf]])
def test_bad_torques_give_a_one_line_error_naming_the_argument(torques):
    plant = BipedPlant()
    with pytest.raises(ValueError, match="torques_nm") as info:
        plant.step(torques)
    assert "\n" not in str(info.value)
    assert plant.t_s == 0.0


def test_bad_reset_pose_and_push_force_are_rejected():
    plant = BipedPlant()
    with pytest.raises(ValueError, match="joint_angles_rad"):
        plant.reset(joint_angles_rad=np.zeros(3))
    with pytest.raises(ValueError, match="joint_angles_rad"):
        plant.reset(joint_angles_rad=np.full(15, np.nan))
    with pytest.raises(ValueError, match="force_n"):
        plant.set_trunk_force_n(np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="force_n"):
        plant.set_trunk_force_n(np.zeros(2))


def test_pd_torques_is_the_pd_law_and_checks_shapes():
    gains = JointPDGains()
    q, dq, ref = np.full(15, 0.1), np.full(15, -0.2), np.zeros(15)
    expected = np.asarray(gains.kp_nm_per_rad) * -0.1 + np.asarray(gains.kd_nm_s_per_rad) * 0.2
    assert np.allclose(pd_torques(q, dq, ref, gains), expected)
    with pytest.raises(ValueError, match="target_rad"):
        pd_torques(q, dq, np.zeros(4), gains)
    with pytest.raises(ValueError, match="kp_nm_per_rad"):
        JointPDGains(kp_nm_per_rad=(1.0,) * 3)
    with pytest.raises(ValueError, match="factor"):
        gains.scaled(-1.0)
