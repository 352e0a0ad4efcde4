"""Configuration over CAN (ConfigRequest / ConfigResponse): what is written reads back as the
float32 that travelled, a value out of range is refused and changes nothing, and an NMT reset
restores what the MCU boots with (nothing here is SAVEd to its EEPROM)."""
import pytest

MCU = "LeftLeg"


@pytest.mark.parametrize("parameter, channel, value", [
    ("POSITION_KP", 0, 150.0),
    ("DUTY_LIMIT_PCT", 1, 80.0),
    ("WATCHDOG_MS", 0, 120.0),
])
def test_a_write_reads_back(hil, parameter, channel, value):
    reply = hil.configure(MCU, parameter, value, channel=channel)
    assert str(reply["Result"]) == "OK", reply.describe()
    assert reply["Value"] == value
    assert hil.read_config(MCU, parameter, channel=channel) == value


def test_an_out_of_range_write_is_refused_flagged_and_changes_nothing(hil):
    before = hil.read_config(MCU, "DUTY_LIMIT_PCT")
    since = hil.now_ms()
    reply = hil.configure(MCU, "DUTY_LIMIT_PCT", 150.0)
    assert str(reply["Result"]) == "OUT_OF_RANGE", reply.describe()
    assert reply["Value"] == before                     # the response echoes the value in effect
    assert hil.read_config(MCU, "DUTY_LIMIT_PCT") == before
    # flagged in the next Status (events since the previous one), counted in Counters
    hil.expect(f"{MCU}_Status", Event_ConfigRejected="ACTIVE", within_ms=1100, since_ms=since)
    hil.expect(f"{MCU}_Counters", RejectedConfig=1, within_ms=1500, since_ms=since)


def test_a_reset_restores_the_boot_values(hil):
    default = hil.read_config(MCU, "POSITION_KI")
    assert str(hil.configure(MCU, "POSITION_KI", default + 10.0)["Result"]) == "OK"
    hil.reset()              # NMT RESET_NODE, then wait until every MCU has booted
    assert hil.read_config(MCU, "POSITION_KI") == default
