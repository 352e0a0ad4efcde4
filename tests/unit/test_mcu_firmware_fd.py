"""The firmware's CAN FD frames: ``<Node>_Setpoints`` (every pair's Setpoint in one frame) acts
exactly as the classic per-pair Setpoint frames, feeds the watchdog, and is dropped whole when
malformed; ``<Node>_JointStates`` goes out only when the traffic profile names it."""
import pytest

import dbc
from mcu_emulator import ChannelTunables, Firmware, FirmwareConfig, Inputs, State

DB = dbc.load()
MS = 1_000_000


def encode(name, **signals):
    m = DB.get_message_by_name(name)
    return m.frame_id, m.encode({s.name: 0 for s in m.signals if s.multiplexer_ids is None} | signals)


def spine(**cfg):
    cfg = FirmwareConfig(node_name="MCU_SPINE", n_channels=3,
                         channel_defaults=(ChannelTunables(position_max_deg=20.0, duty_limit_pct=40.0),) * 3, **cfg)
    fw = Firmware(cfg, DB)
    inputs = Inputs(3)
    fw.control_isr(0, inputs)
    fw.poll_tx(0)
    fw.on_frame(*encode("Nmt", Command="START", NodeId="MCU_SPINE"), 0)
    assert fw.state == State.OPERATIONAL
    return fw, inputs


def run(fw, inputs, frames, ticks=20):
    out = []
    for k in range(1, ticks + 1):
        for can_id, data in frames:
            fw.on_frame(can_id, data, k * MS)
        fw.control_isr(k * MS, inputs)
        for j in range(fw.config.current_loop_divider):
            fw.current_isr(k * MS + j * fw.config.current_period_ns, inputs)
        out.append((fw.duty_pct(), fw.clamped_setpoints, fw.malformed_frames, list(fw.outputs.pwm_counts)))
    return out


@pytest.mark.parametrize("modes", [("POSITION", "DUTY"), ("DUTY", "POSITION"), ("TORQUE", "OFF"), ("OFF", "TORQUE")])
def test_fd_setpoints_act_exactly_as_the_per_pair_frames(modes):
    values = {"SpinePitch": 45.0, "SpineRoll": -3.0, "SpineYaw": 55.0}     # some clamp (20 deg, 40 %)
    field = {"POSITION": "Position", "DUTY": "Duty", "TORQUE": "Torque"}
    classic = []
    for pair, (joints, mode) in enumerate(((("SpinePitch", "SpineRoll"), modes[0]), (("SpineYaw",), modes[1]))):
        signals = {f"{j}_{field[mode]}": values[j] for j in joints} if mode != "OFF" else {}
        classic.append(encode(f"Spine_Setpoint{pair}", Mode=mode, **signals))
    fd_signals = {"Pair0_Mode": modes[0], "Pair1_Mode": modes[1]}
    for joints, mode in ((("SpinePitch", "SpineRoll"), modes[0]), (("SpineYaw",), modes[1])):
        for j in joints:        # the other modes' fields carry junk: only the pair's Mode's field acts
            fd_signals |= {f"{j}_Duty": -7.0, f"{j}_Position": 11.0, f"{j}_Torque": 1.5}
            if mode != "OFF":
                fd_signals[f"{j}_{field[mode]}"] = values[j]
    fd = [encode("Spine_Setpoints", **fd_signals)]
    assert len(fd[0][1]) == 20
    fw_a, in_a = spine()
    fw_b, in_b = spine()
    a, b = run(fw_a, in_a, classic), run(fw_b, in_b, fd)
    assert a == b and a[-1][1] > 0           # clamped as many times, the same drive every tick
    assert fw_a._setpoint.tolist() == fw_b._setpoint.tolist()


def test_fd_setpoints_feed_the_watchdog_and_malformed_ones_are_dropped_whole():
    fw, inputs = spine()
    frame = encode("Spine_Setpoints", Pair0_Mode="POSITION", Pair1_Mode="DUTY", SpineYaw_Duty=10.0)
    fw.on_frame(*frame, 7 * MS + 123)
    assert fw.watchdog_deadline_ns == 7 * MS + 123 + 50 * MS
    can_id, data = frame
    fw.on_frame(can_id, data[:12], 8 * MS)                       # 12 bytes: an FD length, not this one
    fw.on_frame(can_id, bytes([0x52]) + data[1:], 8 * MS)        # Pair1_Mode 5: no such mode
    fw.on_frame(can_id, "not bytes", 8 * MS)
    assert fw.malformed_frames == 3 and fw.watchdog_deadline_ns == 7 * MS + 123 + 50 * MS
    assert fw._pair_mode[:2].tolist() == [2, 1]                 # the bad frames changed nothing
    fw.control_isr(57 * MS + 122, inputs)
    assert fw.state == State.OPERATIONAL
    fw.control_isr(57 * MS + 123, inputs)
    assert fw.state == State.FAULT and fw.watchdog_trips == 1
    fw.on_frame(*frame, 60 * MS)                                 # not OPERATIONAL: ignored
    assert fw.watchdog_deadline_ns == 7 * MS + 123 + 50 * MS


def test_joint_states_fd_only_when_the_profile_names_it():
    inputs = Inputs(3)
    inputs.pot_counts = [2048 + 300, 2048 - 100, 2048 + 7]
    plain = Firmware(FirmwareConfig(node_name="MCU_SPINE", n_channels=3), DB)
    fd = Firmware(FirmwareConfig(node_name="MCU_SPINE", n_channels=3,
                                 tx_cycle_ms={"Spine_JointStates": 5, "Spine_JointState0": None,
                                              "Spine_JointState1": None}), DB)
    frames = {}
    for name, fw in (("plain", plain), ("fd", fd)):
        for k in range(0, 11):
            fw.control_isr(k * MS, inputs)
            frames.setdefault(name, []).extend((k, fid, data) for fid, data in fw.poll_tx(k * MS))
    assert {fid for _, fid, _ in frames["plain"]} == {0x6E3, 0x130, 0x131, 0x6F3, 0x703}
    assert {fid for _, fid, _ in frames["fd"]} == {0x6E3, 0x138, 0x6F3, 0x703}
    assert [k for k, fid, _ in frames["fd"] if fid == 0x138] == [0, 5, 10]
    by_name = lambda name, fid: [DB.get_message_by_frame_id(fid).decode(d) for k, f, d in frames[name] if f == fid and k == 10]  # noqa: E731
    (states,) = by_name("fd", 0x138)
    (pair0,) = by_name("plain", 0x130)
    (pair1,) = by_name("plain", 0x131)
    assert states == pair0 | pair1                                  # the same values, one frame
    assert states["SpinePitch_Position"] != 0 and len(next(d for k, f, d in frames["fd"] if f == 0x138)) == 12
