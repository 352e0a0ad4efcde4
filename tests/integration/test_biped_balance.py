"""The joint-PD baseline holds the biped in double support; pushes of growing size."""

import math

import pytest

from sim.biped import BipedParams, push_test, stand


def test_pd_stands_five_seconds_with_the_weight_on_the_corners():
    result = stand(5.0)
    assert result.stayed_up and result.duration_s == pytest.approx(5.0)
    assert result.mean_load_ratio_last_s == pytest.approx(1.0, abs=0.02)
    assert result.max_trunk_tilt_rad < 0.05
    assert result.max_joint_error_last_s_rad < 0.02
    assert result.final_pelvis_height_m > 0.6


def test_pd_stands_from_a_perturbed_start():
    result = stand(3.0, BipedParams(initial_joint_noise_rad=0.02), seed=11)
    assert result.stayed_up and result.mean_load_ratio_last_s == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("direction_rad", [0.0, math.pi, math.pi / 2])
def test_a_moderate_push_is_survived(direction_rad):
    # 50 N for 0.1 s = 5 N s on a 21.4 kg robot: the centre of mass picks up about 0.23 m/s
    result = push_test(50.0, push_duration_s=0.1, direction_rad=direction_rad, observe_s=3.0)
    assert result.survived and result.fell_at_s is None
    assert result.impulse_n_s == pytest.approx(5.0)
    assert result.max_trunk_tilt_rad > 0.01  # the push did move it


@pytest.mark.parametrize("direction_rad", [0.0, math.pi / 2])
def test_a_huge_push_knocks_it_over(direction_rad):
    result = push_test(500.0, push_duration_s=0.1, direction_rad=direction_rad, observe_s=3.0)
    assert not result.survived
    assert result.fell_at_s is not None and 1.0 < result.fell_at_s < 4.1


def test_push_rejects_bad_arguments():
    with pytest.raises(ValueError, match="force_n"):
        push_test(-1.0)
    with pytest.raises(ValueError, match="push_duration_s"):
        push_test(10.0, push_duration_s=math.inf)


def test_corner_order_agrees_with_the_foot_sensor_centre_of_pressure():
    """Seam with sim.foot_sensor: same corner order (counter-clockwise from front-left)."""
    import numpy as np

    from sim.biped import BipedPlant, JointPDGains, pd_torques, standing_pose_rad
    from sim.foot_sensor import FootGeometryParams, centre_of_pressure

    plant, gains, target = BipedPlant(), JointPDGains(), standing_pose_rad()
    plant.set_trunk_force_n(np.array([6.0, 8.0, 0.0]))  # steady lean: unequal corners
    for _ in range(1500):
        plant.step(pd_torques(plant.joint_angles_rad, plant.joint_velocities_rad_s, target, gains))
    forces, corners = plant.corner_forces_n, plant.corner_positions_m
    assert not plant.fallen and np.ptp(forces[0]) > 1.0
    geometry = FootGeometryParams(length_m=0.28, width_m=0.08, centre_x_m=0.04)
    cop_foot, total = centre_of_pressure(forces, geometry)
    for foot in (0, 1):
        ankle_xy = corners[foot, :, :2].mean(axis=0) - np.array([0.04, 0.0])
        cop_world = (forces[foot, :, None] * corners[foot, :, :2]).sum(axis=0) / forces[foot].sum()
        # feet stay nearly flat and aligned with the world axes, so the frames differ by a shift
        assert cop_foot[foot] == pytest.approx(cop_world - ankle_xy, abs=1e-3)
        assert total[foot] == pytest.approx(forces[foot].sum())
