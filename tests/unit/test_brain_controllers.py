"""Controllers: shapes, eq. 7 against a hand step, the dt/tau bound, masking, FFNN."""
import numpy as np
import pytest

from controllers.networks import (
    DEFAULT_FORCE_REF_N, DT_OVER_TAU_MAX, Ctrnn, CtrnnParams, FfnnParams)
from controllers.genome import TAU_MIN_S, CtrnnArch, FfnnArch, make_arch


def _ctrnn_params(m=2, n=7, tau=0.05, seed=0, active=None):
    rng = np.random.default_rng(seed)
    return CtrnnParams(weights=rng.normal(0, 1, (m, n, n)), biases=rng.normal(0, 1, (m, n)),
                       taus_s=np.full((m, n), tau), gains=np.array([0.7, 1.3][:m]),
                       active=np.ones((m, n), bool) if active is None else active)


def test_ctrnn_shapes_and_broadcast_over_robots():
    ctl = Ctrnn(_ctrnn_params())
    ctl.reset(6)  # 2 networks x 3 robots each
    out = ctl.step(np.full((6, 4), DEFAULT_FORCE_REF_N), 0.001)
    assert out.shape == (6, 2)
    # robots driven by the same network with the same input behave identically
    np.testing.assert_array_equal(out[0], out[1])
    assert not np.array_equal(out[0], out[3])


def test_ctrnn_eq7_hand_step():
    p = _ctrnn_params(m=1, n=6, tau=0.02)
    ctl = Ctrnn(p)
    ctl.reset(1)
    x = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.4])
    ctl.state[0, 0, :] = x
    forces = np.array([[10.0, 20.0, 5.0, 30.0]])
    dt = 0.001
    out = ctl.step(forces, dt)
    # eq. 7 by hand: tau dx/dt + x = tanh(b (W x + I + theta)), exponential Euler
    I = np.zeros(6)
    I[:4] = forces[0] / DEFAULT_FORCE_REF_N - 1.0
    target = np.tanh(p.gains[0] * (p.weights[0] @ x + I + p.biases[0]))
    expected = x + (1.0 - np.exp(-dt / 0.02)) * (target - x)
    np.testing.assert_allclose(ctl.state[0, 0], expected, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(out[0], 10.0 * expected[4:6], rtol=1e-13)


def test_ctrnn_converges_to_fixed_point_of_eq7_with_zero_weights():
    p = CtrnnParams(weights=np.zeros((1, 6, 6)), biases=np.full((1, 6), 0.3), taus_s=np.full((1, 6), 0.01),
                    gains=np.array([2.0]), active=np.ones((1, 6), bool))
    ctl = Ctrnn(p)
    ctl.reset(1)
    for _ in range(500):  # 50 time constants
        out = ctl.step(np.full((1, 4), DEFAULT_FORCE_REF_N), 0.001)
    np.testing.assert_allclose(out[0], 10.0 * np.tanh(0.6), rtol=1e-9)


def test_ctrnn_dt_tau_bound_enforced():
    ctl = Ctrnn(_ctrnn_params(tau=0.004))
    ctl.reset()
    forces = np.zeros((2, 4))
    ctl.step(forces, DT_OVER_TAU_MAX * 0.004)  # exactly at the bound is fine
    with pytest.raises(ValueError, match="dt_s"):
        ctl.step(forces, 0.001)


def test_decoded_genomes_meet_the_bound_at_1ms():
    arch = CtrnnArch(8)
    genomes = -np.ones((1, arch.genome_length))  # every tau at its minimum
    params = arch.decode(genomes)
    assert params.tau_min_s == pytest.approx(TAU_MIN_S)
    ctl = arch.controller(genomes)
    ctl.reset(1)
    ctl.step(np.zeros((1, 4)), 0.001)


def test_ctrnn_rejects_bad_params_and_inputs():
    with pytest.raises(ValueError, match="taus_s"):
        _ctrnn_params(tau=0.0)
    active = np.ones((2, 7), bool)
    active[0, 4] = False
    with pytest.raises(ValueError, match="active"):
        _ctrnn_params(active=active)
    ctl = Ctrnn(_ctrnn_params())
    ctl.reset(2)
    with pytest.raises(ValueError, match="corner_forces_n"):
        ctl.step(np.zeros((3, 4)), 0.001)
    with pytest.raises(ValueError, match="corner_forces_n"):
        ctl.step(np.array([[np.nan, 0, 0, 0]] * 2), 0.001)
    with pytest.raises(ValueError, match="n"):
        ctl.reset(3)
    with pytest.raises(ValueError, match="dt_s"):
        ctl.step(np.zeros((2, 4)), -1.0)


def test_inactive_neurons_are_cut_off():
    active = np.ones((1, 7), bool)
    active[0, 6] = False
    p = _ctrnn_params(m=1, active=active)
    q = CtrnnParams(weights=p.weights[:, :6, :6], biases=p.biases[:, :6], taus_s=p.taus_s[:, :6],
                    gains=p.gains, active=np.ones((1, 6), bool))
    a, b = Ctrnn(p), Ctrnn(q)
    a.reset(1)
    b.reset(1)
    rng = np.random.default_rng(3)
    for _ in range(50):
        f = rng.uniform(0, 30, (1, 4))
        np.testing.assert_allclose(a.step(f, 0.001), b.step(f, 0.001), rtol=1e-12, atol=1e-14)
    assert a.state[0, 0, 6] == 0.0


@pytest.mark.parametrize("hidden", [0, 3])
def test_ffnn_shapes_and_hand_value(hidden):
    arch = FfnnArch(hidden)
    g = np.random.default_rng(1).uniform(-1, 1, (2, arch.genome_length))
    ctl = arch.controller(g)
    ctl.reset(4)
    f = np.random.default_rng(2).uniform(0, 30, (4, 4))
    out = ctl.step(f, 0.001)
    assert out.shape == (4, 2)
    p = ctl.params
    u = f[2] / DEFAULT_FORCE_REF_N - 1.0  # robot 2 belongs to network 1
    if hidden:
        u = np.tanh(p.w_hidden[1] @ u + p.b_hidden[1])
    np.testing.assert_allclose(out[2], 10.0 * np.tanh(p.w_out[1] @ u + p.b_out[1]), rtol=1e-12)


def test_ffnn_params_shape_checked():
    with pytest.raises(ValueError, match="w_out"):
        FfnnParams(w_hidden=np.zeros((1, 0, 4)), b_hidden=np.zeros((1, 0)), w_out=np.zeros((1, 2, 3)),
                   b_out=np.zeros((1, 2)))


def test_make_arch_names():
    assert make_arch("ffnn").name == "ffnn"
    assert make_arch("ctrnn").genome_length == 8 * 8 + 2 * 8 + 1
    assert make_arch("ctrnn-var").genome_length == 12 * 12 + 2 * 12 + 1 + 12
    with pytest.raises(ValueError, match="arch"):
        make_arch("lstm")
