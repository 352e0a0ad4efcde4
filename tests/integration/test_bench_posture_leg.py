"""``hil bench`` on the default in-process robot (posture_leg: MCU_LEFT_LEG, differential ankle
pair, the paper's posture plant), in simulated time."""
import json

import pytest

from hil.cli import main

pytestmark = pytest.mark.slow

# Issue acceptance for a 5 deg ankle step: settles (2 %) within 100 ms, < 10 % overshoot,
# < 0.2 deg steady-state error.
SETTLE_S, OVERSHOOT_PCT, SSE_DEG = 0.100, 10.0, 0.2
# Gains found with `hil bench step ... --kp/--ki/--kd` (written over CAN, SDO downloads):
TUNED = ["--kp", "200", "--ki", "400", "--kd", "0.8"]


def _step(capsys, *extra):
    rc = main(["bench", "step", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "5", "--json", *extra])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def _meets(r) -> bool:
    return (r["settling_time_s"] is not None and r["settling_time_s"] < SETTLE_S
            and r["overshoot_percent"] < OVERSHOOT_PCT and abs(r["steady_state_error_deg"]) < SSE_DEG)


def test_ankle_step_with_gains_written_over_can_meets_the_acceptance(capsys):
    r = _step(capsys, *TUNED)
    assert r["bus"].startswith("in-process posture_leg") and r["period_s"] == 0.001
    assert [(w["channel"], w["parameter"], w["value"]) for w in r["config_writes"]] == [
        (0, "POSITION_KP", 200.0), (1, "POSITION_KP", 200.0), (0, "POSITION_KI", 400.0),
        (1, "POSITION_KI", 400.0), (0, "POSITION_KD", pytest.approx(0.8)), (1, "POSITION_KD", pytest.approx(0.8))]
    assert _meets(r), {k: r[k] for k in ("rise_time_s", "overshoot_percent", "settling_time_s", "steady_state_error_deg")}
    assert r["rise_time_s"] < r["settling_time_s"]
    assert r["final_deg"] - r["initial_deg"] == pytest.approx(5.0, abs=0.3)
    assert r["other_joints_max_deviation_deg"]["AnkleRoll"] < 0.5       # the pair's roll joint held
    assert r["status_flags_seen"] == [] and r["loop"]["send_errors"] == 0


def test_ankle_step_with_the_robot_files_gains_meets_the_acceptance(capsys):
    # posture_leg.toml: kp 200, ki 400, kd 0.8 (kp 40, ki 100 settled in ~0.3 s, -0.35 deg error)
    r = _step(capsys)
    assert _meets(r), {k: r[k] for k in ("rise_time_s", "overshoot_percent", "settling_time_s", "steady_state_error_deg")}


def test_status_shows_the_leg_mcu_operational_after_start(capsys):
    rc = main(["bench", "status", "--start", "--duration", "0.3", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    nodes = json.loads(out)["nodes"]
    left = nodes["MCU_LEFT_LEG"]
    # Status is sent at boot (PRE_OPERATIONAL), at once on the START, then every 100 ms.
    assert [c["state"] for c in left["state_changes"]] == ["PRE_OPERATIONAL", "OPERATIONAL"]
    assert left["status"]["state"] == "OPERATIONAL" and left["status"]["faults"] == []
    assert left["status"]["temperature_c"] == pytest.approx(25, abs=2)
    assert nodes["MCU_RIGHT_LEG"]["status"] is None and nodes["MCU_SPINE"]["status"] is None


def test_sniff_names_the_posture_bench_traffic(capsys):
    rc = main(["bench", "sniff", "--duration", "0.012", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    names = {json.loads(line)["name"] for line in out.splitlines()}
    assert {"LeftLeg_Status", "LeftLeg_JointState0", "LeftFoot_Corners", "LeftFoot_Wrench"} <= names


def test_a_faulted_mcu_is_reported_and_cleared_with_clear_fault(capsys):
    import can

    from hil.robot import build_robot
    from hil.world import get_world

    build_robot(get_world("fault0"), "posture_leg", seed=0)
    other = can.Bus(interface="hilsim", channel="fault0")
    import dbc
    nmt = dbc.load().get_message_by_name("Nmt")
    other.send(can.Message(arbitration_id=nmt.frame_id, data=nmt.encode({"Command": "START", "NodeId": 1}),
                           is_extended_id=False))                                      # START, then silence
    while other.sim_time_s < 0.1:                                                       # > 50 ms watchdog
        other.recv(0.1 - other.sim_time_s)
    other.shutdown()
    argv = ["bench", "step", "-i", "hilsim", "-c", "fault0", "--joint", "LeftLeg_AnklePitch", "--amplitude-deg", "5",
            "--hold-s", "0.15", "--json"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip() == "hil bench: error: MCU_LEFT_LEG is in FAULT (Watchdog); rerun with --clear-fault"
    assert main([*argv, "--clear-fault"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["final_deg"] - r["initial_deg"] > 4.0
