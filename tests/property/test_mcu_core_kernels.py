"""The firmware's compiled ISR kernels (mcu_emulator.core) over several rows at once: equal, bit for
bit, to their own uncompiled form on random states and inputs; never a duty beyond the limit;
FAULT never left and always braked, whatever the inputs."""
import numpy as np
from hypothesis import given, settings, strategies as st

from mcu_emulator import core
from mcu_emulator.core import (
    APPLIED, BRAKE, CURRENT_COUNTS, DIR, DUTY, FAULTS, I_ROWS, KT_POINTS, LIVE, MIX_A, MIX_B, MIX_WA,
    MIX_WB, MODE0, N_CHANNELS, OC_COUNT, OC_HOLD, OC_SCALE, OC_SEEN, POT_COUNTS, PWM, REPORT,
    SETPOINT, SPLIT_A, SPLIT_B, SPLIT_KA, SPLIT_KB, STATE, THERMAL_COUNT, THERMAL_FLAG, THETA,
    VELOCITY, FirmwareArrays,
)
from mcu_emulator.state_machine import State

MS = 1_000_000


def random_arrays(seed: int, rows: int, channels: int) -> FirmwareArrays:
    """A batch of firmware rows in random (valid) states: any mode, state, counters and inputs."""
    rng = np.random.default_rng(seed)
    a = FirmwareArrays(rows, channels, 4)
    F, I, RF, RI = a.F, a.I, a.RF, a.RI
    for r in range(rows):
        n = int(rng.integers(1, channels + 1))
        RI[N_CHANNELS, r] = n
        for c in range(n):
            I[MIX_A, r, c], F[MIX_WA, r, c], I[MIX_B, r, c], F[MIX_WB, r, c] = c, 1.0, c, 0.0
            I[SPLIT_A, r, c], F[SPLIT_KA, r, c], I[SPLIT_B, r, c], F[SPLIT_KB, r, c] = c, 1.0, c, 0.0
        for p in range(0, n - 1, 2):
            if rng.random() < 0.6:            # a differential pair (p, p + 1)
                k = float(rng.uniform(0.3, 2.0))
                I[MIX_B, r, p], F[MIX_WB, r, p], I[MIX_A, r, p + 1] = p + 1, k, p
                I[MIX_B, r, p + 1], F[MIX_WB, r, p + 1] = p + 1, -k
                F[SPLIT_KA, r, p], F[SPLIT_KA, r, p + 1] = 0.5, 0.5
                I[SPLIT_B, r, p], F[SPLIT_KB, r, p] = p + 1, 0.5 / k
                I[SPLIT_A, r, p + 1], I[SPLIT_B, r, p + 1], F[SPLIT_KB, r, p + 1] = p, p + 1, -0.5 / k
        pts = int(rng.integers(1, 5))
        I[KT_POINTS, r] = pts
        a.KX[r, :, :pts] = np.sort(rng.choice(np.arange(-60.0, 61.0, 5.0), pts, replace=False))
        a.KY[r, :, :pts] = rng.uniform(0.2, 3.0, (channels, pts))
        RI[STATE, r] = rng.choice([State.PRE_OPERATIONAL, State.OPERATIONAL, State.OPERATIONAL, State.FAULT])
        RI[MODE0:MODE0 + 8, r] = rng.integers(0, 4, 8)
        RI[core.RAIL_TICKS, r], RI[core.STUCK_TICKS, r] = rng.integers(1, 6, 2)
        RI[core.OC_TICKS, r], RI[core.THERMAL_TICKS, r] = rng.integers(1, 6, 2)
        RI[core.RAIL_LO, r] = rng.integers(0, 20)
        RI[core.WATCHDOG_NS, r] = rng.integers(1, 30) * MS
        RI[core.LAST_FEED_NS, r] = rng.integers(0, 30) * MS
        RI[core.HAVE_SAMPLE, r] = rng.integers(0, 2)
        RI[core.BOARD_TEMP_COUNTS, r] = rng.choice([-1, 300, 1000])
        RI[FAULTS, r] = rng.choice([0, 0, core.FAULT_ESTOP])
    F[:15] = rng.uniform(0.0, 1.0, F[:15].shape)
    F[core.T_POSITION_KP] *= 40.0
    F[core.T_POSITION_KI] *= 500.0
    F[core.T_INTEGRAL_LIMIT] *= 100.0
    F[core.T_DUTY_LIMIT] *= 100.0
    F[core.T_POSITION_MIN] = -F[core.T_POSITION_MIN] * 60.0
    F[core.T_POSITION_MAX] *= 60.0
    F[core.T_CURRENT_LIMIT] *= 6.0
    F[core.T_CURRENT_KP] *= 20.0
    F[core.T_CURRENT_KI] *= 8000.0
    F[core.T_TORQUE_LIMIT] *= 30.0
    F[core.T_POT_ZERO] = 2048.0 + (F[core.T_POT_ZERO] - 0.5) * 100.0
    F[core.T_POT_DPC] = np.where(rng.random(F[core.T_POT_DPC].shape) < 0.5, 1.0, -1.0) * 340.0 / 4096.0
    F[core.T_BACK_DRIVE_RATIO] = np.where(F[core.T_BACK_DRIVE_RATIO] < 0.5, 1.0, F[core.T_BACK_DRIVE_RATIO])
    F[core.T_FRICTION_VELOCITY] = 0.1 + 10.0 * F[core.T_FRICTION_VELOCITY]
    F[THETA] = rng.uniform(-70.0, 70.0, F[THETA].shape)
    F[VELOCITY] = rng.normal(0.0, 100.0, F[VELOCITY].shape)
    F[SETPOINT] = rng.uniform(-100.0, 100.0, F[SETPOINT].shape)
    F[DUTY] = rng.uniform(-100.0, 100.0, F[DUTY].shape)
    F[APPLIED] = rng.uniform(-100.0, 100.0, F[APPLIED].shape)
    F[core.INTEGRAL] = rng.uniform(-50.0, 50.0, F[core.INTEGRAL].shape)
    F[core.CURRENT_INTEGRAL] = rng.uniform(-50.0, 50.0, F[core.CURRENT_INTEGRAL].shape)
    F[core.CURRENT_TARGET] = rng.uniform(-8.0, 8.0, F[core.CURRENT_TARGET].shape)
    F[OC_SCALE] = rng.choice([1.0, 0.5], F[OC_SCALE].shape)
    RF[core.DT_S], RF[core.DT_CURRENT_S] = 1e-3, 1e-4
    RF[core.VEL_ALPHA] = 0.22
    RF[core.AMPS_PER_COUNT] = 5.0 / 4096 / 2000.0 / 377e-6
    RF[core.STUCK_DUTY_PCT] = 60.0
    RF[core.THERMAL_DERATE] = RF[core.OC_DERATE] = 0.5
    RF[core.TEMPERATURE_C] = 25.0
    RF[core.ADC_REFERENCE_V], RF[core.TEMP_V_AT_0C], RF[core.TEMP_V_PER_C] = 5.0, 0.5, 0.01
    I[POT_COUNTS] = rng.choice([0, 5, 2048, 4095], I[POT_COUNTS].shape) + rng.integers(-1, 2, I[POT_COUNTS].shape)
    I[POT_COUNTS] = np.where(rng.random(I[POT_COUNTS].shape) < 0.5, rng.integers(1500, 2600, I[POT_COUNTS].shape),
                             np.clip(I[POT_COUNTS], 0, 4095))
    I[core.LAST_POT] = np.where(rng.random(I[POT_COUNTS].shape) < 0.5, I[POT_COUNTS], -1)
    I[CURRENT_COUNTS] = rng.integers(0, 4096, I[CURRENT_COUNTS].shape)
    I[THERMAL_FLAG] = rng.random(I[THERMAL_FLAG].shape) < 0.2
    for row in (OC_SEEN, THERMAL_COUNT, core.RAIL_COUNT, core.STUCK_COUNT):
        I[row] = rng.integers(0, 3, I[row].shape)
    I[OC_COUNT] = rng.integers(0, 10, I[OC_COUNT].shape)
    I[OC_HOLD] = rng.integers(0, 3, I[OC_HOLD].shape)
    I[DIR] = rng.integers(0, 2, I[DIR].shape)
    I[PWM] = rng.integers(0, 1024, I[PWM].shape)
    I[BRAKE] = rng.integers(0, 2, I[BRAKE].shape)
    RI[core.HAS_FOOT] = rng.integers(0, 2, rows)
    a.FOOT[:] = rng.normal(0.0, 1.0, a.FOOT.shape)
    a.FOOT[:, core.FOOT_COUNTS] = rng.integers(-2000, 2000, (rows, 4))
    for r in range(rows):
        if RI[STATE, r] != State.OPERATIONAL:    # as the face leaves them: braked
            I[PWM, r], I[DIR, r], I[BRAKE, r], F[APPLIED, r] = 1023, 1, 1, 0.0
    return a


def copy(a: FirmwareArrays) -> FirmwareArrays:
    b = FirmwareArrays(a.rows, a.channels, a.KX.shape[2])
    for name in ("F", "I", "RF", "RI", "KX", "KY", "FOOT"):
        getattr(b, name)[...] = getattr(a, name)
    return b


def assert_same(a: FirmwareArrays, b: FirmwareArrays) -> None:
    for name in ("F", "I", "RF", "RI", "FOOT"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def run_period(a, t_ns, control, current):
    reports = control(0, a.rows, t_ns, *a.kernel_args())
    reports = (reports, a.RI[REPORT].tolist(), core.apply_reports(0, a.rows, a.RI, a.FSM))
    for _ in range(3):
        current(0, a.rows, a.F, a.I, a.RF, a.RI)
    return reports


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 5), st.integers(1, 6))
def test_compiled_kernels_equal_their_uncompiled_form(seed, rows, channels):
    compiled = random_arrays(seed, rows, channels)
    reference = copy(compiled)
    control, current = core.control_isr_rows, core.current_isr_rows
    saved = {name: v for name, v in vars(core).items() if hasattr(v, "py_func")}
    t = 20 * MS
    got = [run_period(compiled, t + k * MS, control, current) for k in range(3)]
    try:
        for name, v in saved.items():      # the reference: every kernel uncompiled
            setattr(core, name, v.py_func)
        want = [run_period(reference, t + k * MS, core.control_isr_rows, core.current_isr_rows)
                for k in range(3)]
    finally:
        for name, v in saved.items():
            setattr(core, name, v)
    assert got == want
    assert_same(compiled, reference)


def duty_limits(a):
    """The duty limit per channel as the ISR applies it (derated while the thermal count is up)."""
    limit = a.F[core.T_DUTY_LIMIT].copy()
    derate = a.RF[core.THERMAL_DERATE][:, None]
    return np.where(a.I[THERMAL_COUNT] > 0, limit * derate, limit)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 5), st.integers(1, 6), st.integers(1, 6))
def test_no_duty_beyond_the_limit_and_fault_never_left(seed, rows, channels, periods):
    a = random_arrays(seed, rows, channels)
    rng = np.random.default_rng(seed + 1)
    faulted = a.RI[STATE] == State.FAULT
    for k in range(periods):
        state_before = a.RI[STATE].copy()
        a.I[POT_COUNTS] = rng.integers(0, 4096, a.I[POT_COUNTS].shape)
        a.I[THERMAL_FLAG] = rng.random(a.I[THERMAL_FLAG].shape) < 0.2
        core.control_isr_rows(0, rows, (20 + k) * MS, *a.kernel_args())
        # the kernels never change the state, they report; a FAULT row reports nothing
        np.testing.assert_array_equal(a.RI[STATE], state_before)
        reported = a.RI[REPORT] != 0
        assert not reported[faulted].any()
        for r in np.flatnonzero(reported):      # a reported fault brakes its row at once
            n = a.RI[N_CHANNELS, r]
            assert (a.I[BRAKE, r, :n] == 1).all() and a.RI[FAULTS, r] != 0
        core.apply_reports(0, rows, a.RI, a.FSM)   # the table: PRE_OPERATIONAL/OPERATIONAL -> FAULT
        np.testing.assert_array_equal(a.RI[STATE][reported], State.FAULT)
        faulted |= reported
        for _ in range(4):
            limits = duty_limits(a)
            a.I[CURRENT_COUNTS] = rng.integers(0, 4096, a.I[CURRENT_COUNTS].shape)
            core.current_isr_rows(0, rows, a.F, a.I, a.RF, a.RI)
            for r in range(rows):
                n = a.RI[N_CHANNELS, r]
                driven = a.I[BRAKE, r, :n] == 0
                assert (a.I[PWM, r, :n] >= 0).all() and (a.I[PWM, r, :n] <= 1023).all()
                # sign-magnitude: |duty| <= limit -> counts <= floor(limit * 10.23 + 0.5)
                bound = np.floor(limits[r, :n] * 10.23 + 0.5)
                assert (a.I[PWM, r, :n][driven] <= bound[driven]).all()
        # FAULT is never left, and a FAULT row stays braked
        np.testing.assert_array_equal(a.RI[STATE][faulted], State.FAULT)
        for r in np.flatnonzero(faulted):
            n = a.RI[N_CHANNELS, r]
            assert (a.I[BRAKE, r, :n] == 1).all() and (a.I[PWM, r, :n] == 1023).all()


def test_a_row_range_leaves_the_other_rows_alone():
    a = random_arrays(7, 4, 3)
    b = copy(a)
    core.control_isr_rows(1, 3, 25 * MS, *a.kernel_args())
    core.current_isr_rows(1, 3, a.F, a.I, a.RF, a.RI)
    for name in ("F", "I"):
        np.testing.assert_array_equal(getattr(a, name)[:, [0, 3]], getattr(b, name)[:, [0, 3]])
    np.testing.assert_array_equal(a.RI[:, [0, 3]], b.RI[:, [0, 3]])
    assert not np.array_equal(a.F[:, 1:3], b.F[:, 1:3])
    assert I_ROWS == a.I.shape[0] and LIVE < a.RI.shape[0]
