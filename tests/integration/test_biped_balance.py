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
