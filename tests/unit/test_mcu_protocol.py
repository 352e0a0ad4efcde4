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
    # CiA 301 predefined connection set: NMT 0, SYNC 80h, EMCY 80h + n, SDO 600h/580h + n,
    # heartbeat 700h + n; the E-stop is the robot's own frame right after NMT
    assert left.node_id == 1 and left.estop_id == 1 and left.nmt_id == 0 and left.sync_id == 0x80
    assert left.setpoint_ids == {0x20: (0, 2), 0x21: (1, 2), 0x22: (2, 2)}
    assert left.sdo_request_id == 0x601 and left.sdo_response_id == 0x581
    assert left.emcy_id == 0x81 and left.heartbeat_id == 0x701 and left.heartbeat_ms == 100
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


def test_counters_sdo_emcy_and_heartbeat_match_cantools():
    c = msg("LeftLeg_Counters").decode(p.pack_counters(70000, 3, 2, 300, 3, 0), decode_choices=False)
    assert c == {"MalformedFrames": 65535, "ClampedSetpoints": 3, "RejectedConfig": 2,
                 "WatchdogTrips": 255, "LastConfigResult": 3, "BusOffEvents": 0}
    c = msg("LeftLeg_Counters").decode(p.pack_counters(0, 0, 0, 0, 9, 4), decode_choices=False)
    assert (c["LastConfigResult"], c["BusOffEvents"]) == (9, 4)
    c = msg("LeftLeg_Counters").decode(p.pack_counters(0, 0, 0, 0, 9, 300), decode_choices=False)
    assert (c["LastConfigResult"], c["BusOffEvents"]) == (9, 15)   # saturates
    r = msg("LeftLeg_SdoResponse").decode(p.pack_sdo_upload(1, 1, 2, 0x1017, 0, 100), decode_choices=False)
    assert r == {"SizeIndicated": 1, "Expedited": 1, "EmptyBytes": 2, "Scs": 2, "Index": 0x1017,
                 "SubIndex": 0, "Data": 100}
    assert p.pack_sdo_upload(1, 1, 2, 0x1017, 0, 100) == bytes.fromhex("4b17100064000000")  # CiA 301
    r = msg("LeftLeg_SdoResponse").decode(p.pack_sdo_abort(0x2004, 2, 0x06090030), decode_choices=False)
    assert r == {"SizeIndicated": 0, "Expedited": 0, "EmptyBytes": 0, "Scs": 4, "Index": 0x2004,
                 "SubIndex": 2, "AbortCode": 0x06090030}
    assert p.pack_sdo_download_ack(0x2000, 1) == bytes.fromhex("6000200100000000")
    e = msg("LeftLeg_Emcy").decode(p.pack_emcy(0x2300, 0x03, 0b100, 0b10, 41.0), decode_choices=False)
    assert (e["ErrorCode"], e["ErrorRegister"], e["Fault_Overcurrent"], e["FaultedChannels"],
            e["Temperature"]) == (0x2300, 0x03, 1, 2, 41)
    assert p.pack_heartbeat(0x7F) == b"\x7f"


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
@given(st.binary(min_size=8, max_size=8), st.integers(0, 3), st.sampled_from([1, 2, 4]))
def test_receive_side_unpackers_match_cantools(data, mode, ccs):
    assert p.unpack_nmt(data[:2]) == tuple(msg("Nmt").decode(data[:2], decode_choices=False).values())
    assert p.unpack_estop(data[:1]) == (msg("EStop").decode(data[:1], decode_choices=False)["Engage"],)
    sdo = bytes([(data[0] & 0x1F) | ccs << 5]) + data[1:]
    request = msg("Spine_SdoRequest").decode(sdo, decode_choices=False)
    got = p.unpack_sdo_request(sdo)
    assert got[:6] == tuple(request[k] for k in ("Ccs", "SizeIndicated", "Expedited", "EmptyBytes", "Index", "SubIndex"))
    assert got[6] == request.get("Data", request.get("AbortCode", int.from_bytes(sdo[4:], "little")))
    for joints, name in ((2, "LeftLeg_Setpoint0"), (1, "Spine_Setpoint1")):
        frame = bytes([mode | (data[0] & 0xF0)]) + data[1:1 + 2 * joints]
        decoded = msg(name).decode(frame, decode_choices=False, scaling=False)
        assert p.SETPOINT_MODE[joints](frame) == (mode,)
        values = p.SETPOINT_RAW[joints].get(mode)
        assert (values(frame) if values else ()) == tuple(v for k, v in decoded.items() if k != "Mode")
