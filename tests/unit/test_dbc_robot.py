"""robot.dbc: loads strictly, every periodic message has a cycle time, signals carry units and
ranges, the ID plan orders priorities, and the committed file equals the generator's output."""
from pathlib import Path

import pytest

import dbc
from dbc import build_robot_dbc

DB = dbc.load(strict=True)
PERIODIC_KINDS = ("Sync", "Setpoint", "Corners", "Wrench", "JointState", "Status", "Counters", "Heartbeat")
FD_KINDS = ("Setpoints", "JointStates")     # the biped15_fd profile's CAN FD frames


def kind(name: str) -> str:
    tail = name.split("_")[-1]
    return tail.rstrip("0123456789")


def test_loads_strict_with_the_four_nodes():
    assert [n.name for n in DB.nodes] == ["BRAIN", "MCU_LEFT_LEG", "MCU_RIGHT_LEG", "MCU_SPINE"]
    assert {n.name: n.dbc.attributes["NodeId"].value for n in DB.nodes[1:]} == {
        "MCU_LEFT_LEG": 1, "MCU_RIGHT_LEG": 2, "MCU_SPINE": 3}


def test_committed_file_matches_generator():
    assert dbc.DEFAULT_DBC_PATH.read_text() == build_robot_dbc.render()


def test_fifteen_joints_in_setpoints_and_joint_state():
    def joints(kind_name):
        names = set()
        for m in DB.messages:
            if kind(m.name) == kind_name:
                prefix = m.name.split("_")[0]
                names |= {prefix + "." + s.name.split("_")[0] for s in m.signals if s.name != "Mode"}
        return names
    assert len(joints("Setpoint")) == 15
    assert joints("Setpoint") == joints("JointState")


def test_every_periodic_message_has_a_cycle_time_and_events_have_none():
    for m in DB.messages:
        if kind(m.name) in PERIODIC_KINDS:
            assert m.cycle_time and m.cycle_time > 0, m.name
            assert m.send_type == "Cyclic", m.name
        elif kind(m.name) in FD_KINDS:      # not in the default profile: cycle time in biped15_fd's
            assert not m.cycle_time and dbc.profile("biped15_fd")[m.name] == 5, m.name
            assert m.send_type == "Cyclic", m.name
        else:
            assert m.send_type == "Event", m.name
            assert not m.cycle_time, m.name


def test_signals_have_ranges_and_physical_ones_units():
    unitless_ok = ("Mode", "Counter", "Command", "NodeId", "Engage", "State", "HeartbeatCounter",
                   "CanTec", "CanRec", "FaultedChannels", "Channel", "Parameter", "Value",
                   "Sequence", "Result", "MalformedFrames", "ClampedSetpoints", "RejectedConfig",
                   "WatchdogTrips", "LastConfigResult", "BusOffEvents", "NmtState", "ErrorCode",
                   "ErrorRegister", "SizeIndicated", "Expedited", "EmptyBytes", "Ccs", "Scs", "Index",
                   "SubIndex", "Data", "AbortCode")
    for m in DB.messages:
        for s in m.signals:
            assert s.minimum is not None and s.maximum is not None and s.minimum < s.maximum, (m.name, s.name)
            if s.name.startswith(("Fault_", "Warn_", "Event_")) or s.name in unitless_ok or s.name.endswith("_Mode"):
                continue
            assert s.unit, (m.name, s.name)


def test_states_and_faults_have_value_tables():
    status = DB.get_message_by_name("LeftLeg_Status")
    assert status.get_signal_by_name("State").choices[3] == "FAULT"
    fault_bits = [s for s in status.signals if s.name.startswith(("Fault_", "Warn_", "Event_"))]
    assert len(fault_bits) == 16 and all(s.length == 1 and s.choices[1] == "ACTIVE" for s in fault_bits)
    assert DB.get_message_by_name("Nmt").get_signal_by_name("Command").choices[129] == "RESET_NODE"
    assert DB.get_message_by_name("LeftLeg_Setpoint0").get_signal_by_name("Mode").choices[3] == "TORQUE"


def test_priority_order_of_the_id_plan():
    def ids(k):
        return [m.frame_id for m in DB.messages if kind(m.name) == k or m.name == k]
    order = [ids("Nmt"), ids("EStop"), ids("Setpoint") + ids("Setpoints"), ids("Corners") + ids("Wrench"), ids("Sync"),
             ids("Emcy"), ids("JointState") + ids("JointStates"), ids("SdoResponse"), ids("SdoRequest"), ids("Status"),
             ids("Counters"), ids("Heartbeat")]
    for lower, higher in zip(order, order[1:]):
        assert max(lower) < min(higher)
    assert all(not m.is_extended_frame for m in DB.messages)


def test_the_canopen_services_sit_at_their_cia_301_ids():
    """CiA 301 predefined connection set: function code << 7 | node id."""
    nodes = {n.name: n.dbc.attributes["NodeId"].value for n in DB.nodes[1:]}
    by_name = {m.name: m for m in DB.messages}
    assert by_name["Nmt"].frame_id == 0x000 and by_name["Sync"].frame_id == 0x080
    for prefix, node in (("LeftLeg", "MCU_LEFT_LEG"), ("RightLeg", "MCU_RIGHT_LEG"), ("Spine", "MCU_SPINE")):
        n = nodes[node]
        assert [by_name[f"{prefix}_{k}"].frame_id for k in ("Emcy", "SdoResponse", "SdoRequest", "Heartbeat")] \
            == [0x080 + n, 0x580 + n, 0x600 + n, 0x700 + n]
    # every other frame lies in a range CiA 301 assigns to no service (0x001-0x07F but SYNC/EMCY,
    # 0x101-0x17F, 0x6E0-0x6FF): a CANopen tool sees none of them as a PDO or service of a node
    services = {"Nmt", "Sync"} | {m for m in by_name if m.endswith(("_Emcy", "_SdoResponse", "_SdoRequest", "_Heartbeat"))}
    for name, m in by_name.items():
        if name not in services:
            fid = m.frame_id
            assert 0x001 <= fid <= 0x07F or 0x101 <= fid <= 0x17F or 0x6E0 <= fid <= 0x6FF, name


def test_setpoint_round_trips_with_mode_multiplexing():
    m = DB.get_message_by_name("LeftLeg_Setpoint0")
    data = m.encode({"Mode": "TORQUE", "AnklePitch_Torque": 1.5, "AnkleRoll_Torque": -0.25})
    assert m.decode(data) == {"Mode": "TORQUE", "AnklePitch_Torque": 1.5, "AnkleRoll_Torque": -0.25}
    data = m.encode({"Mode": "POSITION", "AnklePitch_Position": 10.0, "AnkleRoll_Position": -3.0})
    assert m.decode(data)["AnklePitch_Position"] == pytest.approx(10.0)


def test_an_expedited_sdo_download_is_cia_301s_layout():
    m = DB.get_message_by_name("Spine_SdoRequest")
    data = m.encode({"Ccs": "DOWNLOAD", "SizeIndicated": 1, "Expedited": 1, "EmptyBytes": 0,
                     "Index": "POSITION_KP", "SubIndex": 3, "Data": 0x3E000000})   # 0.125 as REAL32
    assert data == bytes.fromhex("230020030000003e")      # 23h, index LSB first, sub, data
    assert m.decode(data)["Index"] == "POSITION_KP"


def test_bad_dbc_gives_one_line_error_with_file_and_line(tmp_path: Path):
    text = dbc.DEFAULT_DBC_PATH.read_text().splitlines()
    bad_line = next(i for i, line in enumerate(text) if line.startswith(" SG_ Counter"))
    text[bad_line] = " SG_ Counter : 0|8@1+ (1,0) [0|255 BRAIN"
    path = tmp_path / "broken.dbc"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError) as info:
        dbc.load(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: line {bad_line + 1}:")


def test_missing_dbc_names_the_file(tmp_path: Path):
    with pytest.raises(ValueError, match="nope.dbc: no such DBC file"):
        dbc.load(tmp_path / "nope.dbc")


def test_strict_semantic_error_names_the_file(tmp_path: Path):
    path = tmp_path / "overlap.dbc"
    path.write_text('VERSION ""\n\nNS_ :\n\nBS_:\n\nBU_: A\n\nBO_ 1 M: 1 A\n'
                    ' SG_ X : 0|8@1+ (1,0) [0|255] "" A\n SG_ Y : 4|8@1+ (1,0) [0|255] "" A\n')
    with pytest.raises(ValueError) as info:
        dbc.load(path, strict=True)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)
    assert dbc.load(path, strict=False).get_message_by_name("M").length == 1


def test_a_profile_dbc_carries_that_profile_as_gen_msg_cycle_time(tmp_path: Path):
    out = tmp_path / "posture_leg.dbc"
    assert build_robot_dbc.main(["--profile", "posture_leg", str(out)]) == 0
    leg = dbc.load(out)
    sent = {m.name: m.cycle_time for m in leg.messages if m.cycle_time}
    assert sent == dbc.profile("posture_leg") == dbc.profile("posture_leg", leg)
    assert [m.name for m in leg.messages] == [m.name for m in DB.messages]
    with pytest.raises(SystemExit):
        build_robot_dbc.main(["--profile", "hexapod", str(out)])


def test_fd_frames_are_cantools_fd_with_brs_and_carry_every_pair():
    fd = {m.name: m for m in DB.messages if m.is_fd}
    assert sorted(fd) == sorted(f"{n}_{k}" for n in ("LeftLeg", "RightLeg", "Spine") for k in FD_KINDS)
    assert {n: m.length for n, m in fd.items()} == {
        "LeftLeg_Setpoints": 48, "RightLeg_Setpoints": 48, "Spine_Setpoints": 20,
        "LeftLeg_JointStates": 24, "RightLeg_JointStates": 24, "Spine_JointStates": 12}
    assert all(m.dbc.attributes["CANFD_BRS"].value == 1 for m in fd.values())
    assert not any(m.is_fd for m in DB.messages if m.name not in fd)
    for prefix in ("LeftLeg", "RightLeg", "Spine"):     # the same joints as the per-pair frames
        for k, classic in (("Setpoints", "Setpoint"), ("JointStates", "JointState")):
            pairs = [m for m in DB.messages if m.name.startswith(f"{prefix}_{classic}") and kind(m.name) == classic]
            want = {s.name for m in pairs for s in m.signals if s.name != "Mode"}
            have = {s.name for s in fd[f"{prefix}_{k}"].signals if not s.name.endswith("_Mode")}
            assert have == want, (prefix, k)
    m = fd["LeftLeg_Setpoints"]
    data = m.encode({s.name: 0 for s in m.signals} | {"Pair1_Mode": "POSITION", "HipRoll_Position": -12.5})
    assert m.decode(data)["Pair1_Mode"] == "POSITION" and m.decode(data)["HipRoll_Position"] == -12.5


def test_the_codec_reads_fd_and_brs_from_the_dbc(tmp_path: Path):
    from dbc.codec import Codec
    codec = Codec.of(DB)
    assert (codec["Spine_JointStates"].is_fd, codec["Spine_JointStates"].bitrate_switch) == (True, True)
    assert (codec["Spine_Status"].is_fd, codec["Spine_Status"].bitrate_switch) == (False, False)
    text = dbc.DEFAULT_DBC_PATH.read_text().replace(
        f'BA_ "CANFD_BRS" BO_ {0x138} 1;', f'BA_ "CANFD_BRS" BO_ {0x138} 0;')
    path = tmp_path / "no_brs.dbc"
    path.write_text(text)
    other = Codec.of(dbc.load(path))
    assert other["Spine_JointStates"].bitrate_switch is False and other["LeftLeg_JointStates"].bitrate_switch


@pytest.mark.parametrize("node", build_robot_dbc.NODES, ids=lambda n: n.dbc_name)
def test_committed_eds_files_match_the_generator_and_load_in_canopen(node):
    canopen = pytest.importorskip("canopen")
    from hil import canopen_eds
    path = canopen_eds.EDS_DIR / f"{node.dbc_name}.eds"
    assert path.read_text() == canopen_eds.render_eds(node)
    od = canopen.import_od(str(path), node.node_id)
    from dbc import objects
    channels = sum(len(pair) for pair in node.pairs)
    kp = od["POSITION_KP"]
    assert kp.index == 0x2000 and len(kp) == channels + 1 and kp[1].data_type == canopen.objectdictionary.REAL32
    import configparser
    eds = configparser.ConfigParser()
    eds.read_string(path.read_text())             # canopen reads integer limits only: the text says
    assert (float(eds["2000sub1"]["LowLimit"]), float(eds["2000sub1"]["HighLimit"])) == (
        objects.PARAMETER_BY_NAME["POSITION_KP"].minimum, objects.PARAMETER_BY_NAME["POSITION_KP"].maximum)
    assert od["WATCHDOG_MS"].index == 0x2020 and od["CLEAR_FAULT"].access_type == "wo"
    assert od[0x1014].default == 0x80 + node.node_id and od[0x1017].default == 100
    # every object the DBC's SDO Index table names is in the EDS, under the same index
    names = DB.get_message_by_name("LeftLeg_SdoRequest").get_signal_by_name("Index").choices
    assert {int(k): str(v) for k, v in names.items()} == {i: od[i].name for i in od}
