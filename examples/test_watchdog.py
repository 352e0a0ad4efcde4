"""The MCU watchdog: when the Brain stops feeding it (Sync or Setpoint frames), the MCU brakes its
motors and reports FAULT with Fault_Watchdog within its configured deadline — and not before.

Runs unchanged on every target of the ``hil`` fixture:
    pytest examples/test_watchdog.py                      # emulated robot, exact simulated time
    pytest examples/test_watchdog.py --hil-serve          # served in its own process, realtime
    pytest examples/test_watchdog.py --hil-interface pcan --hil-channel PCAN_USBBUS1 --hil-bitrate 1000000
"""
MCU = "LeftLeg"
WATCHDOG_MS = 500.0        # configured for this test (default 50 ms): margin for a loaded host
FEED_PERIOD_MS = 5.0
CONTROL_PERIOD_MS = 1.0    # the watchdog is checked by the 1 kHz control ISR
FRAME_MS = 0.2             # one Status frame on the wire at 1 Mbit/s (8 bytes: ~0.13 ms)


def test_watchdog_trips_within_its_deadline_and_not_before(hil):
    reply = hil.configure(MCU, "WATCHDOG_MS", WATCHDOG_MS)
    assert str(reply["Scs"]) == "DOWNLOAD", reply.describe()

    feed = hil.periodic("Sync", period_ms=FEED_PERIOD_MS, Counter=1)
    hil.send("Nmt", Command="START", NodeId="ALL")
    hil.expect(f"{MCU}_Status", State="OPERATIONAL", within_ms=1000)
    # fed for longer than its deadline: no fault
    hil.expect_none(f"{MCU}_Status", for_ms=1.5 * WATCHDOG_MS, State="FAULT")

    feed.stop()
    fault = hil.expect(f"{MCU}_Status", State="FAULT", Fault_Watchdog="ACTIVE",
                       within_ms=WATCHDOG_MS + CONTROL_PERIOD_MS + FRAME_MS)
    # The last Sync left at most one feed period before the stop; the tolerance is 0 in lockstep.
    assert fault.after_ms >= WATCHDOG_MS - FEED_PERIOD_MS - hil.tolerance_ms, fault.describe()
    counters = hil.expect(f"{MCU}_Counters", WatchdogTrips=1, within_ms=1500)
    assert counters["WatchdogTrips"] == 1
