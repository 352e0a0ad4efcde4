"""Properties of the foot-sensor models over random inputs."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.foot_sensor import (
    CylinderSensorParams,
    LoadCellParams,
    analytic_transform_strain,
    centre_of_pressure,
    compressive_strains,
    load_cell_counts,
    nominal_load_cell_calibration,
    zmp_support_check,
)
from sim.foot_sensor.bridge import BridgeChainParams

finite = st.floats(-1e3, 1e3, allow_nan=False)
radius = st.floats(0.003, 0.05)
modulus = st.floats(1e9, 400e9)


@settings(max_examples=50, deadline=None)
@given(load=st.tuples(st.floats(0, 2000), st.floats(-50, 50), st.floats(-50, 50)), r=radius, e=modulus)
def test_eq10_inverts_beam_theory_for_any_geometry(load, r, e):
    p = CylinderSensorParams(radius_m=r, youngs_modulus_pa=e)
    recovered = analytic_transform_strain(p) @ compressive_strains([load], p)[0]
    np.testing.assert_allclose(recovered, load, rtol=1e-9, atol=1e-9 * (1 + np.abs(load).max()))


@settings(max_examples=50, deadline=None)
@given(forces=arrays(float, (8, 4), elements=st.one_of(st.just(0.0), st.floats(1e-3, 500))))
def test_cop_of_unilateral_forces_lies_in_the_foot(forces):
    # Corners are either off (0 N) or clearly in contact (>= 1 mN, above the 1 uN contact threshold).
    cop, total = centre_of_pressure(forces)
    loaded = total > 0
    assert np.all(np.abs(cop[loaded, 0]) <= 0.15 + 1e-12)
    assert np.all(np.abs(cop[loaded, 1]) <= 0.05 + 1e-12)
    check = zmp_support_check(forces)
    # The CoP of the loaded corners never leaves their own support polygon.
    assert np.all(check.margin_m[loaded] >= -1e-12)


@settings(max_examples=50, deadline=None)
@given(forces=arrays(float, (5, 4), elements=st.floats(0, 230)))
def test_load_cell_round_trip_within_half_a_count(forces):
    p = LoadCellParams(chain=BridgeChainParams(amplifier_gain=400.0, zero_output_fraction=0.05, input_noise_v_rms=0.0))
    back = nominal_load_cell_calibration(p).newtons(load_cell_counts(forces, p))
    assert np.abs(back - forces).max() <= 0.5 / p.counts_per_newton + 1e-9
