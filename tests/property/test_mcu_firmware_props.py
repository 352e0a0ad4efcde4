"""Hypothesis: no frame sequence makes the firmware raise, drive beyond its duty limit, leave FAULT
without an explicit CLEAR_FAULT (SDO 2100h) or NMT RESET_NODE, or reject something without
counting it."""
import math
import struct

from hypothesis import given, settings, strategies as st

import dbc
from mcu_emulator import DifferentialPair, Firmware, FirmwareConfig, FootSensorConfig, Inputs, State
from mcu_emulator.config import PARAMETERS
from dbc import objects
from dbc.codec import robot
from mcu_emulator.protocol import NMT_COMMANDS, SETPOINT_RANGE, SETPOINT_SCALE, unpack_sdo_request

DB = dbc.load()
MS = 1_000_000
ID = {m.name: m.frame_id for m in DB.messages}
NMT, ESTOP, SYNC = ID["Nmt"], ID["EStop"], ID["Sync"]
SDO_REQUEST, SDO_RESPONSE = ID["LeftLeg_SdoRequest"], ID["LeftLeg_SdoResponse"]
SETPOINTS = [ID[f"LeftLeg_Setpoint{p}"] for p in range(3)]
KNOWN_IDS = [NMT, ESTOP, SYNC, *SETPOINTS, SDO_REQUEST, ID["RightLeg_Setpoint0"], ID["RightLeg_SdoRequest"],
             ID["LeftLeg_JointState0"], ID["LeftLeg_Status"]]
_REQUEST = robot()["LeftLeg_SdoRequest"]
_HEAD = ("SizeIndicated", "Expedited", "EmptyBytes", "Index", "SubIndex")
_DOWNLOAD = _REQUEST.packer(_HEAD + ("Data",), raw=_HEAD + ("Data",), mux=1)
_UPLOAD = _REQUEST.packer(("Index", "SubIndex"), raw=("Index", "SubIndex"), mux=2)
_PACK_NMT = robot()["Nmt"].packer(("Command", "NodeId"), raw=("Command", "NodeId"))

raw_frame = st.tuples(st.just("raw"), st.one_of(st.sampled_from(KNOWN_IDS), st.integers(0, 0x7FF)),
                      st.binary(min_size=0, max_size=8))
setpoint = st.tuples(st.just("setpoint"), st.sampled_from(SETPOINTS), st.integers(0, 3),
                     st.integers(-32768, 32767), st.integers(-32768, 32767))
config_value = st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -1.0, 0.0, 5.0, 50.0, 1e6]))
# an SDO read or write of a subindex of an object (a parameter, a communication object, CLEAR_FAULT
# or an unknown one)
config = st.tuples(st.just("config"), st.booleans(), st.integers(0, 17),
                   st.one_of(st.sampled_from(sorted(objects.index_names())), st.integers(0, 0xFFFF)),
                   config_value, st.sampled_from([None, 1, 2, 4]))
nmt = st.tuples(st.just("nmt"), st.sampled_from([*NMT_COMMANDS.values(), 7, 255]), st.sampled_from([0, 1, 2, 3]))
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
    fw.on_frame(NMT, _PACK_NMT(NMT_COMMANDS["START"], 1), 0)
    assert fw.state == State.OPERATIONAL
    return fw, inputs


def expected_bad_length(can_id, data):
    if can_id == SYNC:
        return len(data) > 1                 # SYNC with or without its counter byte
    lengths = {ESTOP: 1, NMT: 2, **{i: 5 for i in SETPOINTS}, SDO_REQUEST: 8}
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


def is_clear_fault(data: bytes) -> bool:
    if len(data) != 8:
        return False
    ccs, _s, expedited, _n, index, subindex, value = unpack_sdo_request(data)
    return (ccs, expedited, index, subindex, value) == (1, 1, objects.CLEAR_FAULT, 0, objects.CLEAR_FAULT_VALUE)


def leaves_fault_explicitly(action, data):
    """``data``: the frame the action sent (a config action's SDO request)."""
    reset = NMT_COMMANDS["RESET_NODE"]
    if action[0] == "nmt":
        return action[1] == reset and action[2] in (0, 1)
    if action[0] == "raw":
        can_id = action[1]
        return (can_id == NMT and len(data) == 2 and data[0] == reset and data[1] in (0, 1)) or (
            can_id == SDO_REQUEST and is_clear_fault(data))
    return action[0] == "config" and is_clear_fault(data)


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
        data = b""
        if kind == "raw":
            _, can_id, data = action
            fw.on_frame(can_id, data, t)
            if expected_bad_length(can_id, data) and before_state != State.BOOT:
                assert fw.malformed_frames == malformed + 1
        elif kind == "setpoint":
            _, can_id, mode, a, b = action
            data = bytes([mode]) + struct.pack("<hh", a, b)
            if fw.state == State.OPERATIONAL and mode:
                pair = SETPOINTS.index(can_id)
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
            _, write, subindex, index, value, size = action
            if write:
                bits = objects.real32_bits(value) if size in (None, 4) else int(abs(value)) & ((1 << 8 * size) - 1) \
                    if math.isfinite(value) else 0
                data = _DOWNLOAD(size is not None, 1, 4 - (size or 4), index, subindex, bits)
            else:
                data = _UPLOAD(index, subindex)
            stopped = fw.state == State.STOPPED
            fw.poll_tx(t)   # drain earlier responses (raw frames may have been SDO requests)
            fw.on_frame(SDO_REQUEST, data, t)
            responses = [d for i, d in fw.poll_tx(t) if i == SDO_RESPONSE]
            assert len(responses) == (0 if stopped else 1)       # no SDO in STOPPED (CiA 301)
            aborted = bool(responses) and responses[0][0] >> 5 == 4
            assert fw.rejected_config == rejected + aborted
            assert not aborted or fw.status_flags() & (1 << 12)
        elif kind == "nmt":
            fw.on_frame(NMT, _PACK_NMT(action[1], action[2]), t)
            if action[1] not in NMT_COMMANDS.values() and action[2] in (0, 1):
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
            assert leaves_fault_explicitly(action, data), action
        if fw.state != State.BOOT:     # RESET_NODE reboots: RAM counters start again at 0
            assert fw.malformed_frames >= malformed


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8)), max_size=30))
def test_random_frames_in_fault_never_leave_fault(frames):
    fw, inputs = make_firmware()
    fw.on_frame(ESTOP, b"\x01", 0)
    assert fw.state == State.FAULT
    for k, (can_id, data) in enumerate(frames):
        if leaves_fault_explicitly(("raw", can_id, data), data):
            continue
        fw.on_frame(can_id, data, k * MS)
        fw.control_isr(k * MS, inputs)
        assert fw.state == State.FAULT
        assert all(fw.outputs.brake)
