"""The fixtures users write their HIL tests with."""
import can


def test_fixtures_give_a_fresh_timed_bus(hil_bus, hil_can, hil_fault):
    other = can.Bus(interface="hilsim", channel=hil_bus.name)
    hil_fault("corrupt", can_id=0x42, count=1)
    other.send(can.Message(arbitration_id=0x42, data=b"\x01", is_extended_id=False))
    got = hil_can.recv(0.01)
    assert got.arbitration_id == 0x42
    assert hil_bus.stats.error_frames == 1 and hil_bus.stats.frames == 1
    other.shutdown()
