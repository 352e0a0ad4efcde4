"""The protocol has one home, the DBC: no frame layout or value table is written down elsewhere.

Two checks: (1) a scan of the project's source (everything but ``dbc/`` and ``tests/``) for a
``struct`` format that is a DBC message's compiled layout and for literal copies of a DBC value
table (a dict literal, a tuple assignment ``A_X, A_Y = 1, 2`` or an enum class body whose names and
values repeat at least two entries of one table and contradict none); (2) the firmware's own
constants that still carry table values (its frame handler is ``mcu_emulator/firmware.py``, listed
in ``ALLOWED`` below until it imports them) are checked equal to the DBC's.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import dbc
from dbc.codec import Codec

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("hil", "mcu_emulator", "sim", "pdu_model", "benchmarks")
# Files whose value-table copies are known and checked against the DBC in this file instead.
ALLOWED: set[str] = set()
STRUCT_CALLS = {"Struct", "pack", "unpack", "unpack_from", "pack_into", "iter_unpack", "calcsize"}

CODEC = Codec.of(dbc.load())


def _message_formats() -> set[str]:
    """Every message's (and multiplexer value's) compiled struct format, byte order stripped;
    one-code formats ("I", "f") are too generic to count."""
    out = set()
    for name in CODEC.names():
        mc = CODEC[name]
        for mux in mc.mux_values() or [None]:
            fields = [n for n in mc.signal_names(mux) if n != mc.multiplexer]
            try:
                fmt = mc.struct_format(fields + ([mc.multiplexer] if mux is not None else []))
            except ValueError:
                continue
            for variant in (fmt, fmt.rstrip("x")):
                body = variant.lstrip("<>=!@")
                if len(body) >= 2:
                    out.add(body)
    return out


def _tables() -> list[dict[str, int]]:
    tables = []
    for name in CODEC.names():
        for s in CODEC[name].signals.values():
            if len(s.choices) >= 2:
                table = {v: k for k, v in s.choices.items()}
                if table not in tables:
                    tables.append(table)
    return tables


def _name_matches(name: str, table: dict[str, int]) -> str | None:
    for choice in table:
        if name == choice or name.endswith("_" + choice):
            return choice
    return None


def _copies_of_tables(pairs: list[tuple[str, object]], tables) -> bool:
    """True when (name, value) pairs repeat >= 2 entries of one table and contradict none."""
    for table in tables:
        same = wrong = 0
        for name, value in pairs:
            choice = _name_matches(name, table)
            if choice is None:
                continue
            if value == table[choice]:
                same += 1
            else:
                wrong += 1
        if same >= 2 and not wrong:
            return True
    return False


def _findings(path: Path, formats: set[str], tables) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            func = node.func
            attr = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if attr in STRUCT_CALLS and node.args[0].value.lstrip("<>=!@") in formats:
                found.append(f"{path}:{node.lineno}: struct format {node.args[0].value!r} is a DBC message layout")
        elif isinstance(node, ast.Dict) and node.keys and all(isinstance(k, ast.Constant) for k in node.keys) \
                and all(isinstance(v, ast.Constant) for v in node.values):
            items = [(k.value, v.value) for k, v in zip(node.keys, node.values)]
            pairs = [(v, k) for k, v in items if isinstance(k, int) and isinstance(v, str)]
            pairs += [(k, v) for k, v in items if isinstance(k, str) and isinstance(v, int)]
            if _copies_of_tables(pairs, tables):
                found.append(f"{path}:{node.lineno}: dict literal copies a DBC value table")
        elif isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Tuple) \
                and isinstance(node.value, ast.Tuple):
            names = [t.id if isinstance(t, ast.Name) else None for t in node.targets[0].elts]
            values = [v.value if isinstance(v, ast.Constant) else None for v in node.value.elts]
            if _copies_of_tables([(n, v) for n, v in zip(names, values) if n and v is not None], tables):
                found.append(f"{path}:{node.lineno}: tuple assignment copies a DBC value table")
        elif isinstance(node, ast.ClassDef):
            pairs = [(s.targets[0].id, s.value.value) for s in node.body
                     if isinstance(s, ast.Assign) and len(s.targets) == 1 and isinstance(s.targets[0], ast.Name)
                     and isinstance(s.value, ast.Constant)]
            if _copies_of_tables(pairs, tables):
                found.append(f"{path}:{node.lineno}: class {node.name} copies a DBC value table")
    return sorted(found, key=lambda f: int(f.split(":")[1]))


def scan(root: Path) -> list[str]:
    formats, tables = _message_formats(), _tables()
    found = []
    for top in SCANNED:
        for path in sorted((root / top).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel not in ALLOWED:
                found += [f.replace(str(path), rel) for f in _findings(path, formats, tables)]
    return found


def test_no_frame_layout_or_value_table_outside_the_dbc():
    assert scan(ROOT) == []


def test_the_scan_finds_a_hand_written_layout_and_table(tmp_path):
    pkg = tmp_path / "hil"
    pkg.mkdir()
    (pkg / "copy.py").write_text(
        "import struct\nCORNERS = struct.Struct('<hhhh')\n"
        "NAMES = {0: 'BOOT', 1: 'PRE_OPERATIONAL', 2: 'OPERATIONAL', 3: 'FAULT'}\n"
        "MODE_OFF, MODE_DUTY = 0, 1\n"
        "class Event:\n    START = 1\n    STOP = 2\n    ENTER_PRE_OPERATIONAL = 3\n")   # not the NMT table
    found = scan(tmp_path)
    assert [f.split(": ", 1)[1] for f in found] == [
        "struct format '<hhhh' is a DBC message layout", "dict literal copies a DBC value table",
        "tuple assignment copies a DBC value table"]


def test_firmware_constants_equal_the_dbc_tables():
    from mcu_emulator import firmware as fw
    from mcu_emulator import protocol as p
    assert {k: getattr(fw, f"MODE_{k}") for k in p.MODES} == p.MODES
    assert {e.name: c for c, e in fw.NMT_EVENTS.items()} == p.NMT_COMMANDS
    results = {"OK": fw.RESULT_OK, "UNKNOWN_PARAMETER": fw.RESULT_UNKNOWN, "BAD_CHANNEL": fw.RESULT_BAD_CHANNEL,
               "BAD_COMMAND": fw.RESULT_BAD_COMMAND, "WRONG_STATE": fw.RESULT_WRONG_STATE,
               "EEPROM_ERROR": fw.RESULT_EEPROM, "SAFETY_PRE_OPERATIONAL_ONLY": fw.RESULT_SAFETY_PRE_OPERATIONAL_ONLY}
    assert results == {k: p.CONFIG_RESULTS[k] for k in results}
    bits = {"Fault_Watchdog": fw.FAULT_WATCHDOG, "Fault_EStop": fw.FAULT_ESTOP,
            "Fault_Overcurrent": fw.FAULT_OVERCURRENT, "Fault_Thermal": fw.FAULT_THERMAL,
            "Fault_PotRail": fw.FAULT_POT_RAIL, "Fault_PotStuck": fw.FAULT_POT_STUCK,
            "Warn_Derating": fw.WARN_DERATING, "Warn_ThermalFlag": fw.WARN_THERMAL_FLAG,
            "Warn_SoftLimit": fw.WARN_SOFT_LIMIT, "Warn_CanErrorPassive": fw.WARN_CAN_ERROR_PASSIVE,
            "Event_SetpointClamped": fw.EVENT_CLAMPED, "Event_MalformedFrame": fw.EVENT_MALFORMED,
            "Event_ConfigRejected": fw.EVENT_CONFIG_REJECTED, "Warn_EepromError": fw.WARN_EEPROM_ERROR,
            "Event_TxOverflow": fw.EVENT_TX_OVERFLOW, "Event_BusOff": fw.EVENT_BUS_OFF}
    assert bits == {name: 1 << i for i, name in enumerate(p.STATUS_FLAGS)}


@pytest.mark.parametrize("name", ["State", "Parameter"])
def test_state_and_parameter_tables_are_the_dbcs(name):
    from mcu_emulator import PARAMETERS, State
    if name == "State":
        assert {s.name: s.value for s in State} == CODEC.choices("State")
    else:
        # the configuration objects of the SDO Index table: 2000h + the parameter's number
        from dbc.objects import PARAMETER_BASE_INDEX
        objects = {k: v for k, v in CODEC.choices("Index", "LeftLeg_SdoRequest").items()
                   if PARAMETER_BASE_INDEX <= v < PARAMETER_BASE_INDEX + 0x100}
        assert {p.name: PARAMETER_BASE_INDEX + i for i, p in PARAMETERS.items()} == objects
