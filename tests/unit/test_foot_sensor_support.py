"""Centre of pressure and the ZMP support-polygon check from four corner forces."""
import numpy as np
import pytest

from sim.foot_sensor import FootGeometryParams, centre_of_pressure, foot_wrench, polygon_margin_m, zmp_support_check

FOOT = FootGeometryParams()  # 0.3 m x 0.1 m, corners counter-clockwise from (+x, +y) like sim.posture


def test_corner_order_matches_the_posture_model():
    np.testing.assert_allclose(FOOT.corner_positions_m, [[0.15, 0.05], [-0.15, 0.05], [-0.15, -0.05], [0.15, -0.05]])


def test_equal_forces_put_the_cop_at_the_centre():
    cop, total = centre_of_pressure([[14.7, 14.7, 14.7, 14.7]])
    np.testing.assert_allclose(cop, [[0.0, 0.0]], atol=1e-15)
    assert total[0] == pytest.approx(58.8)


def test_cop_is_the_force_weighted_mean_of_the_corners():
    forces = np.array([[30.0, 10.0, 10.0, 30.0], [0.0, 0.0, 0.0, 20.0], [1.0, 2.0, 3.0, 4.0]])
    cop, total = centre_of_pressure(forces)
    expected = forces @ FOOT.corner_positions_m / forces.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(cop, expected)
    # Front-loaded foot: the CoP is 0.15 * (60 - 20) / 80 = 0.075 m in front of the centre.
    assert cop[0] == pytest.approx([0.075, 0.0])
    assert cop[1] == pytest.approx([0.15, -0.05])


def test_posture_static_pitch_case_from_reference():
    # static balance (docs/posture_model.md): at the 10 deg posture the CoP is 11.6 cm from the centre (of a 15 cm half-foot).
    w = 6 * 9.81
    x = 0.116
    front = w * (0.5 + x / 0.3) / 2  # per front corner so that the CoP sits at x
    rear = w / 2 - front
    check = zmp_support_check([[front, rear, rear, front]])
    assert check.cop_m[0, 0] == pytest.approx(x)
    assert check.margin_m[0] == pytest.approx(0.15 - x)
    assert check.stable[0]


def test_unloaded_foot_has_no_cop_and_is_not_stable():
    check = zmp_support_check([[0.0, 0.0, 0.0, 0.0]])
    assert np.isnan(check.cop_m).all()
    assert check.margin_m[0] == -np.inf and not check.stable[0]


def test_two_corner_contact_is_an_edge_support_with_no_margin():
    # Only the front corners touch: the support polygon is the front edge, the CoP lies on it.
    check = zmp_support_check([[20.0, 0.0, 0.0, 20.0]])
    assert check.contacts[0].tolist() == [True, False, False, True]
    assert check.margin_m[0] == pytest.approx(0.0, abs=1e-15)
    assert not check.stable[0]


def test_external_zmp_outside_the_polygon_is_flagged():
    forces = np.full((3, 4), 10.0)
    zmp = np.array([[0.0, 0.0], [0.2, 0.0], [0.0, 0.049]])
    check = zmp_support_check(forces, zmp_xy_m=zmp, min_margin_m=0.005)
    assert check.margin_m == pytest.approx([0.05, -0.05, 0.001])
    assert check.stable.tolist() == [True, False, False]


def test_three_corner_support_is_a_triangle():
    # Rear-right corner unloaded: hull is the triangle of the other three; the centre lies on its diagonal.
    check = zmp_support_check([[10.0, 10.0, 0.0, 10.0]], zmp_xy_m=[[0.0, 0.0]])
    assert check.margin_m[0] == pytest.approx(0.0, abs=1e-15)
    check = zmp_support_check([[10.0, 10.0, 0.0, 10.0]], zmp_xy_m=[[0.05, 0.02]])
    assert check.margin_m[0] > 0


def test_polygon_margin_of_a_point_contact_is_minus_the_distance():
    assert polygon_margin_m([[0.03, 0.04]], [[0.0, 0.0]]) == pytest.approx([-0.05])


def test_shifted_foot_centre_moves_the_cop():
    foot = FootGeometryParams(centre_x_m=0.05)
    cop, _ = centre_of_pressure([[1.0, 1.0, 1.0, 1.0]], foot)
    assert cop[0] == pytest.approx([0.05, 0.0])


def test_bad_shapes_are_value_errors():
    with pytest.raises(ValueError, match="corner_forces_n"):
        centre_of_pressure(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="length_m"):
        FootGeometryParams(length_m=0.0)
    with pytest.raises(ValueError, match="zmp_xy_m"):
        zmp_support_check(np.ones((2, 4)), zmp_xy_m=np.zeros((3, 2)))


def test_foot_wrench_is_consistent_with_the_cop():
    forces = np.array([[30.0, 10.0, 5.0, 20.0]])
    w = foot_wrench(forces)
    cop, total = centre_of_pressure(forces)
    # Force-plate convention (robot.dbc Foot_Wrench): x_cop = -My / Fz, y_cop = Mx / Fz.
    assert w[0, 0] == pytest.approx(total[0])
    assert cop[0] == pytest.approx([-w[0, 2] / w[0, 0], w[0, 1] / w[0, 0]])
