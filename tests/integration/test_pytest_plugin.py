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
