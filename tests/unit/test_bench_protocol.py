"""Joints, frames and bus flags of ``hil.benchlib`` (no bus, no robot)."""
import argparse

import pytest

import dbc
from hil.benchlib import protocol
from hil.benchlib.busopen import open_bench_bus, parse_bus_kwargs


@pytest.fixture(scope="module")
def db():
    return dbc.load()


def test_joints_are_the_fifteen_dbc_joints_with_their_frames(db):
    table = protocol.joints(db)
    assert len(table) == 15
    j = table["LeftLeg_AnkleRoll"]
    assert (j.prefix, j.signal, j.pair, j.slot, j.node, j.node_id) == ("LeftLeg", "AnkleRoll", 0, 1, "MCU_LEFT_LEG", 1)
    assert (j.setpoint_message, j.joint_state_message, j.pair_signals) == (
        "LeftLeg_Setpoint0", "LeftLeg_JointState0", ("AnklePitch", "AnkleRoll"))
    yaw = table["Spine_SpineYaw"]
    assert (yaw.node, yaw.node_id, yaw.pair_signals, yaw.channels) == ("MCU_SPINE", 3, ("SpineYaw",), (2,))
    assert table["RightLeg_Knee"].channels == (4, 5)


def test_find_joint_is_case_insensitive_and_lists_valid_names(db):
    assert protocol.find_joint(db, "leftleg_anklepitch").name == "LeftLeg_AnklePitch"
    with pytest.raises(ValueError) as exc:
        protocol.find_joint(db, "LeftLeg_Ankle")
    text = str(exc.value)
    assert "\n" not in text and "LeftLeg_AnklePitch" in text and "Spine_SpineYaw" in text


def test_setpoint_frame_bytes(db):
    j = protocol.find_joint(db, "LeftLeg_AnklePitch")
    fid, data = protocol.setpoint_frame(db, j, protocol.MODE_POSITION, {"AnklePitch": 1.5, "AnkleRoll": -2.0})
    # Mode 2 in the low nibble, then int16 LE in 0.01 deg: 150 = 0x0096, -200 = 0xFF38.
    assert (fid, data) == (0x020, bytes([0x02, 0x96, 0x00, 0x38, 0xFF]))
    assert protocol.setpoint_frame(db, j, protocol.MODE_OFF) == (0x020, bytes(5))
    fid, data = protocol.setpoint_frame(db, protocol.find_joint(db, "Spine_SpineYaw"), protocol.MODE_POSITION,
                                        {"SpineYaw": -0.01})
    assert (fid, data) == (0x031, bytes([0x02, 0xFF, 0xFF]))


def test_nmt_sync_and_config_frames(db):
    assert protocol.nmt_frame(db, protocol.NMT_START, 1) == (0x000, bytes([1, 1]))     # CiA 301 NMT
    sync = protocol.SyncCounter(db)
    frames = [sync.next_frame() for _ in range(241)]
    assert frames[:2] == [(0x080, b"\x01"), (0x080, b"\x02")] and frames[239:] == [(0x080, b"\xf0"), (0x080, b"\x01")]
    fid, data = protocol.parameter_write_frame(db, "LeftLeg", "POSITION_KD", 1, 0.5)
    # CiA 301 expedited download of 4 bytes (23h), object 2002h, subindex channel + 1, REAL32 0.5
    assert (fid, data) == (0x601, bytes.fromhex("23022002" "0000003f"))
    assert protocol.clear_fault_frame(db, "Spine") == (0x603, bytes.fromhex("2f002100" "01000000"))
    assert protocol.sdo_upload_frame(db, "LeftLeg", 0x1017, 0) == (0x601, bytes.fromhex("40171000" "00000000"))
    assert protocol.decode_sdo_response(db, "LeftLeg", bytes.fromhex("80042002" "30000906")) == {
        "kind": "ABORT", "index": 0x2004, "subindex": 2, "abort_code": 0x06090030, "abort": "VALUE_OUT_OF_RANGE"}


def test_decode_joint_state_and_status(db):
    j = protocol.find_joint(db, "LeftLeg_AnklePitch")
    msg = db.get_message_by_name("LeftLeg_JointState0")
    data = msg.encode({"AnklePitch_Position": 10.25, "AnklePitch_Velocity": -3.5, "AnklePitch_Current": 1.2,
                       "AnkleRoll_Position": -0.5, "AnkleRoll_Velocity": 0, "AnkleRoll_Current": 0})
    state = protocol.decode_joint_state(db, j, data)
    assert state["AnklePitch"]["position_deg"] == pytest.approx(10.25)
    assert state["AnkleRoll"]["position_deg"] == pytest.approx(-0.5)
    status = db.get_message_by_name("LeftLeg_Status")
    values = {s.name: 0 for s in status.signals}
    values.update(State=3, Fault_Watchdog=1, Warn_SoftLimit=1, Temperature=-5, CanTec=130, CanRec=2)
    raw = status.decode(status.encode(values), decode_choices=False)
    s = protocol.summarize_status(raw)
    assert (s["state"], s["faults"], s["warnings"], s["events"]) == ("FAULT", ["Watchdog"], ["SoftLimit"], [])
    assert (s["temperature_c"], s["can_tec"], s["can_rec"]) == (-5.0, 130, 2)
    src = protocol.StatusMessages.from_db(db).by_id
    assert src[0x6E1] == ("MCU_LEFT_LEG", "Status") and src[0x6F3] == ("MCU_SPINE", "Counters")


def test_decode_signals_unknown_and_malformed(db):
    assert protocol.decode_signals(db, 0x7FF, b"\x00") == (None, None)
    assert protocol.decode_signals(db, 0x6E1, b"\x00") == ("LeftLeg_Status", None)
    name, sigs = protocol.decode_signals(db, 0x000, bytes([1, 0]))
    assert (name, sigs) == ("Nmt", {"Command": "START", "NodeId": "ALL"})


def test_parse_bus_kwargs_casts_like_python_can():
    assert parse_bus_kwargs(["host=127.0.0.1", "port=29536", "tcp_tune=True", "x=0.5", "tcp-tune2=no"]) == {
        "host": "127.0.0.1", "port": 29536, "tcp_tune": True, "x": 0.5, "tcp_tune2": "no"}
    for bad in ("host", "=1", "9x=1"):
        with pytest.raises(ValueError, match="--bus-kwargs"):
            parse_bus_kwargs([bad])


def _ns(**kw):
    base = dict(interface=None, channel=None, bitrate=None, bus_kwargs=[], robot=None, seed=0)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.mark.parametrize("kw, match", [
    (dict(interface="nope"), "unknown python-can interface 'nope'"),
    (dict(interface="virtual", robot="posture_leg"), "--robot: only for the in-process bus"),
    (dict(interface="virtual", bus_kwargs=["channel=x"]), "give channel with its own flag"),
    (dict(bitrate=-1), "must be positive"),
    (dict(interface="hilsim", channel="x", robot="no_such_robot"), "--robot no_such_robot"),
])
def test_open_bench_bus_bad_input_is_one_line(kw, match):
    with pytest.raises(ValueError, match=match) as exc:
        open_bench_bus(_ns(**kw))
    assert "\n" not in str(exc.value)


def test_open_bench_bus_opens_any_python_can_interface():
    opened = open_bench_bus(_ns(interface="virtual", channel="bench_unit", bus_kwargs=["receive_own_messages=True"]))
    try:
        assert not opened.in_process and opened.robot is None
        assert not hasattr(opened.bus, "sim_time_s")
    finally:
        opened.close()
