"""Lead screw (Shigley power-screw formulas, Tr10x2), gearbox, slide friction."""

import math

import pytest

from pdu_model.transmission import GearboxParams, LeadScrewParams, SlideFrictionParams


def test_tr10x2_geometry():
    s = LeadScrewParams()
    assert s.mean_diameter_m == pytest.approx(0.009)  # d - p/2
    assert s.lead_m == 0.002
    assert math.degrees(s.lead_angle_rad) == pytest.approx(4.046, abs=1e-3)  # atan(2/(9 pi))


def test_raise_and_lower_torque_against_hand_calculation():
    s = LeadScrewParams(nut_friction_coefficient=0.10)
    mu = 0.10 / math.cos(math.radians(15))  # 0.103528
    dm, l, F = 0.009, 0.002, 500.0
    t_raise = F * dm / 2 * (l + math.pi * mu * dm) / (math.pi * dm - mu * l)
    t_lower = F * dm / 2 * (math.pi * mu * dm - l) / (math.pi * dm + mu * l)
    assert t_raise == pytest.approx(0.39499, abs=1e-5)  # by hand: 2.25 * 0.0049272 / 0.0280673
    assert s.raise_torque_nm(F) == pytest.approx(t_raise, rel=1e-12)
    assert s.lower_torque_nm(F) == pytest.approx(t_lower, rel=1e-12)
    assert s.lower_torque_nm(F) > 0  # self-locking: lowering needs torque
    # the same torques from the inclined-plane form tan(lambda +- phi')
    lam, phi = math.atan(l / (math.pi * dm)), math.atan(mu)
    assert t_raise == pytest.approx(F * dm / 2 * math.tan(lam + phi), rel=1e-12)
    assert t_lower == pytest.approx(F * dm / 2 * math.tan(phi - lam), rel=1e-12)


def test_efficiencies_match_work_ratios():
    s = LeadScrewParams(nut_friction_coefficient=0.10)
    F = 300.0
    assert s.forward_efficiency == pytest.approx(F * s.lead_m / (2 * math.pi * s.raise_torque_nm(F)), rel=1e-12)
    assert 0.3 <= s.forward_efficiency <= 0.46  # Shigley's power-screw efficiency for mu 0.08-0.15
    slick = LeadScrewParams(nut_friction_coefficient=0.02)  # not self-locking
    assert not slick.is_self_locking
    # back-driving: work out (2 pi |T_L|) over work in (F l)
    assert slick.back_drive_efficiency == pytest.approx(
        -2 * math.pi * slick.lower_torque_nm(F) / (F * slick.lead_m), rel=1e-12)


@pytest.mark.parametrize("mu", [0.08, 0.10, 0.15])
def test_plastic_nut_range_is_self_locking(mu):
    s = LeadScrewParams(nut_friction_coefficient=mu)
    assert s.is_self_locking and s.back_drive_efficiency <= 0 and s.lower_torque_nm(100.0) >= 0


def test_self_locking_threshold_is_mu_prime_equals_tan_lambda():
    lam = LeadScrewParams().lead_angle_rad
    mu_star = math.tan(lam) * math.cos(math.radians(15))
    assert not LeadScrewParams(nut_friction_coefficient=mu_star * (1 - 1e-6)).is_self_locking
    assert LeadScrewParams(nut_friction_coefficient=mu_star * (1 + 1e-6)).is_self_locking
    at = LeadScrewParams(nut_friction_coefficient=mu_star)
    assert at.back_drive_efficiency == pytest.approx(0.0, abs=1e-9)
    assert at.lower_torque_nm(100.0) == pytest.approx(0.0, abs=1e-12)


def test_slide_friction_stribeck_curve():
    f = SlideFrictionParams(coulomb_force_n=2.0, static_force_n=3.0, stribeck_velocity_m_s=1e-3)
    assert f.dry_friction_n(0.0) == 3.0
    assert f.dry_friction_n(1e-3) == pytest.approx(2.0 + math.exp(-1))
    assert f.dry_friction_n(0.1) == pytest.approx(2.0)


def test_bad_transmission_params_raise():
    with pytest.raises(ValueError, match="efficiency"):
        GearboxParams(efficiency=1.2)
    with pytest.raises(ValueError, match="nut_friction_coefficient"):
        LeadScrewParams(nut_friction_coefficient=-0.1)
    with pytest.raises(ValueError, match="static_force_n"):
        SlideFrictionParams(coulomb_force_n=3.0, static_force_n=2.0)
