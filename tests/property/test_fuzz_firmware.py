"""Fuzz (bounded, deterministic): the firmware's frame handler and ISRs on any id, any data, any
time order never raise and leave the firmware in a valid state (``hil.fuzzing``; long runs:
``hil fuzz --target firmware --seconds N``)."""
from hypothesis import given, settings

from hil import fuzzing


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(fuzzing.FIRMWARE_CASE)
def test_firmware_takes_any_frames_at_any_time_and_stays_valid(case):
    fuzzing.run_firmware_case(case)


def test_the_state_check_catches_a_driven_channel_outside_operational():
    from mcu_emulator import State
    node, (n, _pairs, _foot) = "MCU_SPINE", fuzzing.MCU_BUILDS["MCU_SPINE"]
    import dbc
    from mcu_emulator import Firmware, FirmwareConfig
    fw = Firmware(FirmwareConfig(node_name=node, n_channels=n), dbc.load())
    fuzzing.check_firmware_state(fw)
    assert fw.state == State.BOOT
    from mcu_emulator.core import BRAKE
    fw.arrays.I[BRAKE, fw._row, 0] = 0           # what a broken handler could leave behind: BRAKE low
    try:
        fuzzing.check_firmware_state(fw)
    except AssertionError as exc:
        assert "driven in BOOT" in str(exc)
    else:
        raise AssertionError("check_firmware_state accepted a driven channel in BOOT")


def test_the_cases_reach_operational_driving_and_fault():
    """A fuzzer that never gets past BOOT proves nothing: the strategy's reach, measured on the
    same derandomized cases each run."""
    from mcu_emulator import State
    reached = {"cases": 0, "operational": 0, "driven": 0, "fault": 0}
    seen: set = set()

    def observe(fw):
        if fw.state == State.OPERATIONAL:
            seen.add("operational")
        if fw.state == State.FAULT:
            seen.add("fault")
        if not all(fw.outputs.brake):
            seen.add("driven")

    @settings(max_examples=200, deadline=None, derandomize=True, database=None)
    @given(fuzzing.FIRMWARE_CASE)
    def run(case):
        seen.clear()
        fuzzing.run_firmware_case(case, observe=observe)
        reached["cases"] += 1
        for key in seen:
            reached[key] += 1
    run()
    # Measured on these 200 cases: this file alone 88 OPERATIONAL, 21 driving a bridge, 4 in FAULT;
    # in the whole suite 109, 7, 21 (hypothesis also draws constants from the modules a process
    # has imported, so derandomized cases depend on what ran before).
    assert reached["operational"] >= 0.3 * reached["cases"], reached
    assert reached["driven"] >= 0.02 * reached["cases"] and reached["fault"] >= 0.01 * reached["cases"], reached
