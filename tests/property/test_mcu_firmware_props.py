"""Hypothesis: no frame sequence makes the firmware raise, drive beyond its duty limit, leave FAULT
without an explicit NMT CLEAR_FAULT/RESET_NODE, or reject something without counting it."""
import math
import struct

from hypothesis import given, settings, strategies as st

import dbc
from mcu_emulator import DifferentialPair, Firmware, FirmwareConfig, FootSensorConfig, Inputs, State
from mcu_emulator.config import PARAMETERS
from mcu_emulator.protocol import SETPOINT_RANGE, SETPOINT_SCALE

DB = dbc.load()
MS = 1_000_000
KNOWN_IDS = [0x000, 0x001, 0x010, 0x020, 0x021, 0x022, 0x601, 0x028, 0x602, 0x110, 0x501]

raw_frame = st.tuples(st.just("raw"), st.one_of(st.sampled_from(KNOWN_IDS), st.integers(0, 0x7FF)),
                      st.binary(min_size=0, max_size=8))
setpoint = st.tuples(st.just("setpoint"), st.sampled_from([0x20, 0x21, 0x22]), st.integers(0, 3),
                     st.integers(-32768, 32767), st.integers(-32768, 32767))
config_value = st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -1.0, 0.0, 5.0, 50.0, 1e6]))
config = st.tuples(st.just("config"), st.integers(0, 15), st.integers(0, 15),
                   st.one_of(st.sampled_from(sorted(PARAMETERS)), st.integers(0, 255)), config_value)
nmt = st.tuples(st.just("nmt"), st.sampled_from([1, 2, 128, 129, 130, 7, 255]), st.sampled_from([0, 1, 2, 3]))
tick = st.tuples(st.just("tick"), st.integers(1, 30), st.lists(st.integers(0, 4095), min_size=6, max_size=6),
                 st.lists(st.integers(0, 4095), min_size=6, max_size=6), st.lists(st.booleans(), min_size=6, max_size=6))
actions = st.lists(st.one_of(raw_frame, setpoint, config, nmt, tick), min_size=1, max_size=40)


def make_firmware(n_channels=2):
    pairs = (DifferentialPair(0, 1, 0.5),) + ((DifferentialPair(2, 3, 2.0),) if n_channels >= 4 else ())
    cfg = FirmwareConfig(n_channels=n_channels, differential_pairs=pairs, foot=FootSensorConfig(),
                         watchdog_ms=20.0)
    fw = Firmware(cfg, DB)
    inputs = Inputs(n_channels)
    fw.control_isr(0, inputs)
    fw.on_frame(0x001, bytes([1, 1]), 0)
    assert fw.state == State.OPERATIONAL
    return fw, inputs


def expected_bad_length(can_id, data):
    lengths = {0x000: 1, 0x001: 2, 0x010: 1, 0x020: 5, 0x021: 5, 0x022: 5, 0x601: 7}
    return can_id in lengths and len(data) != lengths[can_id]


def isr_duty_limits(fw):
    """The duty limits an ISR run now works with (a configuration write takes effect at the next
    ISR: the PWM registers keep what the last one wrote)."""
    return [fw.tunables(c)["duty_limit_pct"] for c in range(fw.n)]


def check_outputs(fw, limits):
    out = fw.outputs
    for c in range(fw.n):
        assert 0 <= out.pwm_counts[c] <= 1023
        if not out.brake[c]:
            limit = limits[c]
            assert out.pwm_counts[c] <= math.floor(limit * 10.23 + 0.5), (c, out.pwm_counts[c], limit)
        if fw.state != State.OPERATIONAL:
            assert out.brake[c] and out.pwm_counts[c] == 1023


def leaves_fault_explicitly(action):
    return action[0] == "nmt" and action[1] in (129, 130) and action[2] in (0, 1) or (
        action[0] == "raw" and action[1] == 0x001 and len(action[2]) == 2 and action[2][0] in (129, 130)
        and action[2][1] in (0, 1))


@settings(max_examples=80, deadline=None)
@given(st.sampled_from([2, 6]), actions)
def test_firmware_survives_any_frame_sequence(n_channels, sequence):
    fw, inputs = make_firmware(n_channels)
    limits = isr_duty_limits(fw)
    t = 0
    for action in sequence:
        before_state = fw.state
        malformed, clamped, rejected = fw.malformed_frames, fw.clamped_setpoints, fw.rejected_config
        expect_clamped = 0
        kind = action[0]
        if kind == "raw":
            _, can_id, data = action
            fw.on_frame(can_id, data, t)
            if expected_bad_length(can_id, data) and before_state != State.BOOT:
                assert fw.malformed_frames == malformed + 1
        elif kind == "setpoint":
            _, can_id, mode, a, b = action
            data = bytes([mode]) + struct.pack("<hh", a, b)
            if fw.state == State.OPERATIONAL and mode:
                pair = can_id - 0x20
                for j, raw in enumerate((a, b)):
                    c = 2 * pair + j
                    if c >= fw.n:
                        continue
                    tun, v = fw.tunables(c), raw * SETPOINT_SCALE[mode]
                    span = SETPOINT_RANGE[mode]
                    if mode == 2:
                        lo, hi = max(-span, tun["position_min_deg"]), min(span, tun["position_max_deg"])
                    else:
                        hi = min(span, tun["duty_limit_pct" if mode == 1 else "torque_limit_nm"])
                        lo = -hi
                    expect_clamped += v < lo or v > hi
            fw.on_frame(can_id, data, t)
            assert fw.clamped_setpoints == clamped + expect_clamped
        elif kind == "config":
            _, command, channel, index, value = action
            data = bytes([command | channel << 4, index]) + struct.pack("<f", value) + b"\x07"
            fw.poll_tx(t)   # drain earlier responses (raw frames may have been config requests)
            fw.on_frame(0x601, data, t)
            responses = [d for i, d in fw.poll_tx(t) if i == 0x581]
            assert len(responses) == 1
            result = responses[0][7]
            assert fw.rejected_config == rejected + (result != 0)
            assert result == 0 or fw.status_flags() & (1 << 12)
        elif kind == "nmt":
            fw.on_frame(0x001, bytes([action[1], action[2]]), t)
            if action[1] not in (1, 2, 128, 129, 130) and action[2] in (0, 1):
                assert fw.malformed_frames == malformed + 1
        else:
            _, n, pots, currents, flags = action
            k = fw.n
            inputs.pot_counts, inputs.current_counts, inputs.thermal_flag = pots[:k], currents[:k], flags[:k]
            limits = isr_duty_limits(fw)
            for _ in range(n):
                t += MS
                fw.control_isr(t, inputs)
                for j in range(10):
                    fw.current_isr(t + j * 100_000, inputs)
                    check_outputs(fw, limits)
                fw.poll_tx(t)
        check_outputs(fw, limits)
        if before_state == State.FAULT and fw.state != State.FAULT:
            assert leaves_fault_explicitly(action), action
        if fw.state != State.BOOT:     # RESET_NODE reboots: RAM counters start again at 0
            assert fw.malformed_frames >= malformed


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8)), max_size=30))
def test_random_frames_in_fault_never_leave_fault(frames):
    fw, inputs = make_firmware()
    fw.on_frame(0x000, b"\x01", 0)
    assert fw.state == State.FAULT
    for k, (can_id, data) in enumerate(frames):
        if can_id == 0x001 and len(data) == 2 and data[0] in (129, 130) and data[1] in (0, 1):
            continue
        fw.on_frame(can_id, data, k * MS)
        fw.control_isr(k * MS, inputs)
        assert fw.state == State.FAULT
        assert all(fw.outputs.brake)
