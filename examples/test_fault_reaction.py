"""Fault reactions: an E-stop brakes and latches FAULT within one control period and is announced
by a CANopen EMCY, START cannot leave FAULT and CLEAR_FAULT (the SDO write 2100h = 1) can; and (emulator only, by fault injection) a Brain whose frames no
longer reach the MCU trips its watchdog."""
import pytest

MCU = "LeftLeg"
CONTROL_PERIOD_MS = 1.0
FRAME_MS = 0.2


def _operational(hil, feed_period_ms=5.0, watchdog_ms=None):
    if watchdog_ms is not None:       # a long watchdog: margin for a loaded host when served
        assert str(hil.configure(MCU, "WATCHDOG_MS", watchdog_ms)["Scs"]) == "DOWNLOAD"
    feed = hil.periodic("Sync", period_ms=feed_period_ms, Counter=1)
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect(f"{MCU}_Status", State="OPERATIONAL", within_ms=1000)
    return feed


def test_estop_latches_fault_until_cleared(hil):
    feed = _operational(hil, watchdog_ms=2000.0)
    since = hil.now_ms()
    hil.send("EStop", Engage="STOP")
    fault = hil.expect(f"{MCU}_Status", State="FAULT", Fault_EStop="ACTIVE",
                       within_ms=CONTROL_PERIOD_MS + FRAME_MS)
    assert fault["FaultedChannels"] == 0          # a node-wide fault, not one channel's
    hil.expect(f"{MCU}_Emcy", ErrorCode="EXTERNAL_ERROR", Fault_EStop="ACTIVE", within_ms=1, since_ms=since)
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect_none(f"{MCU}_Status", for_ms=150, State="OPERATIONAL")
    since = hil.now_ms()
    assert str(hil.clear_fault(MCU)["Scs"]) == "DOWNLOAD"
    cleared = hil.expect(f"{MCU}_Status", State="PRE_OPERATIONAL", within_ms=CONTROL_PERIOD_MS + FRAME_MS,
                         since_ms=since)
    assert str(cleared["Fault_EStop"]) == "CLEAR"
    hil.expect(f"{MCU}_Emcy", ErrorCode="ERROR_RESET", within_ms=1, since_ms=since)
    feed.stop()


@pytest.mark.hil_emulator_only
def test_a_cut_brain_cable_trips_the_watchdog(hil):
    feed = _operational(hil, feed_period_ms=1.0)
    hil.wait_ms(20)
    hil.fault("drop", node=hil.node_name)         # every frame of the tester lost on the wire
    fault = hil.expect(f"{MCU}_Status", State="FAULT", Fault_Watchdog="ACTIVE", within_ms=52)
    watchdog_ms = hil.robot.mcu("MCU_LEFT_LEG").firmware.watchdog_ms
    # exact in lockstep: the last Sync got through at most one feed period before the cut
    assert watchdog_ms - 1.0 <= fault.after_ms <= watchdog_ms + CONTROL_PERIOD_MS + FRAME_MS
    outputs = hil.robot.mcu("MCU_LEFT_LEG").firmware.outputs
    assert all(outputs.brake), "a FAULTed MCU brakes every channel"
    feed.stop()
