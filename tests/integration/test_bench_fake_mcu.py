"""``hil bench`` end to end on a simulated bus against a stand-in MCU of known dynamics, and
sniff/status against frames sent from a second python-can bus on the same channel."""
import json
import math

import can
import pytest

import dbc
from hil.cli import main
from hil.world import get_world

from _bench_helpers import FirstOrderMcu

TAU_S = 0.02


def _run(capsys, *argv):
    rc = main(["bench", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_step_against_a_first_order_joint_measures_tau_ln9_and_tau_ln50(capsys):
    fake = FirstOrderMcu(get_world("fake0"), tau_s=TAU_S, start_deg=(1.0, -2.0))
    rc, out, err = _run(capsys, "step", "-i", "hilsim", "-c", "fake0", "--joint", "leftleg_anklepitch",
                        "--amplitude-deg", "40", "--period-ms", "1", "--json")
    assert rc == 0, err
    r = json.loads(out)
    assert (r["joint"], r["node"], r["period_s"]) == ("LeftLeg_AnklePitch", "MCU_LEFT_LEG", 0.001)
    assert r["hold_deg"] == {"AnklePitch": 1.0, "AnkleRoll": -2.0}
    assert r["setpoint_deg"] == pytest.approx(41.0)
    # 0.4 s of 1 kHz JointState after the step, nothing recorded once the pair is set OFF.
    assert abs(r["samples"] - 400) <= 1 and r["trace"]["t_s"][-1] < 0.4
    # Rise time is a difference of two crossings: the bus and tick delays cancel.
    assert r["rise_time_s"] == pytest.approx(TAU_S * math.log(9.0), abs=5e-4)        # 43.9 ms
    # Settling counts from the step: setpoint on the wire (~0.1 ms) + wait for the next 1 ms tick.
    assert TAU_S * math.log(50.0) - 1e-3 < r["settling_time_s"] < TAU_S * math.log(50.0) + 2.5e-3
    assert r["overshoot_percent"] < 0.2
    assert abs(r["steady_state_error_deg"]) <= 0.05                                    # one JointState LSB
    assert r["other_joints_max_deviation_deg"] == {"AnkleRoll": pytest.approx(0.0, abs=1e-9)}
    # The bench held the other joint in every POSITION setpoint, fed the watchdog every period...
    position = [v for _, mode, v in fake.setpoints_seen if mode == 2]
    assert position and all(v["AnkleRoll_Position"] == pytest.approx(-2.0) for v in position)
    gaps = [b - a for a, b in zip(fake.sync_times_ns, fake.sync_times_ns[1:])]
    assert len(gaps) > 400 and max(gaps) < 1_200_000 and sum(gaps) / len(gaps) == pytest.approx(1e6, rel=1e-3)
    # ... started only this node and left it PRE_OPERATIONAL with the pair OFF.
    assert [(c, n) for _, c, n in fake.nmt_seen] == [(1, 1), (128, 1)]
    assert fake.setpoints_seen[-1][1] == 0 and fake.state == 1


def test_step_is_deterministic_and_plots(capsys, tmp_path):
    outs = []
    for i in range(2):
        FirstOrderMcu(get_world(f"det{i}"), tau_s=TAU_S)
        png = tmp_path / f"step{i}.png"
        rc, out, err = _run(capsys, "step", "-i", "hilsim", "-c", f"det{i}", "--joint", "LeftLeg_AnkleRoll",
                            "--amplitude-deg", "-3", "--hold-s", "0.2", "--json", "--plot", str(png))
        assert rc == 0, err
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        r = json.loads(out)
        r.pop("bus")
        outs.append(r)
    assert outs[0] == outs[1]
    assert outs[0]["setpoint_deg"] == pytest.approx(-5.0) and outs[0]["period_s"] == 0.005   # DBC Sync cycle


def test_sweep_of_a_first_order_joint_matches_its_transfer_function(capsys, tmp_path):
    FirstOrderMcu(get_world("sweep0"), tau_s=TAU_S)
    png = tmp_path / "bode.png"
    rc, out, err = _run(capsys, "sweep", "-i", "hilsim", "-c", "sweep0", "--joint", "LeftLeg_AnklePitch",
                        "--f-min-hz", "2", "--f-max-hz", "16", "--points", "4", "--amplitude-deg", "5",
                        "--period-ms", "1", "--json", "--plot", str(png))
    assert rc == 0, err
    assert png.stat().st_size > 1000
    points = json.loads(out)["points"]
    assert [p["frequency_hz"] for p in points] == pytest.approx([2.0, 4.0, 8.0, 16.0])
    for p in points:
        w = 2 * math.pi * p["frequency_hz"]
        # 1 / (1 + s tau) sampled by a 1 ms zero-order hold and seen ~1.1 ms late on average.
        assert p["gain_db"] == pytest.approx(-10 * math.log10(1 + (w * TAU_S) ** 2), abs=0.15)
        lag = math.degrees(math.atan(w * TAU_S))
        assert -lag - 360 * p["frequency_hz"] * 2.0e-3 < p["phase_deg"] < -lag


def test_bad_input_gives_one_line_errors_and_exit_2(capsys):
    cases = [
        (["step", "--joint", "LeftLeg_Ankle", "--amplitude-deg", "5"],
         "'LeftLeg_Ankle' is not a joint of posture_leg; its joints: LeftLeg_AnklePitch"),
        (["step", "-i", "hilsim", "-c", "empty", "--joint", "LeftLeg_Ankle", "--amplitude-deg", "5"],
         "unknown joint 'LeftLeg_Ankle'; valid: LeftLeg_AnklePitch"),
        (["step", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "0"], "--amplitude-deg: must be non-zero"),
        (["step", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "120"], "--amplitude-deg"),
        (["sniff", "-i", "no_such_interface"], "unknown python-can interface"),
        (["sniff", "-i", "socketcand", "--bus-kwargs", "host"], "--bus-kwargs: expected NAME=VALUE"),
        (["status", "--duration", "-1"], "--duration: must be positive"),
        (["sweep", "--joint", "LeftLeg_AnklePitch", "--f-min-hz", "5", "--f-max-hz", "1"], "--f-max-hz"),
        (["sweep", "--joint", "LeftLeg_AnklePitch", "--f-max-hz", "300", "--period-ms", "1"], "quarter"),
        (["step", "-i", "hilsim", "-c", "empty", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "5"],
         "no LeftLeg_JointState0 from MCU_LEFT_LEG"),
    ]
    for argv, text in cases:
        rc, out, err = _run(capsys, *argv)
        assert rc == 2, argv
        assert err.count("\n") == 1 and text in err, (argv, err)


def test_step_amplitude_beyond_the_setpoint_range_is_refused(capsys):
    FirstOrderMcu(get_world("range0"), start_deg=(170.0, 0.0))
    rc, out, err = _run(capsys, "step", "-i", "hilsim", "-c", "range0", "--joint", "LeftLeg_AnklePitch",
                        "--amplitude-deg", "20")
    assert rc == 2 and "leaves the setpoint range [-180, 180]" in err


def _status_frames(db, state, temperature, tec, **flags):
    msg = db.get_message_by_name("LeftLeg_Status")
    values = {s.name: 0 for s in msg.signals}
    values.update(State=state, Temperature=temperature, CanTec=tec, **flags)
    counters = db.get_message_by_name("LeftLeg_Counters")
    c = counters.encode({"MalformedFrames": 2, "ClampedSetpoints": 0, "RejectedConfig": 1,
                         "WatchdogTrips": 4, "LastConfigResult": 0, "BusOffEvents": 0})
    return (can.Message(arbitration_id=msg.frame_id, data=msg.encode(values), is_extended_id=False),
            can.Message(arbitration_id=counters.frame_id, data=c, is_extended_id=False))


def test_sniff_decodes_every_frame_with_the_dbc_at_simulated_times(capsys):
    db = dbc.load()
    other = can.Bus(interface="hilsim", channel="sniff0")
    status, _ = _status_frames(db, 2, 40, 0)
    task = other.send_periodic(status, 0.1)
    other.send_periodic(can.Message(arbitration_id=0x7AB, data=b"\x01\x02", is_extended_id=False), 0.25)
    try:
        rc, out, err = _run(capsys, "sniff", "-i", "hilsim", "-c", "sniff0", "--duration", "0.3", "--json")
    finally:
        task.stop()
        other.shutdown()
    assert rc == 0, err
    recs = [json.loads(line) for line in out.splitlines()]
    names = [r["name"] for r in recs]
    assert names == ["LeftLeg_Status", None, "LeftLeg_Status", "LeftLeg_Status", None]
    assert recs[0]["signals"]["State"] == "OPERATIONAL" and recs[0]["signals"]["Temperature"] == 40
    assert recs[1]["id"] == 0x7AB and recs[1]["data"] == "0102"
    # Periodic sends at 0, 0.1, 0.2 s (and 0, 0.25 s): timestamps are frame-end times in simulated s.
    t = [r["t_s"] for r in recs]
    assert t == sorted(t) and t[2] == pytest.approx(0.1, abs=2e-4) and t[4] == pytest.approx(0.25, abs=2e-4)
    rc, out, err = _run(capsys, "sniff", "-i", "hilsim", "-c", "sniff0", "--duration", "0.01")
    assert rc == 0 and out == "" and "# 0 frames" in err


def test_status_summarises_each_node_and_lists_the_silent_ones(capsys):
    db = dbc.load()
    other = can.Bus(interface="hilsim", channel="status0")
    status, counters = _status_frames(db, 3, 57, 130, Fault_Overcurrent=1, Warn_Derating=1, Event_TxOverflow=1)
    other.send_periodic(status, 0.1)
    other.send_periodic(counters, 0.5)
    try:
        rc, out, err = _run(capsys, "status", "-i", "hilsim", "-c", "status0", "--duration", "0.6", "--json")
        assert rc == 0, err
        r = json.loads(out)
        rc, text, err = _run(capsys, "status", "-i", "hilsim", "-c", "status0", "--duration", "0.6")
    finally:
        other.shutdown()
    left = r["nodes"]["MCU_LEFT_LEG"]
    s = left["status"]
    assert (s["state"], s["faults"], s["warnings"], s["events"]) == ("FAULT", ["Overcurrent"], ["Derating"], ["TxOverflow"])
    assert (s["temperature_c"], s["can_tec"], s["can_rec"]) == (57, 130, 0)
    assert left["counters"]["WatchdogTrips"] == 4 and left["status_frames"] == 6
    assert r["nodes"]["MCU_RIGHT_LEG"]["status"] is None and r["nodes"]["MCU_SPINE"]["status"] is None
    lines = text.splitlines()
    assert lines[0].startswith("MCU_LEFT_LEG   FAULT") and "TEC 130" in lines[0] and "faults Overcurrent" in lines[0]
    assert "watchdog-trips 4" in lines[0]
    assert lines[1:] == ["MCU_RIGHT_LEG  not heard", "MCU_SPINE      not heard"]


def test_sweep_stops_at_an_mcu_fault_and_keeps_the_points_before_it(capsys):
    FirstOrderMcu(get_world("fault0"), tau_s=TAU_S, overcurrent_at_s=1.8)
    rc, out, err = _run(capsys, "sweep", "-i", "hilsim", "-c", "fault0", "--joint", "LeftLeg_AnklePitch",
                        "--f-min-hz", "2", "--f-max-hz", "8", "--points", "3", "--period-ms", "1")
    assert rc == 1, err
    lines = out.splitlines()
    assert lines[2].split()[0] == "2.000" and len(lines) == 4      # header, columns, one point, stop line
    assert lines[3] == "  stopped: MCU_LEFT_LEG went to FAULT (Overcurrent) at 4 Hz; the sweep stopped there"


def test_a_fault_during_the_step_is_reported_with_exit_1(capsys):
    FirstOrderMcu(get_world("fault1"), tau_s=TAU_S, overcurrent_at_s=0.2)
    rc, out, err = _run(capsys, "step", "-i", "hilsim", "-c", "fault1", "--joint", "LeftLeg_AnklePitch",
                        "--amplitude-deg", "10", "--period-ms", "1")
    assert rc == 1, err
    assert out.splitlines()[-1] == "  warning: MCU_LEFT_LEG reported Fault_Overcurrent, State_FAULT during the step"
