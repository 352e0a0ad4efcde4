"""Configuration over CAN by CANopen SDO (the object dictionary in dbc/objects.py and
dbc/eds/): what is written reads back as the float32 that travelled, a value out of range is
refused with its CiA 301 abort code and changes nothing, and an NMT reset restores what the MCU
boots with (nothing here is stored to its EEPROM)."""
import pytest

MCU = "LeftLeg"


@pytest.mark.parametrize("parameter, channel, value", [
    ("POSITION_KP", 0, 150.0),
    ("DUTY_LIMIT_PCT", 1, 80.0),
    ("WATCHDOG_MS", 0, 120.0),
])
def test_a_write_reads_back(hil, parameter, channel, value):
    reply = hil.configure(MCU, parameter, value, channel=channel)
    assert str(reply["Scs"]) == "DOWNLOAD", reply.describe()
    assert hil.read_config(MCU, parameter, channel=channel) == value


def test_an_out_of_range_write_is_refused_flagged_and_changes_nothing(hil):
    before = hil.read_config(MCU, "DUTY_LIMIT_PCT")
    since = hil.now_ms()
    reply = hil.configure(MCU, "DUTY_LIMIT_PCT", 150.0)
    assert str(reply["Scs"]) == "ABORT", reply.describe()
    assert str(reply["AbortCode"]) == "VALUE_OUT_OF_RANGE"     # 0x06090030
    assert hil.read_config(MCU, "DUTY_LIMIT_PCT") == before
    # flagged in the next Status (events since the previous one), counted in Counters
    hil.expect(f"{MCU}_Status", Event_ConfigRejected="ACTIVE", within_ms=1100, since_ms=since)
    hil.expect(f"{MCU}_Counters", RejectedConfig=1, LastConfigResult="OUT_OF_RANGE",
               within_ms=1500, since_ms=since)


def test_a_reset_restores_the_boot_values(hil):
    default = hil.read_config(MCU, "POSITION_KI")
    assert str(hil.configure(MCU, "POSITION_KI", default + 10.0)["Scs"]) == "DOWNLOAD"
    hil.reset()              # NMT RESET_NODE, then wait until every MCU has booted
    assert hil.read_config(MCU, "POSITION_KI") == default
