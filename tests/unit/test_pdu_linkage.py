"""Lever triangle (law of cosines), its Jacobian, the differential pair, end stops."""

import math

import numpy as np
import pytest

from pdu_model.linkage import (DifferentialPairParams, EndStopParams, LeverLinkageParams,
                               end_stop_torque_nm)


def _length_from_coordinates(lk: LeverLinkageParams, theta: float) -> float:
    # joint axis at the origin, pivot on the x axis, lever at angle phi from it
    pivot = np.array([lk.pivot_distance_m, 0.0])
    phi = theta + lk.angle_offset_rad
    arm = lk.lever_arm_m * np.array([math.cos(phi), math.sin(phi)])
    return float(np.linalg.norm(arm - pivot))


@pytest.mark.parametrize("theta", [-0.6, -0.2, 0.0, 0.3, 0.8])
def test_length_jacobian_and_inverse(theta):
    lk = LeverLinkageParams()
    assert lk.screw_length_m(theta) == pytest.approx(_length_from_coordinates(lk, theta), rel=1e-12)
    h = 1e-6
    fd = (lk.screw_length_m(theta + h) - lk.screw_length_m(theta - h)) / (2 * h)
    assert lk.jacobian_m_per_rad(theta) == pytest.approx(fd, rel=1e-7)
    assert lk.joint_angle_rad(lk.screw_length_m(theta)) == pytest.approx(theta, abs=1e-12)
    assert lk.screw_length_array_m(np.array([theta]))[0] == pytest.approx(lk.screw_length_m(theta))
    assert lk.jacobian_array_m_per_rad(np.array([theta]))[0] == pytest.approx(lk.jacobian_m_per_rad(theta))


def test_right_angle_default_gives_the_hand_lever():
    lk = LeverLinkageParams()
    x0 = math.hypot(0.15, 0.05)
    assert lk.screw_length_m(0.0) == pytest.approx(x0)
    assert lk.jacobian_m_per_rad(0.0) == pytest.approx(0.15 * 0.05 / x0)  # 47.4 mm


def test_virtual_work_force_to_torque():
    lk = LeverLinkageParams()
    F, theta, dth = 120.0, 0.25, 1e-7
    work = F * (lk.screw_length_m(theta + dth) - lk.screw_length_m(theta))
    assert F * lk.jacobian_m_per_rad(theta) * dth == pytest.approx(work, rel=1e-5)


def test_joint_angle_rejects_impossible_lengths():
    with pytest.raises(ValueError, match="screw_length_m"):
        LeverLinkageParams().joint_angle_rad(0.5)


def test_differential_pair_maps_and_transposes():
    dp = DifferentialPairParams(pitch_lever_m=0.05, roll_offset_m=0.03, nominal_length_m=0.16)
    x1, x2 = dp.screw_lengths_m(0.1, -0.05)
    assert (x1, x2) == pytest.approx((0.16 + 0.005 - 0.0015, 0.16 + 0.005 + 0.0015))
    assert dp.joint_angles_rad(x1, x2) == pytest.approx((0.1, -0.05))
    tp, tr = dp.joint_torques_nm(100.0, 40.0)
    assert (tp, tr) == pytest.approx((0.05 * 140.0, 0.03 * 60.0))
    # virtual work: tau . dq = F . dx
    dq = np.array([1e-3, 2e-3])
    dx = np.array(dp.screw_velocities_m_s(*dq))
    assert np.dot([tp, tr], dq) == pytest.approx(np.dot([100.0, 40.0], dx))
    assert np.allclose(dp.reflected_inertia_kgm2(200.0), np.diag([2 * 0.05 ** 2 * 200, 2 * 0.03 ** 2 * 200]))


def test_end_stops_push_back_and_never_pull():
    es = EndStopParams(lower_rad=-0.5, upper_rad=0.5, stiffness_nm_per_rad=1000.0, damping_nms_per_rad=10.0)
    assert end_stop_torque_nm(es, 0.0, 5.0) == 0.0
    assert end_stop_torque_nm(es, 0.51, 0.0) == pytest.approx(-10.0)
    assert end_stop_torque_nm(es, -0.52, 0.0) == pytest.approx(20.0)
    assert end_stop_torque_nm(es, 0.501, -5.0) == 0.0  # leaving fast: damping would pull, clamped
