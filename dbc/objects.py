"""Each MCU's CANopen object dictionary (CiA 301), written down once: the configuration objects
read and written by expedited SDO, the NMT states of the heartbeat, the EMCY error codes and the
SDO abort codes.

``dbc/build_robot_dbc.py`` writes the value tables of ``robot.dbc`` (the SDO ``Index`` names, the
heartbeat's ``NmtState``, the EMCY ``ErrorCode``, the SDO ``AbortCode``) and one EDS file per MCU
(``dbc/eds/<node>.eds``) from these tables; the firmware's SDO server (``mcu_emulator``) and the
bench read the same ones. Pure data: no import beyond the standard library.

Object plan (CiA 301 section 7.5 for 1000h-1FFFh; 2000h-5FFFh manufacturer-specific):

    1000h      device type               UNSIGNED32 ro   0 (no device profile)
    1001h      error register            UNSIGNED8  ro   bit 0 generic, 1 current, 3 temperature,
                                                         4 communication, 7 manufacturer-specific
    1010h:01   store parameters          UNSIGNED32 rw   write "save" (65766173h): EEPROM
    1011h:01   restore default params    UNSIGNED32 rw   write "load" (64616F6Ch): build defaults
    1014h      COB-ID EMCY               UNSIGNED32 ro   80h + node id
    1017h      producer heartbeat time   UNSIGNED16 rw   ms, 0 = no heartbeat
    1018h:01   identity: vendor id       UNSIGNED32 ro   0 (none assigned)
    2000h+k    configuration parameter k REAL32     rw   per channel: array, sub 1..16 = channel
                                                         0..15 (sub 0 = channels this MCU has);
                                                         node-wide (WATCHDOG_MS): a variable
    2100h      clear fault               UNSIGNED8  wo   write 1: FAULT -> PRE_OPERATIONAL and
                                                         acknowledge Warn_EepromError
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

PARAMETER_BASE_INDEX = 0x2000
MAX_CHANNELS = 16


@dataclass(frozen=True)
class ConfigParameter:
    """One configuration parameter: object ``PARAMETER_BASE_INDEX + number``, REAL32, in
    [minimum, maximum]; ``per_channel`` (an array over channels) or node-wide (a variable)."""
    number: int
    name: str
    minimum: float
    maximum: float
    unit: str
    per_channel: bool = True

    @property
    def index(self) -> int:
        return PARAMETER_BASE_INDEX + self.number


CONFIG_PARAMETERS: tuple[ConfigParameter, ...] = (
    ConfigParameter(0, "POSITION_KP", 0.0, 1000.0, "%/deg"),
    ConfigParameter(1, "POSITION_KI", 0.0, 100000.0, "%/(deg s)"),
    ConfigParameter(2, "POSITION_KD", 0.0, 100.0, "%/(deg/s)"),
    ConfigParameter(3, "INTEGRAL_LIMIT_PCT", 0.0, 100.0, "%"),
    ConfigParameter(4, "DUTY_LIMIT_PCT", 0.0, 100.0, "%"),
    ConfigParameter(5, "POSITION_MIN_DEG", -180.0, 180.0, "deg"),
    ConfigParameter(6, "POSITION_MAX_DEG", -180.0, 180.0, "deg"),
    ConfigParameter(7, "CURRENT_LIMIT_A", 0.0, 10.0, "A"),
    ConfigParameter(8, "CURRENT_KP", 0.0, 1000.0, "%/A"),
    ConfigParameter(9, "CURRENT_KI", 0.0, 1.0e6, "%/(A s)"),
    ConfigParameter(10, "TORQUE_LIMIT_NM", 0.0, 60.0, "Nm"),
    ConfigParameter(11, "POT_ZERO_COUNTS", 0.0, 4095.0, "counts"),
    ConfigParameter(12, "POT_DEG_PER_COUNT", -1.0, 1.0, "deg/count"),
    ConfigParameter(13, "BACK_DRIVE_TORQUE_RATIO", 0.01, 1.0, ""),
    ConfigParameter(14, "FRICTION_VELOCITY_DEG_S", 0.1, 1000.0, "deg/s"),
    ConfigParameter(32, "WATCHDOG_MS", 2.0, 60000.0, "ms", per_channel=False),
)
PARAMETER_BY_NAME = {p.name: p for p in CONFIG_PARAMETERS}
PARAMETER_BY_INDEX = {p.index: p for p in CONFIG_PARAMETERS}

# Communication and control objects (index -> name as in the DBC's SDO Index value table).
DEVICE_TYPE, ERROR_REGISTER, STORE_PARAMETERS, RESTORE_DEFAULTS = 0x1000, 0x1001, 0x1010, 0x1011
COB_ID_EMCY, PRODUCER_HEARTBEAT_TIME, IDENTITY = 0x1014, 0x1017, 0x1018
CLEAR_FAULT = 0x2100
SYSTEM_OBJECTS = {
    DEVICE_TYPE: "DEVICE_TYPE", ERROR_REGISTER: "ERROR_REGISTER",
    STORE_PARAMETERS: "STORE_PARAMETERS", RESTORE_DEFAULTS: "RESTORE_DEFAULT_PARAMETERS",
    COB_ID_EMCY: "COB_ID_EMCY", PRODUCER_HEARTBEAT_TIME: "PRODUCER_HEARTBEAT_TIME",
    IDENTITY: "IDENTITY", CLEAR_FAULT: "CLEAR_FAULT",
}
# CiA 301 7.5.2.13/14: the signatures that 1010h/1011h sub 1 accept ("save", "load" in ASCII,
# little-endian).
SIGNATURE_SAVE = int.from_bytes(b"save", "little")
SIGNATURE_LOAD = int.from_bytes(b"load", "little")
CLEAR_FAULT_VALUE = 1

# CiA 301 7.2.8.3.2.1 (heartbeat): the NMT state byte.
NMT_STATES = {0x00: "BOOT_UP", 0x04: "STOPPED", 0x05: "OPERATIONAL", 0x7F: "PRE_OPERATIONAL"}
# CiA 301 7.2.8.3.1 (NMT node control): command specifiers.
NMT_COMMANDS = {1: "START", 2: "STOP", 128: "ENTER_PRE_OPERATIONAL", 129: "RESET_NODE",
                130: "RESET_COMMUNICATION"}

# CiA 301 7.2.4.3.17 (SDO abort transfer): the abort codes this server gives.
SDO_ABORT_CODES = {
    0x05040001: "COMMAND_SPECIFIER_UNKNOWN",
    0x06010001: "WRITE_ONLY",
    0x06010002: "READ_ONLY",
    0x06020000: "OBJECT_DOES_NOT_EXIST",
    0x06040043: "PARAMETER_INCOMPATIBLE",
    0x06060000: "HARDWARE_ERROR",
    0x06070010: "LENGTH_MISMATCH",
    0x06090011: "SUBINDEX_DOES_NOT_EXIST",
    0x06090030: "VALUE_OUT_OF_RANGE",
    0x08000020: "CANNOT_STORE",
    0x08000022: "WRONG_DEVICE_STATE",
}
# CiA 301 7.2.7.3.1 table 21 (emergency error codes) and 7.5.2.2 (error register bits).
EMCY_ERROR_CODES = {
    0x0000: "ERROR_RESET",
    0x1000: "GENERIC_ERROR",
    0x2300: "CURRENT_OUTPUT_SIDE",
    0x4200: "DEVICE_TEMPERATURE",
    0x7300: "SENSOR",              # CiA 402 table of error codes (7300h sensor)
    0x8250: "RPDO_TIMEOUT",
    0x9000: "EXTERNAL_ERROR",
}
EMCY_GENERIC_ERROR = 0x1000
ERROR_REGISTER_GENERIC, ERROR_REGISTER_CURRENT, ERROR_REGISTER_TEMPERATURE = 0x01, 0x02, 0x08
ERROR_REGISTER_COMMUNICATION, ERROR_REGISTER_MANUFACTURER = 0x10, 0x80
# Status fault flag -> (EMCY error code, error register bits besides the generic one).
FAULT_EMCY = {
    "Fault_Watchdog": (0x8250, ERROR_REGISTER_COMMUNICATION),
    "Fault_EStop": (0x9000, ERROR_REGISTER_MANUFACTURER),
    "Fault_Overcurrent": (0x2300, ERROR_REGISTER_CURRENT),
    "Fault_Thermal": (0x4200, ERROR_REGISTER_TEMPERATURE),
    "Fault_PotRail": (0x7300, ERROR_REGISTER_MANUFACTURER),
    "Fault_PotStuck": (0x7300, ERROR_REGISTER_MANUFACTURER),
}


# The firmware's reason for a refusal (Counters.LastConfigResult, dbc/build_robot_dbc.py
# CONFIG_RESULTS) -> the SDO abort code that answers it.
RESULT_ABORT = {
    "UNKNOWN_PARAMETER": 0x06020000, "BAD_CHANNEL": 0x06090011, "OUT_OF_RANGE": 0x06090030,
    "NOT_A_NUMBER": 0x06090030, "INCONSISTENT": 0x06040043, "BAD_COMMAND": 0x05040001,
    "WRONG_STATE": 0x08000022, "EEPROM_ERROR": 0x06060000,
    "SAFETY_PRE_OPERATIONAL_ONLY": 0x08000022, "BAD_SIZE": 0x06070010, "READ_ONLY": 0x06010002,
    "WRITE_ONLY": 0x06010001, "BAD_SIGNATURE": 0x08000020,
}


def index_names() -> dict[int, str]:
    """Every object's index -> name (the DBC's SDO Index value table)."""
    return {**SYSTEM_OBJECTS, **{p.index: p.name for p in CONFIG_PARAMETERS}}


_REAL32, _UNSIGNED32 = struct.Struct("<f"), struct.Struct("<I")


def real32_bits(value: float) -> int:
    """A REAL32 object's value as the 32 data bits an expedited SDO carries (IEEE 754 single)."""
    return _UNSIGNED32.unpack(_REAL32.pack(value))[0]


def real32_value(bits: int) -> float:
    """The REAL32 value of 32 data bits."""
    return _REAL32.unpack(_UNSIGNED32.pack(bits & 0xFFFFFFFF))[0]
