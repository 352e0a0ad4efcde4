"""Hypothesis: any accepted configuration write (SDO download) survives a store (1010h "save")
and a restart (as float32), and a damaged EEPROM image never loads."""
from hypothesis import HealthCheck, given, settings, strategies as st

import dbc
from dbc import objects
from hil.benchlib.protocol import decode_sdo_response, parameter_write_frame, sdo_download_frame
from mcu_emulator import Firmware, FirmwareConfig, Inputs
from mcu_emulator import eeprom
from mcu_emulator.config import CHANNEL_FIELDS, PARAMETERS

DB = dbc.load()
writes = st.lists(st.tuples(st.sampled_from(sorted(PARAMETERS)), st.integers(0, 2),
                            st.floats(-200, 100000, width=32)), min_size=1, max_size=12)


RESPONSE = DB.get_message_by_name("LeftLeg_SdoResponse").frame_id


def request(fw, frame) -> str:
    """The SDO answer's kind (DOWNLOAD: done, ABORT: refused) to ``frame``."""
    fw.on_frame(*frame, 0)
    return decode_sdo_response(DB, "LeftLeg", [d for i, d in fw.poll_tx(0) if i == RESPONSE][-1])["kind"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(writes)
def test_accepted_writes_survive_a_restart(tmp_path, sequence):
    path = tmp_path / "mcu.eeprom"
    path.unlink(missing_ok=True)
    fw = Firmware(FirmwareConfig(n_channels=3), DB, path)
    fw.control_isr(0, Inputs(3))
    for index, channel, value in sequence:
        request(fw, parameter_write_frame(DB, "LeftLeg", PARAMETERS[index].name, channel, value))
    assert request(fw, sdo_download_frame(DB, "LeftLeg", objects.STORE_PARAMETERS, 1,
                                          objects.SIGNATURE_SAVE, 4)) == "DOWNLOAD"
    expected = [fw.tunables(c) for c in range(3)], fw.watchdog_ms
    again = Firmware(FirmwareConfig(n_channels=3), DB, path)
    assert ([again.tunables(c) for c in range(3)], again.watchdog_ms) == expected


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 255))
def test_any_single_byte_damage_is_detected(position, xor):
    values = [{f: float(i) for i, f in enumerate(CHANNEL_FIELDS)}] * 2
    image = bytearray(eeprom.encode_image(values, 50.0))
    image[position % len(image)] ^= xor
    assert eeprom.decode_image(bytes(image), 2) is None
    assert eeprom.decode_image(eeprom.encode_image(values, 50.0), 2) is not None
