"""The MCUs' EDS files (CiA 306): each node's CANopen object dictionary, from ``dbc/objects.py``
and the node plan of ``dbc/build_robot_dbc.py``, written with the canopen package's exporter into
``dbc/eds/<node>.eds`` for any CANopen tool. It lives in the bench because the canopen package
brings python-can with it; ``dbc`` itself stays cantools-only. A test checks that the committed
files equal this output: after an object-dictionary change run ``python -m hil.canopen_eds``.
"""
from __future__ import annotations

import io
import sys
from pathlib import Path

from canopen import objectdictionary as od
from canopen.objectdictionary import eds

from dbc import build_robot_dbc, objects

EDS_DIR = Path(build_robot_dbc.__file__).with_name("eds")
# The EDS files' FileInfo dates (CiA 306 asks for them): the object dictionary's revision, fixed
# so that the generator's output is the committed file, byte for byte.
EDS_FILE_INFO = {"CreationDate": "12-16-2026", "CreationTime": "12:00PM", "ModificationDate": "12-16-2026",
                 "ModificationTime": "12:00PM", "EdsVersion": "4.2", "FileVersion": "1", "FileRevision": "1"}


def object_dictionary(node: build_robot_dbc.NodeSpec):
    """The MCU's CANopen object dictionary (``dbc/objects.py``) as a ``canopen.ObjectDictionary``:
    the communication objects, the configuration parameters (an array over the node's channels,
    one per joint of its pairs) and CLEAR_FAULT."""
    channels = sum(len(pair) for pair in node.pairs)

    def var(name, index, subindex, data_type, access, default=None, lo=None, hi=None, unit="", text=""):
        v = od.ODVariable(name, index, subindex)
        v.data_type, v.access_type, v.unit, v.description = data_type, access, unit, text
        v.default, v.min, v.max = default, lo, hi
        return v

    d = od.ObjectDictionary()
    d.device_information.vendor_name = "biped-hil"
    d.device_information.product_name = node.dbc_name
    d.device_information.allowed_baudrates = {1_000_000}
    d.comments = (f"{node.dbc_name}, node id {node.node_id}: written by hil/canopen_eds.py "
                  f"from dbc/objects.py, beside robot.dbc")
    d.add_object(var("DEVICE_TYPE", objects.DEVICE_TYPE, 0, od.UNSIGNED32, "ro", 0))
    d.add_object(var("ERROR_REGISTER", objects.ERROR_REGISTER, 0, od.UNSIGNED8, "ro", 0))
    for index, name, signature in ((objects.STORE_PARAMETERS, "SAVE_ALL_PARAMETERS", "save"),
                                   (objects.RESTORE_DEFAULTS, "RESTORE_ALL_DEFAULT_PARAMETERS", "load")):
        rec = od.ODRecord(objects.SYSTEM_OBJECTS[index], index)
        rec.add_member(var("HIGHEST_SUBINDEX", index, 0, od.UNSIGNED8, "ro", 1))
        rec.add_member(var(name, index, 1, od.UNSIGNED32, "rw", 1, text=f'write "{signature}"'))
        d.add_object(rec)
    d.add_object(var("COB_ID_EMCY", objects.COB_ID_EMCY, 0, od.UNSIGNED32, "ro", 0x080 + node.node_id))
    d.add_object(var("PRODUCER_HEARTBEAT_TIME", objects.PRODUCER_HEARTBEAT_TIME, 0, od.UNSIGNED16, "rw",
                     build_robot_dbc.profile_cycle_ms(build_robot_dbc.DEFAULT_PROFILE, f"{node.short}_Heartbeat", "Heartbeat") or 0, unit="ms"))
    rec = od.ODRecord("IDENTITY", objects.IDENTITY)
    rec.add_member(var("HIGHEST_SUBINDEX", objects.IDENTITY, 0, od.UNSIGNED8, "ro", 1))
    rec.add_member(var("VENDOR_ID", objects.IDENTITY, 1, od.UNSIGNED32, "ro", 0))
    d.add_object(rec)
    for p in objects.CONFIG_PARAMETERS:
        if not p.per_channel:
            d.add_object(var(p.name, p.index, 0, od.REAL32, "rw", None, p.minimum, p.maximum, p.unit))
            continue
        arr = od.ODArray(p.name, p.index)
        arr.add_member(var("NUMBER_OF_CHANNELS", p.index, 0, od.UNSIGNED8, "ro", channels))
        for c in range(channels):
            arr.add_member(var(f"{p.name}_CHANNEL_{c}", p.index, c + 1, od.REAL32, "rw", None,
                               p.minimum, p.maximum, p.unit))
        d.add_object(arr)
    d.add_object(var("CLEAR_FAULT", objects.CLEAR_FAULT, 0, od.UNSIGNED8, "wo", None,
                     objects.CLEAR_FAULT_VALUE, objects.CLEAR_FAULT_VALUE,
                     text="write 1: FAULT -> PRE_OPERATIONAL, Warn_EepromError acknowledged"))
    return d


def render_eds(node: build_robot_dbc.NodeSpec) -> str:
    """The EDS text of ``node``'s object dictionary (canopen's exporter, CiA 306)."""
    out = io.StringIO()
    eds.export_eds(object_dictionary(node), out, dict(EDS_FILE_INFO, FileName=f"{node.dbc_name}.eds"))
    return out.getvalue()


def main(argv: list[str] | None = None) -> int:
    import argparse
    argparse.ArgumentParser(prog="python -m hil.canopen_eds",
                            description=f"write {EDS_DIR.name}/<node>.eds beside robot.dbc").parse_args(argv)
    EDS_DIR.mkdir(exist_ok=True)
    for node in build_robot_dbc.NODES:
        path = EDS_DIR / f"{node.dbc_name}.eds"
        path.write_text(render_eds(node), encoding="ascii")
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
