"""Worst-case frame bits (Davis et al. 2007) and the robot's bus load."""
import pytest

import dbc
from dbc import profile
from hil.bus.load import bus_load, unstuffed_frame_bits, worst_case_frame_bits


def test_worst_case_bits_against_reference_hand_values():
    # ISO 11898-1 / Bosch CAN 2.0: standard 8-byte frame 111..135 bits; unstuffed 47 + 8n / 67 + 8n.
    assert worst_case_frame_bits(8) == 135
    assert unstuffed_frame_bits(8) == 111
    # by hand: n = 0: 34 + 13 + floor(33/4) = 55; extended n = 8: 54 + 64 + 13 + floor(117/4) = 160
    assert worst_case_frame_bits(0) == 55
    assert worst_case_frame_bits(8, extended=True) == 160
    assert unstuffed_frame_bits(0, extended=True) == 67
    # at 1 Mbit/s an 8-byte frame rate of 7,407..9,009 frames/s
    assert int(1e6 / worst_case_frame_bits(8)) == 7407
    assert int(1e6 / unstuffed_frame_bits(8)) == 9009


def test_worst_case_bits_grow_by_ten_per_byte_on_standard_frames():
    bits = [worst_case_frame_bits(n) for n in range(9)]
    assert bits == [55, 65, 75, 85, 95, 105, 115, 125, 135]


@pytest.mark.parametrize("bad", [-1, 9, 2.0, True, "8"])
def test_worst_case_bits_rejects_bad_lengths(bad):
    with pytest.raises(ValueError, match="n_bytes"):
        worst_case_frame_bits(bad)


def test_full_robot_load_at_200_hz_is_at_most_half_the_bus():
    db = dbc.load()
    load = bus_load(db)
    assert all(m.cycle_time_ms <= 5 for m in load.messages if "JointState" in m.name or "Setpoint" in m.name)
    assert load.total_percent == pytest.approx(46.88, abs=0.01)   # heartbeats: +0.19 %
    assert load.total_percent <= 50.0


def test_posture_bench_at_1_khz_is_at_most_half_the_bus():
    db = dbc.load()
    bench = profile("posture_leg")
    load = bus_load(db, cycle_times_ms=bench, only=bench)
    assert {m.name for m in load.messages} == set(bench)
    one_khz = {m.name for m in load.messages if m.cycle_time_ms == 1}
    assert one_khz == {"Sync", "LeftLeg_Setpoint0", "LeftLeg_JointState0", "LeftFoot_Corners"}
    # by hand: (65 + 105 + 135 + 135) bit/ms + 115/10 ms + 135/100 ms + 135/500 ms + the 1-byte
    # heartbeat 65/100 ms
    expected = (65 + 105 + 135 + 135) * 1000 + 115 * 100 + 135 * 10 + 135 * 2 + 65 * 10
    assert load.total_bits_per_s == pytest.approx(expected)
    assert load.total_percent <= 50.0


def test_share_is_bits_times_rate_over_bitrate():
    db = dbc.load()
    load = bus_load(db, bitrate=500_000, only=["Sync"])
    (sync,) = load.messages
    assert sync.worst_case_bits == 65 and sync.cycle_time_ms == 5
    assert sync.percent == pytest.approx(100 * 65 * 200 / 500_000)


def test_override_can_schedule_an_event_message_and_rejects_unknown_names():
    db = dbc.load()
    load = bus_load(db, cycle_times_ms={"EStop": 10}, only=["EStop"])
    assert load.messages[0].worst_case_bits == 65
    with pytest.raises(ValueError, match="unknown message 'Nope'"):
        bus_load(db, cycle_times_ms={"Nope": 1})
    with pytest.raises(ValueError, match="only: unknown message"):
        bus_load(db, only=["Nope"])
    with pytest.raises(ValueError, match="bitrate"):
        bus_load(db, bitrate=0)
    with pytest.raises(ValueError, match="profile"):
        profile("nope")


def test_profiles_live_in_the_dbc_and_the_default_is_gen_msg_cycle_time():
    from dbc import profile_names
    db = dbc.load()
    assert profile_names(db) == ("biped15", "posture_leg", "biped15_fd")
    periodic = {m.name: m.cycle_time for m in db.messages if m.cycle_time}
    assert profile("biped15", db) == periodic
    leg = profile("posture_leg", db)
    assert leg["Sync"] == 1 and leg["LeftFoot_Corners"] == 1 and "RightLeg_Status" not in leg
    assert db.get_message_by_name("Sync").dbc.attributes["GenMsgCycleTime_posture_leg"].value == 1


def test_fd_frames_count_their_data_phase_at_the_data_bit_rate():
    from hil.bus.frame import fd_worst_case_phase_bits
    db = dbc.load()
    fd = profile("biped15_fd")
    with pytest.raises(ValueError, match="CAN FD frame: give the bus's data_bitrate"):
        bus_load(db, cycle_times_ms=fd, only=fd)
    load = bus_load(db, cycle_times_ms=fd, only=fd, data_bitrate=5_000_000)
    (setpoints,) = [m for m in load.messages if m.name == "LeftLeg_Setpoints"]
    nominal, data = fd_worst_case_phase_bits(48, False, True)        # the bus's own bound
    assert (setpoints.is_fd, setpoints.worst_case_bits, setpoints.data_phase_bits) == (True, nominal + data, data)
    assert setpoints.worst_case_ns == pytest.approx(nominal * 1000 + data * 200)
    assert setpoints.percent == pytest.approx(100 * (nominal * 1e-6 + data * 2e-7) * 200)
    sync = next(m for m in load.messages if m.name == "Sync")
    assert (sync.is_fd, sync.worst_case_ns) == (False, 65_000)


def test_worst_case_latency_is_the_response_time_recurrence_by_hand():
    db = dbc.load()
    # Sync alone: blocked by nothing lower, so max(B, C) = C; R = 65 + 65 us
    (sync,) = bus_load(db, only=["Sync"]).messages
    assert sync.worst_case_latency_ns == 130_000
    # Sync and Spine_Counters (135 bits, 500 ms): Sync R = max(135, 65) + 65 = 200 us; Counters
    # w = 135 + ceil((w + 1) / 5 ms) * 65 = 200 us, R = 335 us
    load = bus_load(db, only=["Sync", "Spine_Counters"])
    assert [m.worst_case_latency_ns for m in load.messages] == [200_000, 335_000]
    assert load.max_latency_ns == 335_000
    # 1.18 ms of JointState frames every 1 ms cannot all go: the lowest misses its period
    crowded = {m.name: 1 for m in db.messages if "JointState" in m.name and not m.is_fd}
    assert bus_load(db, cycle_times_ms=crowded, only=crowded).max_latency_ns is None


def test_fd_profile_cuts_load_and_latency_at_the_same_brain_rate():
    db = dbc.load()
    classic, fd = profile("biped15"), profile("biped15_fd")
    assert classic["Sync"] == fd["Sync"] == 5
    a = bus_load(db, cycle_times_ms=classic, only=classic)
    b = bus_load(db, cycle_times_ms=fd, only=fd, data_bitrate=5_000_000)
    assert a.total_percent == pytest.approx(46.88, abs=0.01) and b.total_percent == pytest.approx(21.50, abs=0.01)
    assert (a.max_latency_ns, b.max_latency_ns) == (3_495_000, 2_226_000)
