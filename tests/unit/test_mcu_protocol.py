"""The firmware's hand-written packers agree with cantools on robot.dbc."""
import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

import dbc
from mcu_emulator import protocol as p

DB = dbc.load()


def msg(name):
    return DB.get_message_by_name(name)


def test_node_protocol_finds_each_nodes_messages():
    left = p.NodeProtocol.from_db(DB, "MCU_LEFT_LEG")
    assert left.node_id == 1 and left.estop_id == 0 and left.nmt_id == 1 and left.sync_id == 0x10
    assert left.setpoint_ids == {0x20: (0, 2), 0x21: (1, 2), 0x22: (2, 2)}
    assert left.config_request_id == 0x601 and left.config_response_id == 0x581
    assert {t.name: t.cycle_ms for t in left.periodic} == {
        "LeftFoot_Corners": 5, "LeftFoot_Wrench": 10, "LeftLeg_JointState0": 5,
        "LeftLeg_JointState1": 5, "LeftLeg_JointState2": 5, "LeftLeg_Status": 100,
        "LeftLeg_Counters": 500}
    spine = p.NodeProtocol.from_db(DB, "MCU_SPINE", {"Spine_Status": 20})
    assert spine.setpoint_ids == {0x30: (0, 2), 0x31: (1, 1)}
    assert spine.joints_per_pair == {0: 2, 1: 1}
    assert {t.kind for t in spine.periodic} == {"JointState", "Status", "Counters"}
    assert [t.cycle_ms for t in spine.periodic if t.kind == "Status"] == [20]
    with pytest.raises(ValueError, match="node_name"):
        p.NodeProtocol.from_db(DB, "MCU_TAIL")


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-204.8, 204.75), st.floats(-512, 511.5), st.floats(-6.4, 6.35)),
                min_size=2, max_size=2))
def test_joint_state_matches_cantools(joints):
    m = msg("LeftLeg_JointState0")
    data = p.pack_joint_state(*zip(*joints))
    decoded = m.decode(data)
    for (a, v, i), name in zip(joints, ("AnklePitch", "AnkleRoll")):
        assert decoded[f"{name}_Position"] == pytest.approx(a, abs=0.025 + 1e-9)
        assert decoded[f"{name}_Velocity"] == pytest.approx(v, abs=0.25 + 1e-9)
        assert decoded[f"{name}_Current"] == pytest.approx(i, abs=0.025 + 1e-9)
    expected = m.encode({f"{n}_{k}": decoded[f"{n}_{k}"] for n in ("AnklePitch", "AnkleRoll")
                         for k in ("Position", "Velocity", "Current")})
    assert data == expected


def test_joint_state_saturates_out_of_range_values():
    decoded = msg("Spine_JointState1").decode(p.pack_joint_state([500.0], [-2000.0], [9.0]))
    assert decoded == pytest.approx({"SpineYaw_Position": 204.75, "SpineYaw_Velocity": -512.0,
                                     "SpineYaw_Current": 6.35})


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-655, 655), min_size=4, max_size=4),
       st.floats(-1638, 1638), st.floats(-65, 65), st.floats(-65, 65))
def test_corners_and_wrench_match_cantools(forces, fz, mx, my):
    corners = msg("LeftFoot_Corners").decode(p.pack_corners(forces))
    names = ("FrontLeft", "RearLeft", "RearRight", "FrontRight")
    for f, n in zip(forces, names):
        assert corners[f"Force_{n}"] == pytest.approx(f, abs=0.01 + 1e-9)
    wrench = msg("RightFoot_Wrench").decode(p.pack_wrench(fz, mx, my))
    assert wrench["Fz"] == pytest.approx(fz, abs=0.025 + 1e-9)
    assert wrench["Mx"] == pytest.approx(mx, abs=0.001 + 1e-9)
    assert wrench["My"] == pytest.approx(my, abs=0.001 + 1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 3), st.integers(0, 15), st.integers(0, (1 << 16) - 1), st.integers(-128, 127),
       st.integers(0, 255), st.integers(0, 255), st.integers(0, 0xFFFF))
def test_status_matches_cantools(state, hb, flags, temp, tec, rec, mask):
    from dbc.build_robot_dbc import STATUS_BITS
    decoded = msg("LeftLeg_Status").decode(p.pack_status(state, hb, flags, temp, tec, rec, mask),
                                           decode_choices=False)
    assert decoded["State"] == state and decoded["HeartbeatCounter"] == hb
    for i, (name, _) in enumerate(STATUS_BITS):
        assert decoded[name] == (flags >> i) & 1, name
    assert (decoded["Temperature"], decoded["CanTec"], decoded["CanRec"], decoded["FaultedChannels"]) == (
        temp, tec, rec, mask)


def test_counters_and_config_response_match_cantools():
    c = msg("LeftLeg_Counters").decode(p.pack_counters(70000, 3, 2, 300, 3, 0), decode_choices=False)
    assert c == {"MalformedFrames": 65535, "ClampedSetpoints": 3, "RejectedConfig": 2,
                 "WatchdogTrips": 255, "LastConfigResult": 3, "BusOffEvents": 0}
    c = msg("LeftLeg_Counters").decode(p.pack_counters(0, 0, 0, 0, 9, 4), decode_choices=False)
    assert (c["LastConfigResult"], c["BusOffEvents"]) == (9, 4)
    c = msg("LeftLeg_Counters").decode(p.pack_counters(0, 0, 0, 0, 9, 300), decode_choices=False)
    assert (c["LastConfigResult"], c["BusOffEvents"]) == (9, 15)   # saturates
    r = msg("LeftLeg_ConfigResponse").decode(p.pack_config_response(1, 5, 32, 75.5, 9, 0),
                                             decode_choices=False)
    assert r == {"Command": 1, "Channel": 5, "Parameter": 32, "Value": 75.5, "Sequence": 9, "Result": 0}


def test_config_request_layout_matches_cantools():
    m = msg("LeftLeg_ConfigRequest")
    data = m.encode({"Command": "WRITE", "Channel": 3, "Parameter": "CURRENT_LIMIT_A", "Value": 2.5,
                     "Sequence": 200})
    head, index, value, seq = p.CONFIG_REQUEST.unpack(data)
    assert (head & 15, head >> 4, index, value, seq) == (1, 3, 7, 2.5, 200)


def test_setpoint_scaling_matches_the_dbc():
    m = msg("LeftLeg_Setpoint1")
    for mode, suffix in ((1, "Duty"), (2, "Position"), (3, "Torque")):
        sig = m.get_signal_by_name(f"HipPitch_{suffix}")
        assert sig.scale == p.SETPOINT_SCALE[mode]
        assert sig.maximum == p.SETPOINT_RANGE[mode] == -sig.minimum
        data = m.encode({"Mode": mode, f"HipPitch_{suffix}": sig.maximum / 2, f"HipRoll_{suffix}": 0})
        raw = struct.unpack_from("<h", data, 1)[0]
        assert math.isclose(raw * p.SETPOINT_SCALE[mode], sig.maximum / 2)


def test_unknown_cycle_override_is_rejected():
    with pytest.raises(ValueError, match="tx_cycle_ms: unknown message 'Nope'"):
        p.NodeProtocol.from_db(DB, "MCU_LEFT_LEG", {"Nope": 1})
    with pytest.raises(ValueError, match="must be > 0"):
        p.NodeProtocol.from_db(DB, "MCU_LEFT_LEG", {"LeftLeg_Status": 0})


@settings(max_examples=40, deadline=None)
@given(st.binary(min_size=7, max_size=7), st.integers(0, 3))
def test_receive_side_unpackers_match_cantools(data, mode):
    assert p.unpack_nmt(data[:2]) == tuple(msg("Nmt").decode(data[:2], decode_choices=False).values())
    assert p.unpack_estop(data[:1]) == (msg("EStop").decode(data[:1], decode_choices=False)["Engage"],)
    request = msg("Spine_ConfigRequest").decode(data, decode_choices=False)
    got = p.unpack_config_request(data)
    assert got[:3] + got[4:] == tuple(request[k] for k in ("Command", "Channel", "Parameter", "Sequence"))
    assert got[3] == request["Value"] or (math.isnan(got[3]) and math.isnan(request["Value"]))
    for joints, name in ((2, "LeftLeg_Setpoint0"), (1, "Spine_Setpoint1")):
        frame = bytes([mode | (data[0] & 0xF0)]) + data[1:1 + 2 * joints]
        decoded = msg(name).decode(frame, decode_choices=False)
        assert p.SETPOINT_MODE[joints](frame) == (mode,)
        values = p.SETPOINT_VALUES[joints].get(mode)
        assert (values(frame) if values else ()) == tuple(v for k, v in decoded.items() if k != "Mode")
