"""The fixtures users write their HIL tests with."""
import can
import pytest


def test_fixtures_give_a_fresh_timed_bus(hil_bus, hil_can, hil_fault):
    other = can.Bus(interface="hilsim", channel=hil_bus.name)
    hil_fault("corrupt", can_id=0x42, count=1)
    other.send(can.Message(arbitration_id=0x42, data=b"\x01", is_extended_id=False))
    got = hil_can.recv(0.01)
    assert got.arbitration_id == 0x42
    assert hil_bus.stats.error_frames == 1 and hil_bus.stats.frames == 1
    other.shutdown()


def test_hil_robot_fixture_puts_the_leg_mcu_on_the_bus(hil_robot, hil_can):
    import dbc
    db = dbc.load()
    hil_can.send(can.Message(arbitration_id=db.get_message_by_name("Nmt").frame_id, data=b"\x01\x00",
                             is_extended_id=False))
    status_id = db.get_message_by_name("LeftLeg_Status").frame_id
    states = []
    while len(states) < 2:                     # the boot-up Status, then the one on the START
        msg = hil_can.recv(0.2)
        assert msg is not None
        if msg.arbitration_id == status_id:
            states.append(db.decode_message(status_id, msg.data)["State"])
    assert [str(s) for s in states] == ["PRE_OPERATIONAL", "OPERATIONAL"]
    assert hil_robot.spec.name == "posture_leg"


@pytest.mark.hil_robot("biped15", seed=3)
def test_hil_robot_marker_picks_the_robot(hil_robot):
    assert hil_robot.spec.name == "biped15" and len(hil_robot.mcus) == 3


# ---------------------------------------------------------------------- the hil fixture's helpers
import subprocess
import sys
import textwrap
from pathlib import Path


def test_hil_starts_each_test_with_a_fresh_robot_after_its_boot_up_status(hil):
    boot = hil.last("LeftLeg_Status")
    assert str(boot["State"]) == "PRE_OPERATIONAL" and boot["HeartbeatCounter"] == 0
    assert hil.exact and hil.tolerance_ms == 0.0
    assert hil.robot.plant.held, "on its stand until every MCU is OPERATIONAL"
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect("LeftLeg_Status", State="OPERATIONAL", within_ms=2)
    hil.wait_ms(2)
    assert not hil.robot.plant.held


def test_wait_ms_and_a_missed_deadline_are_exact_simulated_time(hil):
    t0 = hil.now_ms()
    hil.wait_ms(12.5)
    assert hil.now_ms() == t0 + 12.5
    start = hil.now_ms()
    with pytest.raises(AssertionError):
        hil.expect("LeftLeg_Status", State="OPERATIONAL", within_ms=30)
    assert hil.now_ms() == start + 30


def test_a_failed_expect_says_which_frame_was_last_seen_and_when(hil):
    with pytest.raises(AssertionError) as failure:
        hil.expect("LeftLeg_Status", State="OPERATIONAL", within_ms=20)
    text = str(failure.value)
    assert "no LeftLeg_Status with State='OPERATIONAL' within 20 ms" in text
    assert "exact simulated time" in text
    assert "last LeftLeg_Status at 0.178 ms: State=PRE_OPERATIONAL" in text   # after the boot-up heartbeat
    assert "differs in: State=PRE_OPERATIONAL (wanted 'OPERATIONAL')" in text


def test_expect_matches_value_names_numbers_and_predicates_and_reports_the_delay(hil):
    hil.send("Nmt", Command="START", NodeId="ALL")
    called_ms = hil.now_ms()
    status = hil.expect("LeftLeg_Status", State=2, Fault_Watchdog="CLEAR",
                        Temperature=lambda c: 20 <= c <= 30, within_ms=2)
    assert status.after_ms == pytest.approx(status.t_ms - called_ms, abs=1e-9) and status.t_ms == hil.now_ms()
    assert 0 < status.after_ms <= 1.2     # the next 1 kHz control tick, then one frame time
    reply = hil.configure("LeftLeg", "POSITION_KP", 123.5)
    assert str(reply["Scs"]) == "DOWNLOAD" and hil.read_config("LeftLeg", "POSITION_KP") == 123.5
    assert hil.robot.mcu("MCU_LEFT_LEG").firmware.tunables(0)["position_kp"] == 123.5


def test_expect_none_fails_when_the_frame_comes(hil):
    hil.send("Nmt", Command="START", NodeId="ALL")
    with pytest.raises(AssertionError, match="should have had none"):
        hil.expect_none("LeftLeg_Status", for_ms=5, State="OPERATIONAL")


def test_signal_and_periodic_senders_run_on_simulated_time(hil):
    hil.send("Nmt", Command="START", NodeId="ALL")
    feed = hil.periodic("Sync", period_ms=10, Counter=1)
    hil.wait_ms(200)                       # fed: no watchdog trip (50 ms) in 200 ms
    assert str(hil.last("LeftLeg_Status")["State"]) == "OPERATIONAL"
    angle = hil.signal("LeftLeg_JointState0", "AnklePitch_Position")
    # the last JointState (sent at the last 1 ms tick, 0.05 deg steps) against the firmware now
    assert angle == pytest.approx(hil.robot.mcu("MCU_LEFT_LEG").firmware.joint_angles_deg()[0], abs=0.2)
    feed.stop()
    fault = hil.expect("LeftLeg_Status", State="FAULT", within_ms=52)
    assert fault.after_ms > 40


def test_names_not_in_the_dbc_are_refused_with_a_suggestion(hil):
    with pytest.raises(KeyError, match="did you mean LeftLeg_Setpoints, LeftLeg_Setpoint2, LeftLeg_Setpoint1, LeftLeg_Setpoint0"):
        hil.send("LeftLeg_Setpoint", Mode="OFF")
    with pytest.raises(ValueError, match="LeftLeg_Setpoint0: cannot encode"):
        hil.send("LeftLeg_Setpoint0", Mode="POSITION")          # its Position signals missing
    with pytest.raises(KeyError, match="has no signal 'Stat'"):
        hil.expect("LeftLeg_Status", Stat="FAULT", within_ms=1)


def test_emulator_only_tests_skip_on_a_real_bus_with_the_reason(tmp_path):
    (tmp_path / "test_user.py").write_text(textwrap.dedent('''
        import pytest

        @pytest.mark.hil_emulator_only
        def test_needs_insides(hil):
            hil.robot

        def test_plain():
            pass
    '''))
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider",
                           "--hil-interface", "virtual", "--hil-channel", "plugin-test", str(tmp_path)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120,
                          env={**__import__("os").environ,
                               "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed, 1 skipped" in proc.stdout
    assert "needs the emulator's insides; the target is python-can virtual plugin-test" in proc.stdout


def test_reset_is_not_fooled_by_a_status_from_before_it(hil):
    """A Status that looks like the boot-up one (PRE_OPERATIONAL, counter 0) arriving right after
    the reset, while the MCU is still in BOOT, must not end the wait."""
    import can
    from hil.testing import reset_mcus
    fw = hil.robot.mcu("MCU_LEFT_LEG").firmware
    impostor = can.Bus(interface="hilsim", channel=hil.sim_bus.name, node_name="old-status")
    stale = hil.encode("LeftLeg_Status", **{**{s: 0 for s in hil.last("LeftLeg_Status").signals},
                                            "State": "PRE_OPERATIONAL", "HeartbeatCounter": 0})
    sent = []

    def send_reset_then_stale(name, **signals):
        data = real_send(name, **signals)
        impostor.send(stale)                  # on the wire just behind the reset (lower priority)
        sent.append(name)
        return data
    real_send, hil.send = hil.send, send_reset_then_stale
    try:
        reset_mcus(hil, ("LeftLeg_Status",))
    finally:
        hil.send = real_send
        impostor.shutdown()
    assert sent == ["Nmt"]
    assert str(fw.state.name) == "PRE_OPERATIONAL", "the wait ended while the MCU was still booting"
    assert str(hil.last("LeftLeg_Status")["HeartbeatCounter"]) == "1"


class _FakeServed:
    starts = 0

    def __init__(self, robot, workdir):
        self.released = False
        self.running = False
        self.killed = False

    def start(self):
        _FakeServed.starts += 1
        self.running, self.released = True, False
        return self

    def stop(self):
        self.running = False
        return None


def test_a_served_robot_restarts_only_for_a_fresh_test_after_it_left_its_stand(monkeypatch, tmp_path_factory):
    import hil.served_robot
    from hil.pytest_plugin import _HilSession
    monkeypatch.setattr(hil.served_robot, "ServedRobot", _FakeServed)
    options = {"--hil-robot": "posture_leg", "--hil-seed": 0, "--hil-bitrate": None, "--hil-tolerance-ms": 50.0,
               "--hil-interface": None, "--hil-channel": None, "--hil-bus-kwargs": [], "--hil-serve": True}
    session = _HilSession(type("Config", (), {"getoption": staticmethod(options.__getitem__)})())
    _FakeServed.starts = 0
    served = session.served_robot(fresh=True, tmp_factory=tmp_path_factory)
    assert _FakeServed.starts == 1
    session.served_robot(fresh=True, tmp_factory=tmp_path_factory)       # never started: reused
    served.released = True
    session.served_robot(fresh=False, tmp_factory=tmp_path_factory)      # not fresh: reused
    assert _FakeServed.starts == 1
    session.served_robot(fresh=True, tmp_factory=tmp_path_factory)       # left its stand: restarted
    assert _FakeServed.starts == 2 and not served.released


@pytest.mark.hil_robot("biped15_fd")
def test_hil_on_the_fd_robot_sends_and_expects_fd_frames_by_dbc_name(hil):
    """The ``hil`` fixture builds biped15_fd on its own CAN FD bus; DBC names reach its FD frames."""
    assert hil.robot.world.bus.data_bitrate_bps == 5_000_000
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect("Spine_Status", State="OPERATIONAL", within_ms=2)
    sent = hil.send("Spine_Setpoints", Pair0_Mode="OFF", Pair1_Mode="POSITION", SpinePitch_Duty=0,
                    SpinePitch_Position=0, SpinePitch_Torque=0, SpineRoll_Duty=0, SpineRoll_Position=0,
                    SpineRoll_Torque=0, SpineYaw_Duty=0, SpineYaw_Position=4.0, SpineYaw_Torque=0)
    assert len(sent) == 20
    state = hil.expect("Spine_JointStates", SpineYaw_Position=lambda deg: deg > 1.0, within_ms=200)
    assert state.t_ms < 200 and hil.last("Spine_Status")["State"] == "OPERATIONAL"
