"""Firmware behaviour: boot, NMT, modes, watchdog deadlines, faults, configuration and EEPROM."""
import math

import pytest

import dbc
from mcu_emulator import (
    PWM_MAX_COUNTS, ChannelTunables, DifferentialPair, Firmware, FirmwareConfig, FootSensorConfig,
    Inputs, State, TorquePerAmp,
)
from dbc import objects
from dbc.codec import robot
from mcu_emulator import firmware as fwm

DB = dbc.load()
MS = 1_000_000


def enc(name, **signals):
    m = DB.get_message_by_name(name)
    return m.frame_id, m.encode(signals)


def dec(frames, name):
    m = DB.get_message_by_name(name)
    return [m.decode(data, decode_choices=False) for fid, data in frames if fid == m.frame_id]


class Rig:
    """One firmware, its ADC inputs and a simulated time in ms."""

    def __init__(self, eeprom_path=None, **cfg):
        cfg.setdefault("foot", FootSensorConfig())
        self.config = FirmwareConfig(**cfg)
        self.fw = Firmware(self.config, DB, eeprom_path)
        self.inputs = Inputs(self.config.n_channels)
        self.t = 0
        self.frames = []

    def send(self, name, **signals):
        self.fw.on_frame(*enc(name, **signals), self.t)

    def tick(self, n=1, feed=True):
        for _ in range(n):
            self.t += MS
            if feed:
                self.fw.on_frame(*enc("Sync", Counter=1), self.t)
            out = self.fw.control_isr(self.t, self.inputs)
            for j in range(self.config.current_loop_divider):
                self.fw.current_isr(self.t + j * self.config.current_period_ns, self.inputs)
            self.frames += self.fw.poll_tx(self.t)
        return out

    def boot_and_start(self):
        self.fw.control_isr(self.t, self.inputs)
        self.frames += self.fw.poll_tx(self.t)
        self.send("Nmt", Command="START", NodeId=0)
        assert self.fw.state == State.OPERATIONAL

    def sdo(self, ccs, index, subindex, data=None, size=4):
        """One SDO request to the firmware and its (decoded, raw) answer."""
        head = dict(Ccs=ccs, Index=index, SubIndex=subindex, SizeIndicated=0, Expedited=0, EmptyBytes=0)
        if data is not None:
            head.update(SizeIndicated=1, Expedited=1, EmptyBytes=4 - size, Data=data)
        self.send("LeftLeg_SdoRequest", **head)
        (resp,) = dec(self.fw.poll_tx(self.t), "LeftLeg_SdoResponse")
        return resp

    def clear_fault(self, prefix="LeftLeg"):
        """The SDO write CLEAR_FAULT (2100h = 1) to the node of ``prefix``."""
        self.send(f"{prefix}_SdoRequest", Ccs=1, Index=objects.CLEAR_FAULT, SubIndex=0, SizeIndicated=1,
                  Expedited=1, EmptyBytes=3, Data=objects.CLEAR_FAULT_VALUE)
        self.frames += self.fw.poll_tx(self.t)

    def request(self, command, parameter=0, value=0.0, channel=0):
        """The configuration operations by SDO: READ/WRITE a parameter (a dbc.objects name or its
        number k of object 2000h + k), SAVE (1010h), RESTORE_DEFAULTS (1011h), or another client
        command specifier. -> {"Result": 0 or the firmware's reason of the abort, "Abort": the
        abort code or None, "Value": the parameter's value in effect afterwards (read back)}."""
        described = (objects.PARAMETER_BY_NAME.get(parameter) if isinstance(parameter, str)
                     else objects.PARAMETER_BY_INDEX.get(objects.PARAMETER_BASE_INDEX + parameter))
        index = described.index if described else objects.PARAMETER_BASE_INDEX + parameter
        subindex = channel + 1 if described is None or described.per_channel else 0
        if command in ("SAVE", "RESTORE_DEFAULTS"):
            save = command == "SAVE"
            resp = self.sdo(1, objects.STORE_PARAMETERS if save else objects.RESTORE_DEFAULTS, 1,
                            objects.SIGNATURE_SAVE if save else objects.SIGNATURE_LOAD)
        elif command == "READ":
            resp = self.sdo(2, index, subindex)
        elif command == "WRITE":
            resp = self.sdo(1, index, subindex, objects.real32_bits(value))
        else:                       # another client command specifier, e.g. 6: block download
            request = robot()["LeftLeg_SdoRequest"]
            self.fw.on_frame(request.frame_id, request.packer(("Index", "SubIndex"), raw=("Index", "SubIndex"),
                                                              mux=command)(index, subindex), self.t)
            (resp,) = dec(self.fw.poll_tx(self.t), "LeftLeg_SdoResponse")
        aborted = resp["Scs"] == 4
        out = {"Result": self.fw.last_config_result if aborted else 0,
               "Abort": resp["AbortCode"] if aborted else None, "Value": None}
        if described is not None and command in ("READ", "WRITE") and (channel < self.fw.n or not described.per_channel):
            back = resp if command == "READ" else self.sdo(2, index, subindex)
            if back["Scs"] == 2:
                out["Value"] = objects.real32_value(back["Data"])
        return out


def test_boot_sends_bootup_status_then_periodic_frames_at_dbc_cycle_times():
    rig = Rig()
    assert rig.fw.state == State.BOOT and rig.fw.poll_tx(0) == []
    assert rig.fw.outputs.brake == [True, True] and rig.fw.outputs.pwm_counts == [PWM_MAX_COUNTS] * 2
    rig.fw.control_isr(0, rig.inputs)
    first = rig.fw.poll_tx(0)
    assert rig.fw.state == State.PRE_OPERATIONAL
    assert dec(first, "LeftLeg_Status")[0]["State"] == 1
    assert first[0] == (0x701, b"\x00")       # CiA 301 boot-up: the heartbeat with state 0, first
    ids = {fid for fid, _ in first}
    # a 2-channel build sends only its own pair and its foot
    assert ids == {0x701, 0x6E1, 0x41, 0x49, 0x110, 0x6F1}
    for k in range(1, 101):
        rig.fw.control_isr(k * MS, rig.inputs)
        rig.frames += [(k, fid) for fid, _ in rig.fw.poll_tx(k * MS)]
    times = lambda fid: [k for k, f in rig.frames if f == fid]  # noqa: E731
    assert times(0x110) == list(range(5, 101, 5))
    assert times(0x49) == list(range(10, 101, 10))
    assert times(0x6E1) == [100]
    assert times(0x701) == [100]                   # heartbeat at 1017h = the profile's 100 ms
    assert dec([(0x701, d) for k, (f, d) in enumerate(rig.fw.poll_tx(200 * MS)) if f == 0x701],
               "LeftLeg_Heartbeat") == [{"NmtState": 0x7F}]     # PRE_OPERATIONAL


def test_tx_cycle_override_from_config():
    rig = Rig(tx_cycle_ms={"LeftLeg_JointState0": 1, "LeftFoot_Corners": 1})
    rig.fw.control_isr(0, rig.inputs)
    rig.fw.poll_tx(0)
    counts = {}
    for k in range(1, 11):
        rig.fw.control_isr(k * MS, rig.inputs)
        for fid, _ in rig.fw.poll_tx(k * MS):
            counts[fid] = counts.get(fid, 0) + 1
    assert counts[0x110] == 10 and counts[0x41] == 10 and counts[0x49] == 1


def test_watchdog_trips_at_exact_deadline_and_brakes():
    rig = Rig(watchdog_ms=20.0)
    rig.boot_and_start()        # START at t = 0 arms the watchdog
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=30, AnkleRoll_Duty=30)
    rig.t = 5 * MS
    rig.send("Sync", Counter=1)  # last feed at 5 ms
    assert rig.fw.watchdog_deadline_ns == 25 * MS
    rig.fw.control_isr(25 * MS - 1, rig.inputs)  # 1 ns before the deadline: still fine
    assert rig.fw.state == State.OPERATIONAL
    assert rig.fw.outputs.pwm_counts == [round(30 * 10.23)] * 2 and rig.fw.outputs.brake == [False, False]
    rig.fw.control_isr(25 * MS, rig.inputs)      # at the deadline: tripped
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_WATCHDOG
    assert rig.fw.outputs.brake == [True, True] and rig.fw.outputs.pwm_counts == [PWM_MAX_COUNTS] * 2
    status = dec(rig.fw.poll_tx(25 * MS), "LeftLeg_Status")[-1]
    assert status["State"] == 3 and status["Fault_Watchdog"] == 1
    assert rig.fw.watchdog_trips == 1


def test_setpoints_feed_the_watchdog_too():
    rig = Rig(watchdog_ms=10.0)
    rig.boot_and_start()
    for k in range(1, 50):
        rig.t = k * MS
        rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=0, AnkleRoll_Position=0)
        rig.tick(feed=False)
    assert rig.fw.state == State.OPERATIONAL


def test_fault_needs_explicit_clear_and_start_does_not_leave_it():
    rig = Rig()
    rig.boot_and_start()
    rig.send("EStop", Engage="STOP")
    assert rig.fw.state == State.FAULT and rig.fw.faults & fwm.FAULT_ESTOP
    rig.send("Nmt", Command="START", NodeId=1)
    rig.tick(5)
    assert rig.fw.state == State.FAULT
    rig.clear_fault("RightLeg")                           # another node: ignored
    assert rig.fw.state == State.FAULT
    rig.clear_fault()
    assert rig.fw.state == State.PRE_OPERATIONAL and rig.fw.faults == 0
    rig.send("Nmt", Command="START", NodeId=1)
    assert rig.fw.state == State.OPERATIONAL


def test_estop_during_boot_faults_when_boot_completes():
    rig = Rig()
    rig.send("EStop", Engage="STOP")
    rig.fw.control_isr(0, rig.inputs)
    assert rig.fw.state == State.FAULT


def test_reset_node_reboots_and_clears_counters():
    rig = Rig()
    rig.boot_and_start()
    rig.fw.on_frame(0x80, b"\x00\x00", rig.t)   # malformed SYNC
    assert rig.fw.malformed_frames == 1
    rig.send("Nmt", Command="RESET_NODE", NodeId=0)
    assert rig.fw.state == State.BOOT and rig.fw.malformed_frames == 0
    rig.tick()
    assert rig.fw.state == State.PRE_OPERATIONAL


def test_position_loop_drives_toward_target_and_respects_duty_limit():
    rig = Rig(channel_defaults=(ChannelTunables(duty_limit_pct=50.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=10, AnkleRoll_Position=-10)
    out = rig.tick()
    assert out.direction == [True, False] and out.brake == [False, False]
    assert out.pwm_counts == [round(50 * 10.23)] * 2     # 10 deg error x 6 %/deg, clamped at 50 %
    # at the target the proportional term vanishes
    dpc = ChannelTunables().pot_deg_per_count
    rig.inputs.pot_counts = [2048 + round(10 / dpc), 2048 - round(10 / dpc)]
    rig.tick(40)   # let the velocity estimate forget the 10 deg jump (derivative on measurement)
    assert max(rig.fw.outputs.pwm_counts) < 60


def test_out_of_range_setpoints_are_clamped_counted_and_flagged():
    rig = Rig(channel_defaults=(ChannelTunables(position_max_deg=20.0, duty_limit_pct=40.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=45, AnkleRoll_Position=5)
    assert rig.fw.clamped_setpoints == 1 and rig.fw._setpoint[0] == 20.0
    raw = bytes([1]) + (10000).to_bytes(2, "little", signed=True) + (-10000).to_bytes(2, "little", signed=True)
    rig.fw.on_frame(0x20, raw, rig.t)          # DUTY +-100 % > 40 % limit
    assert rig.fw.clamped_setpoints == 3
    out = rig.tick()
    assert out.pwm_counts == [round(40 * 10.23)] * 2
    assert rig.fw.status_flags() & fwm.EVENT_CLAMPED
    (c,) = dec([f for f in rig.fw.poll_tx(rig.t + 500 * MS) if f[0] == DB.get_message_by_name("LeftLeg_Counters").frame_id], "LeftLeg_Counters")
    assert c["ClampedSetpoints"] == 3


def test_malformed_frames_counted_unknown_ids_ignored():
    rig = Rig()
    rig.boot_and_start()
    rig.fw.on_frame(0x20, b"\x02\x00", rig.t)            # wrong length
    rig.fw.on_frame(0x20, b"\x07\x00\x00\x00\x00", rig.t)  # mode 7 does not exist
    rig.fw.on_frame(0x000, b"\x55\x00", rig.t)           # unknown NMT command
    rig.fw.on_frame(0x601, b"\x00" * 7, rig.t)           # SDO request of 7 bytes
    rig.fw.on_frame(0x20, "not bytes", rig.t)
    rig.fw.on_frame(0x7FF, b"\x00" * 8, rig.t)           # unknown id
    rig.fw.on_frame(0x28, b"\x01" * 5, rig.t)            # right leg's setpoint: not ours
    rig.fw.on_frame(None, b"", rig.t)
    assert rig.fw.malformed_frames == 5
    assert rig.fw.status_flags() & fwm.EVENT_MALFORMED
    assert rig.fw.state == State.OPERATIONAL


def test_differential_pair_maps_joint_targets_to_both_actuators():
    rig = Rig(differential_pairs=(DifferentialPair(0, 1, roll_ratio=0.5),),
              channel_defaults=(ChannelTunables(position_ki=0.0, position_kd=0.0, position_kp=1.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=4, AnkleRoll_Position=2)
    rig.tick()
    # q1 = 4 + 0.5*2 = 5, q2 = 4 - 0.5*2 = 3 (deg), kp = 1 %/deg
    assert rig.fw.duty_pct() == pytest.approx([5.0, 3.0])
    rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=0, AnkleRoll_Position=4)
    rig.tick()
    assert rig.fw.duty_pct() == pytest.approx([2.0, -2.0])


def test_torque_mode_current_loop_tracks_current_through_the_table():
    kt = TorquePerAmp(q_deg=(-90.0, 90.0), nm_per_a=(2.0, 2.0))
    rig = Rig(n_channels=2, torque_per_amp=(kt, kt))
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="TORQUE", AnklePitch_Torque=3.0, AnkleRoll_Torque=-1.0)
    # a resistive load: I = V/R with V = duty * 24 V, R = 4 Ohm, sensed only as a magnitude
    apc = rig.config.amps_per_current_count
    for _ in range(50):
        rig.t += MS
        rig.send("Sync", Counter=1)
        rig.fw.control_isr(rig.t, rig.inputs)
        for j in range(10):
            amps = [abs(d) / 100 * 24 / 4.0 for d in rig.fw.duty_pct()]
            rig.inputs.current_counts = [min(4095, round(a / apc)) for a in amps]
            rig.fw.current_isr(rig.t + j * 100_000, rig.inputs)
    assert rig.fw.motor_currents_a() == pytest.approx([1.5, -0.5], abs=0.01)
    assert rig.fw.outputs.direction == [True, False]


def test_torque_per_amp_table_interpolates_and_clamps():
    kt = TorquePerAmp(q_deg=(0.0, 10.0, 20.0), nm_per_a=(1.0, 3.0, 2.0))
    assert [kt.at(q) for q in (-5, 0, 5, 10, 15, 25)] == [1.0, 1.0, 2.0, 3.0, 2.5, 2.0]
    with pytest.raises(ValueError, match="increasing"):
        TorquePerAmp(q_deg=(1.0, 0.0), nm_per_a=(1.0, 1.0))


def test_thermal_flag_derates_then_faults():
    rig = Rig(thermal_fault_ms=50, channel_defaults=(ChannelTunables(duty_limit_pct=80.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=80, AnkleRoll_Duty=80)
    rig.tick()
    assert rig.fw.outputs.pwm_counts[0] == round(80 * 10.23)
    rig.inputs.thermal_flag[0] = True
    rig.tick()
    assert rig.fw.outputs.pwm_counts == [round(40 * 10.23), round(80 * 10.23)]
    assert rig.fw.status_flags() & fwm.WARN_DERATING and rig.fw.status_flags() & fwm.WARN_THERMAL_FLAG
    rig.tick(48)
    assert rig.fw.state == State.OPERATIONAL
    rig.tick()     # 50th ms with the flag
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_THERMAL
    assert rig.fw.faulted_channels == 0b01


def test_overcurrent_derates_cycle_by_cycle_then_faults():
    rig = Rig(overcurrent_fault_ms=5, channel_defaults=(ChannelTunables(current_limit_a=3.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=60, AnkleRoll_Duty=20)
    rig.tick()
    rig.inputs.current_counts = [round(3.5 / rig.config.amps_per_current_count), 0]
    rig.tick()
    assert rig.fw.outputs.pwm_counts == [round(30 * 10.23), round(20 * 10.23)]   # halved at once
    rig.tick(4)    # the control ISR counts the periods in which the current ISR saw overcurrent
    assert rig.fw.state == State.OPERATIONAL
    rig.tick()     # the 5th such period
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_OVERCURRENT
    rig.inputs.current_counts = [0, 0]
    rig.clear_fault()
    rig.send("Nmt", Command="START", NodeId=0)
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=60, AnkleRoll_Duty=20)
    rig.tick(3)
    assert rig.fw.state == State.OPERATIONAL and rig.fw.outputs.pwm_counts[0] == round(60 * 10.23)


def test_pot_at_rail_faults_in_pre_operational_too():
    rig = Rig(pot_rail_ms=3)
    rig.fw.control_isr(0, rig.inputs)
    rig.inputs.pot_counts[1] = 4095
    rig.tick(2)
    assert rig.fw.state == State.PRE_OPERATIONAL
    rig.tick()
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_POT_RAIL
    assert rig.fw.faulted_channels == 0b10


def test_stuck_pot_while_driving_hard_faults():
    rig = Rig(pot_stuck_ms=100)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=90, AnkleRoll_Duty=10)
    rig.tick(100)
    assert rig.fw.state == State.OPERATIONAL
    rig.tick()
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_POT_STUCK and rig.fw.faulted_channels == 1


def test_soft_limit_blocks_outward_duty():
    rig = Rig(channel_defaults=(ChannelTunables(position_max_deg=5.0),) * 2)
    rig.boot_and_start()
    dpc = ChannelTunables().pot_deg_per_count
    rig.inputs.pot_counts = [2048 + round(6 / dpc), 2048]
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=30, AnkleRoll_Duty=30)
    rig.tick()
    assert rig.fw.duty_pct() == [0.0, 30.0] and rig.fw.status_flags() & fwm.WARN_SOFT_LIMIT
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=-30, AnkleRoll_Duty=30)
    rig.tick()
    assert rig.fw.duty_pct() == [-30.0, 30.0]


def test_config_write_read_save_and_restart_keeps_it(tmp_path):
    path = tmp_path / "left.eeprom"
    rig = Rig(eeprom_path=path)
    rig.fw.control_isr(0, rig.inputs)
    assert rig.request("WRITE", "POSITION_KP", 12.5, channel=1)["Result"] == 0
    assert rig.request("WRITE", "WATCHDOG_MS", 75.0)["Result"] == 0
    assert rig.request("READ", "POSITION_KP", channel=1)["Value"] == 12.5
    assert rig.request("SAVE")["Result"] == 0 and path.exists()
    restarted = Rig(eeprom_path=path)
    assert restarted.fw.tunables(1)["position_kp"] == 12.5 and restarted.fw.watchdog_ms == 75.0
    assert restarted.fw.tunables(0)["position_kp"] == pytest.approx(ChannelTunables().position_kp)
    restarted.fw.control_isr(0, restarted.inputs)
    assert restarted.request("RESTORE_DEFAULTS")["Result"] == 0
    assert restarted.fw.tunables(1)["position_kp"] == pytest.approx(ChannelTunables().position_kp)


def test_invalid_config_requests_are_rejected_counted_and_flagged(tmp_path):
    rig = Rig(eeprom_path=tmp_path / "e.bin")
    rig.fw.control_isr(0, rig.inputs)
    results = [
        rig.request("WRITE", "DUTY_LIMIT_PCT", 150.0)["Result"],          # OUT_OF_RANGE
        rig.request("WRITE", "POSITION_KP", math.nan)["Result"],          # NOT_A_NUMBER
        rig.request("WRITE", "POSITION_MIN_DEG", 70.0)["Result"],         # INCONSISTENT (max is 60)
        rig.request("WRITE", "POSITION_KP", 1.0, channel=9)["Result"],     # BAD_CHANNEL
        rig.request("WRITE", 77, 1.0)["Result"],                           # UNKNOWN_PARAMETER
        rig.request(6, "POSITION_KP", 1.0)["Result"],                      # BAD_COMMAND (block download)
    ]
    assert results == [3, 4, 5, 2, 1, 6]
    assert rig.fw.rejected_config == 6 and rig.fw.last_config_result == 6
    assert rig.fw.tunables(0)["duty_limit_pct"] == pytest.approx(95.0)
    assert rig.fw.status_flags() & fwm.EVENT_CONFIG_REJECTED
    rig.send("Nmt", Command="START", NodeId=1)
    assert rig.request("SAVE")["Result"] == 7      # WRONG_STATE: no EEPROM writes while operational
    assert rig.request("WRITE", "POSITION_KP", 3.0)["Result"] == 0   # gains may change while running


def test_save_without_eeprom_is_an_error_not_a_crash():
    rig = Rig()
    rig.fw.control_isr(0, rig.inputs)
    assert rig.request("SAVE")["Result"] == 8
    assert rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR


def test_corrupt_eeprom_boots_with_defaults_and_flags_it(tmp_path):
    path = tmp_path / "e.bin"
    rig = Rig(eeprom_path=path)
    rig.fw.control_isr(0, rig.inputs)
    rig.request("WRITE", "POSITION_KP", 12.5)
    rig.request("SAVE")
    image = bytearray(path.read_bytes())
    image[20] ^= 0xFF
    path.write_bytes(bytes(image))
    again = Rig(eeprom_path=path)
    assert again.fw.tunables(0)["position_kp"] == pytest.approx(ChannelTunables().position_kp)
    again.fw.control_isr(0, again.inputs)
    (status,) = dec(again.fw.poll_tx(0), "LeftLeg_Status")
    assert status["Warn_EepromError"] == 1
    # a different channel count is not this MCU's image either
    assert Firmware(FirmwareConfig(n_channels=3), DB, path).status_flags() & fwm.WARN_EEPROM_ERROR


def test_status_carries_temperature_and_can_counters():
    rig = Rig()
    rig.inputs.board_temperature_counts = round((0.5 + 0.01 * 40) / 5.0 * 4096)  # 40 degC
    rig.fw.set_can_error_counters(130, 4)
    rig.fw.control_isr(0, rig.inputs)
    rig.tick(100)
    status = dec(rig.frames, "LeftLeg_Status")[-1]
    assert status["Temperature"] == 40 and status["CanTec"] == 130 and status["CanRec"] == 4
    assert status["Warn_CanErrorPassive"] == 1


def test_joint_state_and_foot_frames_carry_the_sampled_values():
    foot = FootSensorConfig(calibration_n_per_count=((0.01, 0, 0, 0), (0, 0.01, 0, 0), (0, 0, 0.01, 0), (0, 0, 0, 0.01)))
    rig = Rig(foot=foot)
    dpc = ChannelTunables().pot_deg_per_count
    for t_ms, pot_offsets, forces in ((0, (100, -50), [10, 20, 30, 40]),   # the boot tick samples too
                                      (10, (-30, 70), [40, 30, 20, 10])):
        rig.inputs.pot_counts = [2048 + pot_offsets[0], 2048 + pot_offsets[1]]
        rig.inputs.foot_counts = [100 * f for f in forces]
        rig.fw.control_isr(t_ms * MS, rig.inputs)
        frames = rig.fw.poll_tx(t_ms * MS)
        (js,) = dec(frames, "LeftLeg_JointState0")
        assert js["AnklePitch_Position"] == pytest.approx(pot_offsets[0] * dpc, abs=0.025)
        assert js["AnkleRoll_Position"] == pytest.approx(pot_offsets[1] * dpc, abs=0.025)
        (corners,) = dec(frames, "LeftFoot_Corners")
        assert [corners[f"Force_{n}"] for n in ("FrontLeft", "RearLeft", "RearRight", "FrontRight")] == pytest.approx(
            forces)
        (wrench,) = dec(frames, "LeftFoot_Wrench")
        f_fl, f_rl, f_rr, f_fr = forces
        assert wrench["Fz"] == pytest.approx(100)
        assert wrench["Mx"] == pytest.approx(0.05 * (f_fl + f_rl - f_rr - f_fr), abs=0.002)
        assert wrench["My"] == pytest.approx(-0.15 * (f_fl - f_rl - f_rr + f_fr), abs=0.002)


def test_bad_config_raises_value_error_naming_the_argument():
    with pytest.raises(ValueError, match="n_channels"):
        FirmwareConfig(n_channels=17)
    with pytest.raises(ValueError, match="differential_pairs"):
        FirmwareConfig(differential_pairs=(DifferentialPair(0, 2),), n_channels=4)
    with pytest.raises(ValueError, match="node_name"):
        Firmware(FirmwareConfig(node_name="BRAINX"), DB)


def test_position_loop_closes_on_a_toy_velocity_actuator():
    """Duty -> joint speed with a 10 ms lag (200 deg/s at 100 %): a 5 deg step converges without
    overshoot beyond 10 % and ends within 0.2 deg (a loop-sign and wiring check, not a tuning)."""
    gains = ChannelTunables(position_kp=20.0, position_ki=0.0, position_kd=0.4)
    rig = Rig(channel_defaults=(gains, gains))
    rig.boot_and_start()
    dpc = gains.pot_deg_per_count
    theta, speed, trace = [0.0, 0.0], [0.0, 0.0], []
    for _ in range(400):
        rig.t += MS
        rig.send("LeftLeg_Setpoint0", Mode="POSITION", AnklePitch_Position=5.0, AnkleRoll_Position=-2.0)
        rig.inputs.pot_counts = [round(2048 + x / dpc) for x in theta]
        rig.fw.control_isr(rig.t, rig.inputs)
        for j in range(10):
            rig.fw.current_isr(rig.t + j * 100_000, rig.inputs)
            duty = rig.fw.duty_pct()
            for c in range(2):
                speed[c] += (2.0 * duty[c] - speed[c]) * 1e-4 / 0.01
                theta[c] += speed[c] * 1e-4
        trace.append(theta[0])
    assert max(trace) < 5.5
    assert abs(trace[-1] - 5.0) < 0.2 and abs(theta[1] + 2.0) < 0.2
    settled = next(i for i in range(len(trace)) if all(abs(x - 5.0) <= 0.1 for x in trace[i:]))
    assert settled < 300


def test_inlined_current_loop_equals_pi_step():
    from mcu_emulator.pid import pi_step
    rig = Rig(thermal_fault_ms=1000)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="TORQUE", AnklePitch_Torque=4.0, AnkleRoll_Torque=-6.0)
    rig.tick()
    apc = rig.config.amps_per_current_count
    for k, counts in enumerate([0, 500, 3000, 4095, 10, 1200, 2500]):
        rig.inputs.current_counts = [counts, counts // 2]
        rig.inputs.thermal_flag = [k % 3 == 0, False]
        rig.fw.control_isr(rig.t + k, rig.inputs) if k == 3 else None
        before = list(rig.fw._current_integral)
        targets = list(rig.fw._current_target)
        directions = list(rig.fw.outputs.direction)
        rig.fw.current_isr(rig.t, rig.inputs)
        for c in range(2):
            tun = rig.fw.tunables(c)
            limit = tun["duty_limit_pct"] * (0.5 if rig.fw._thermal_count[c] > 0 else 1.0)
            amps = [counts, counts // 2][c] * apc * (1 if directions[c] else -1)
            duty, integral = pi_step(targets[c] - amps, before[c], tun["current_kp"], tun["current_ki"],
                                     1e-4, limit)
            assert rig.fw._duty[c] == pytest.approx(duty) and rig.fw._current_integral[c] == pytest.approx(integral)


def test_spine_build_with_a_one_joint_pair_and_no_foot():
    cfg = FirmwareConfig(node_name="MCU_SPINE", n_channels=3)
    fw = Firmware(cfg, DB)
    inputs = Inputs(3)
    fw.control_isr(0, inputs)
    ids = {fid for fid, _ in fw.poll_tx(0)}
    assert ids == {0x703, 0x6E3, 0x130, 0x131, 0x6F3}
    fw.on_frame(*enc("Nmt", Command="START", NodeId="MCU_SPINE"), 0)
    assert fw.state == State.OPERATIONAL
    fw.on_frame(*enc("Spine_Setpoint1", Mode="DUTY", SpineYaw_Duty=25.0), 0)
    fw.on_frame(*enc("Spine_Setpoint0", Mode="DUTY", SpinePitch_Duty=-10.0, SpineRoll_Duty=5.0), 0)
    fw.control_isr(MS, inputs)
    assert fw.duty_pct() == pytest.approx([-10.0, 5.0, 25.0])
    fw.on_frame(0x31, b"\x01\x00\x00\x00\x00", MS)   # a two-joint payload on the one-joint frame
    assert fw.malformed_frames == 1
    (js,) = dec(fw.poll_tx(5 * MS), "Spine_JointState1")
    assert set(js) == {"SpineYaw_Position", "SpineYaw_Velocity", "SpineYaw_Current"}


def test_mode_off_brakes_the_pair_while_operational():
    rig = Rig()
    rig.boot_and_start()
    out = rig.tick()
    assert out.brake == [True, True] and out.pwm_counts == [PWM_MAX_COUNTS] * 2   # no setpoint yet
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=20, AnkleRoll_Duty=-20)
    out = rig.tick()
    assert out.brake == [False, False] and out.direction == [True, False]
    rig.send("LeftLeg_Setpoint0", Mode="OFF")
    out = rig.tick()
    assert out.brake == [True, True] and out.pwm_counts == [PWM_MAX_COUNTS] * 2


def test_adc_scaling_agrees_with_the_pdu_model_sensors():
    sensors = pytest.importorskip("pdu_model.sensors")
    assert FirmwareConfig().amps_per_current_count == pytest.approx(sensors.CurrentSenseParams().amps_per_lsb)
    pot = sensors.PotentiometerParams(linearity_error_fraction=0.0)
    adc = sensors.AdcParams(noise_lsb_rms=0.0, inl_lsb=0.0)
    tun = ChannelTunables()
    for deg in (-100.0, -5.0, 0.0, 12.5, 150.0):
        code = sensors.adc_code(adc, pot.wiper_voltage_v(math.radians(deg)), None)
        assert (code - tun.pot_zero_counts) * tun.pot_deg_per_count == pytest.approx(deg, abs=tun.pot_deg_per_count)


def test_overcurrent_every_other_period_still_ends_in_a_fault():
    rig = Rig(overcurrent_fault_ms=5, channel_defaults=(ChannelTunables(current_limit_a=3.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=60, AnkleRoll_Duty=0)
    high = round(3.5 / rig.config.amps_per_current_count)
    for k in range(40):
        rig.inputs.current_counts = [high if k % 2 == 0 else 0, 0]
        rig.tick()
        if rig.fw.state == State.FAULT:
            break
        assert rig.fw.outputs.pwm_counts[0] == round(30 * 10.23) or k == 0   # held derated
    assert rig.fw.state == State.FAULT and rig.fw.faults == fwm.FAULT_OVERCURRENT
    # bucket +2 per tripping period, +1 per derated one (counted by the next control ISR):
    # 2, 3, 5, 6, 8, 9, 11 >= 2 x 5 ms on the 7th count, at k = 7
    assert k == 7


def test_a_single_overcurrent_spike_derates_briefly_and_drains_away():
    rig = Rig(overcurrent_fault_ms=5, channel_defaults=(ChannelTunables(current_limit_a=3.0),) * 2)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=60, AnkleRoll_Duty=0)
    rig.tick()
    rig.inputs.current_counts = [round(3.5 / rig.config.amps_per_current_count), 0]
    rig.tick()
    rig.inputs.current_counts = [0, 0]
    rig.tick(3)   # two derated periods (OC_RECOVERY_PERIODS), then full duty again
    assert rig.fw.outputs.pwm_counts[0] == round(60 * 10.23)
    rig.tick(100)
    assert rig.fw.state == State.OPERATIONAL and list(rig.fw._oc_count) == [0, 0]


def test_stuck_check_can_be_disabled():
    rig = Rig(pot_stuck_ms=0)
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="DUTY", AnklePitch_Duty=90, AnkleRoll_Duty=90)
    rig.tick(1000)
    assert rig.fw.state == State.OPERATIONAL


def test_torque_mode_asks_for_less_current_when_the_joint_is_back_driven():
    tun = ChannelTunables(back_drive_torque_ratio=0.25, friction_velocity_deg_s=5.0)
    rig = Rig(channel_defaults=(tun, tun))
    rig.boot_and_start()
    rig.send("LeftLeg_Setpoint0", Mode="TORQUE", AnklePitch_Torque=3.0, AnkleRoll_Torque=0.0)
    rig.tick(3)
    at_rest = rig.fw._current_target[0]
    assert at_rest > 0
    counts_per_ms = 10.0 / 1000 / tun.pot_deg_per_count      # -10 deg/s: moving against +3 Nm
    for k in range(60):
        rig.inputs.pot_counts = [round(2048 - counts_per_ms * k), 2048]
        rig.tick()
    assert rig.fw._current_target[0] == pytest.approx(0.25 * at_rest, rel=0.02)
    for k in range(60):                                        # +10 deg/s: driving the load
        rig.inputs.pot_counts = [round(2048 - counts_per_ms * 60 + counts_per_ms * k), 2048]
        rig.tick()
    assert rig.fw._current_target[0] == pytest.approx(at_rest, rel=0.02)


def test_safety_parameters_are_written_only_in_pre_operational():
    rig = Rig()
    rig.boot_and_start()
    rig.tick()
    refused = fwm.RESULT_SAFETY_PRE_OPERATIONAL_ONLY
    assert DB.get_message_by_name("LeftLeg_Counters").get_signal_by_name("LastConfigResult").choices[refused] \
        == "SAFETY_PRE_OPERATIONAL_ONLY"
    # the watchdog cannot be stretched while driving: the old deadline still trips the MCU
    resp = rig.request("WRITE", "WATCHDOG_MS", 60000.0)
    assert resp["Result"] == refused and resp["Value"] == 50.0 and rig.fw.watchdog_ms == 50.0
    assert resp["Abort"] == 0x08000022              # CiA 301: data cannot be transferred in this state
    assert rig.request("WRITE", "CURRENT_LIMIT_A", 9.0)["Result"] == refused
    assert rig.request("WRITE", "CURRENT_LIMIT_A", 1.0)["Result"] == refused   # every write of a limit
    assert rig.request("WRITE", "TORQUE_LIMIT_NM", 50.0, channel=1)["Result"] == refused
    assert rig.request("WRITE", "POSITION_MAX_DEG", 70.0)["Result"] == refused   # widened
    assert rig.request("WRITE", "POSITION_MIN_DEG", -70.0)["Result"] == refused  # widened
    assert rig.fw.last_config_result == refused and rig.fw.status_flags() & fwm.EVENT_CONFIG_REJECTED
    (counters,) = dec([f for f in rig.fw.poll_tx(500 * MS) if f[0] == DB.get_message_by_name("LeftLeg_Counters").frame_id], "LeftLeg_Counters")
    assert counters["RejectedConfig"] == 6 and counters["LastConfigResult"] == refused
    assert rig.request("WRITE", "POSITION_MAX_DEG", 50.0)["Result"] == 0         # narrowed: safe
    assert rig.request("WRITE", "POSITION_MIN_DEG", -50.0)["Result"] == 0
    assert rig.request("WRITE", "POSITION_KP", 3.0)["Result"] == 0
    assert rig.fw.safety_refusals == 6 and rig.fw.rejected_config == 6
    assert rig.fw.tunables(0)["current_limit_a"] == 6.0 and rig.fw.tunables(1)["torque_limit_nm"] == 20.0
    assert rig.fw.tunables(0)["position_max_deg"] == 50.0
    rig.tick(60, feed=False)
    assert rig.fw.state == State.FAULT and rig.fw.faults & fwm.FAULT_WATCHDOG
    assert rig.request("WRITE", "WATCHDOG_MS", 60000.0)["Result"] == refused   # nor in FAULT
    assert rig.request("RESTORE_DEFAULTS")["Result"] == refused                # it writes them too
    rig.clear_fault()
    assert rig.fw.state == State.PRE_OPERATIONAL
    assert rig.request("WRITE", "WATCHDOG_MS", 60000.0)["Result"] == 0
    assert rig.request("WRITE", "POSITION_MAX_DEG", 70.0)["Result"] == 0
    assert rig.fw.watchdog_ms == 60000.0 and rig.fw.safety_refusals == 8


def test_defaults_after_an_eeprom_error_stay_flagged_for_a_late_brain(tmp_path):
    path = tmp_path / "e.bin"
    path.write_bytes(b"HILE but not an image")
    rig = Rig(eeprom_path=path)
    rig.fw.control_isr(0, rig.inputs)
    rig.tick(1000)                                    # a Brain that joins a second after boot
    statuses = dec(rig.frames, "LeftLeg_Status")
    assert len(statuses) == 11 and all(s["Warn_EepromError"] == 1 for s in statuses)
    rig.send("Nmt", Command="START", NodeId=1)         # START does not clear it
    rig.send("Nmt", Command="ENTER_PRE_OPERATIONAL", NodeId=1)
    assert rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR
    rig.clear_fault()   # the acknowledgement, in PRE_OPERATIONAL too
    assert not rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR
    assert rig.fw.state == State.PRE_OPERATIONAL
    rig.send("Nmt", Command="RESET_NODE", NodeId=1)    # the image is still bad: flagged again
    rig.fw.control_isr(rig.t, rig.inputs)
    assert rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR
    assert rig.request("SAVE")["Result"] == 0          # a good image now: cleared, and after a reset
    assert not rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR
    rig.send("Nmt", Command="RESET_NODE", NodeId=1)
    assert not rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR


def test_a_failed_save_latches_the_eeprom_warning_until_a_good_save(tmp_path):
    rig = Rig(eeprom_path=tmp_path / "missing-dir" / "e.bin")
    rig.fw.control_isr(0, rig.inputs)
    assert not rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR   # a blank EEPROM is not an error
    assert rig.request("SAVE")["Result"] == 8
    rig.tick(200)
    assert dec(rig.frames, "LeftLeg_Status")[-1]["Warn_EepromError"] == 1
    (tmp_path / "missing-dir").mkdir()
    assert rig.request("SAVE")["Result"] == 0
    assert not rig.fw.status_flags() & fwm.WARN_EEPROM_ERROR


def test_bus_off_is_counted_and_flagged_once_per_entry():
    rig = Rig()
    rig.fw.control_isr(0, rig.inputs)
    rig.fw.set_can_error_counters(256, 0, 1)     # bus-off seen at a poll
    rig.fw.set_can_error_counters(0, 0, 1)       # recovered: the same entry, not a second one
    rig.tick(100)
    status = dec(rig.frames, "LeftLeg_Status")
    assert [s["Event_BusOff"] for s in status] == [0, 1]     # boot-up, then the first after it
    rig.fw.set_can_error_counters(0, 0, 3)       # two entries between two polls
    rig.tick(400)
    counters = dec(rig.frames, "LeftLeg_Counters")
    assert counters[-1]["BusOffEvents"] == 3 and rig.fw.bus_off_events == 3
    assert dec(rig.frames, "LeftLeg_Status")[-1]["Event_BusOff"] == 0   # an event: one Status each
    rig.send("Nmt", Command="RESET_NODE", NodeId=1)   # RAM counters restart; the controller's does not
    rig.fw.set_can_error_counters(0, 0, 3)
    assert rig.fw.bus_off_events == 0


def test_nmt_stop_silences_all_but_the_heartbeat_and_reset_communication_keeps_the_application():
    rig = Rig()
    rig.boot_and_start()
    rig.fw.poll_tx(rig.t)                                  # the Status of the START
    rig.send("Nmt", Command="STOP", NodeId=1)
    assert rig.fw.state == State.STOPPED and all(rig.fw.outputs.brake)
    rig.frames = []
    rig.tick(250)
    ids = {fid for fid, _ in rig.frames}
    assert ids == {0x701}                                  # CiA 301: only the heartbeat in STOPPED
    assert {d for _, d in rig.frames} == {b"\x04"}
    rig.send("LeftLeg_SdoRequest", Ccs="UPLOAD", Index=0x1017, SubIndex=0, SizeIndicated=0, Expedited=0,
             EmptyBytes=0)
    assert rig.fw.poll_tx(rig.t) == []                     # and no SDO
    rig.send("Nmt", Command="ENTER_PRE_OPERATIONAL", NodeId=0)
    assert rig.fw.state == State.PRE_OPERATIONAL
    assert rig.request("WRITE", "POSITION_KP", 33.0)["Result"] == 0
    assert rig.sdo(1, 0x1017, 0, 20, size=2)["Scs"] == 3  # heartbeat every 20 ms
    rig.frames = []
    rig.tick(40)
    assert [k for k, (fid, _) in enumerate(rig.frames) if fid == 0x701] and \
        sum(1 for fid, _ in rig.frames if fid == 0x701) == 2
    rig.send("Nmt", Command="RESET_COMMUNICATION", NodeId=1)
    assert rig.fw.state == State.PRE_OPERATIONAL and rig.fw.heartbeat_ms == 100   # 1017h power-on value
    assert rig.fw.poll_tx(rig.t)[0] == (0x701, b"\x00")    # boot-up
    assert rig.fw.tunables(0)["position_kp"] == 33.0       # the application kept its configuration


def test_reset_communication_leaves_a_fault_latched():
    rig = Rig()
    rig.boot_and_start()
    rig.send("EStop", Engage="STOP")
    rig.send("Nmt", Command="RESET_COMMUNICATION", NodeId=0)
    assert rig.fw.state == State.FAULT and rig.fw.faults & fwm.FAULT_ESTOP
    emcy = dec(rig.fw.poll_tx(rig.t), "LeftLeg_Emcy")
    assert [(e["ErrorCode"], e["Fault_EStop"]) for e in emcy] == [(0x9000, 1)]
    assert rig.request("READ", "POSITION_KP")["Result"] == 0
    assert rig.sdo(2, 0x1001, 0)["Data"] == 0x81           # generic | manufacturer-specific (E-stop)
    rig.clear_fault()
    assert rig.fw.state == State.PRE_OPERATIONAL
    assert [e["ErrorCode"] for e in dec(rig.frames, "LeftLeg_Emcy")] == [0x0000]    # error reset


def test_sdo_refusals_are_cia_301_abort_codes():
    rig = Rig()
    rig.fw.control_isr(0, rig.inputs)
    rig.fw.poll_tx(0)
    assert rig.sdo(2, 0x2100, 0)["AbortCode"] == 0x06010001              # CLEAR_FAULT is write-only
    assert rig.sdo(1, 0x1000, 0, 5)["AbortCode"] == 0x06010002           # device type: read-only
    assert rig.sdo(2, 0x3000, 0)["AbortCode"] == 0x06020000              # no such object
    assert rig.sdo(2, 0x2000, 3)["AbortCode"] == 0x06090011              # channel 2 of 2: none
    assert rig.sdo(1, 0x2000, 1, 7, size=2)["AbortCode"] == 0x06070010   # a REAL32 needs 4 bytes
    assert rig.sdo(1, 0x1010, 1, 0x12345678)["AbortCode"] == 0x08000020  # not "save"
    assert rig.sdo(1, 0x1010, 1, objects.SIGNATURE_SAVE)["AbortCode"] == 0x06060000   # no EEPROM
    assert rig.sdo(1, 0x2000, 1, objects.real32_bits(math.nan))["AbortCode"] == 0x06090030
    assert rig.fw.rejected_config == 8
