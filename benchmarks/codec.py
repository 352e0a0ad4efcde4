"""Per-frame cost of the DBC codec (``dbc.codec``) against the hand-written struct code it replaced.

The hand-written packers are the firmware's ``mcu_emulator/protocol.py`` and the Brain's frame code
in ``hil/brain/runtime.py`` as they were at commit 049607c, read from git history (``git show``) and
run side by side with today's in one process; cantools' own ``Message.encode``/``decode`` are timed
as well. Each case checks first that both give the same bytes (or values).

    python benchmarks/codec.py [--repeat 7] [--number 20000] [--json]

Prints per case: ns per call for the hand code, the codec and cantools, and codec / hand.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import timeit
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BASE = "049607c"


def _module_at(commit: str, path: str, name: str) -> types.ModuleType:
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{path}"], check=True,
                            capture_output=True, text=True).stdout
    module = types.ModuleType(name)
    module.__file__ = f"{commit}:{path}"
    sys.modules[name] = module          # dataclasses look their module up while the class is built
    exec(compile(source, module.__file__, "exec"), module.__dict__)
    return module


class _Controller:
    n_inputs = 6

    def reset(self, n):
        pass


def cases():
    import dbc
    from dbc.codec import Codec
    from hil.brain import runtime as new_runtime
    from mcu_emulator import protocol as new

    old = _module_at(BASE, "mcu_emulator/protocol.py", "_hand_protocol")
    old_runtime = _module_at(BASE, "hil/brain/runtime.py", "_hand_runtime")
    db = dbc.load()
    codec = Codec.of(db)
    old_brain = old_runtime.PostureBrain(None, _Controller(), db, lambda: 0.0)
    new_brain = new_runtime.PostureBrain(None, _Controller(), db, lambda: 0.0)

    angles, vels, amps = [12.34, -56.7], [101.5, -33.0], [1.25, -2.4]
    forces = [101.3, 55.2, -3.1, 240.0]
    js_msg, corners_msg = db.get_message_by_name("LeftLeg_JointState0"), db.get_message_by_name("LeftFoot_Corners")
    setpoint_msg = db.get_message_by_name("LeftLeg_Setpoint0")
    js_values = dict(zip([s.name for s in js_msg.signals], [12.35, 101.5, 1.25, -56.7, -33.0, -2.4]))
    corners_data = new.pack_corners(forces)
    js_data = new.pack_joint_state(angles, vels, amps)
    old_ankle = old_brain._ankle_fields

    def old_ankles(data):
        bits = int.from_bytes(data, "little")
        return [f.value(bits) for f in old_ankle]

    def new_corners(data, unpack=new_brain._unpack_corners, n=new_brain._corners_length):
        return unpack(data) if len(data) == n else None

    rows = [
        ("firmware JointState pack (2 joints)", lambda: old.pack_joint_state(angles, vels, amps),
         lambda: new.pack_joint_state(angles, vels, amps), lambda: js_msg.encode(js_values)),
        ("firmware Corners pack", lambda: old.pack_corners(forces), lambda: new.pack_corners(forces),
         lambda: corners_msg.encode(dict(zip([s.name for s in corners_msg.signals], forces)))),
        ("firmware Wrench pack", lambda: old.pack_wrench(400.0, 3.2, -1.1),
         lambda: new.pack_wrench(400.0, 3.2, -1.1), None),
        ("firmware Status pack", lambda: old.pack_status(2, 7, 0x1041, 31.6, 3, 0, 0x0002),
         lambda: new.pack_status(2, 7, 0x1041, 31.6, 3, 0, 0x0002), None),
        ("firmware Counters pack", lambda: old.pack_counters(3, 70000, 1, 2, 3),
         lambda: new.pack_counters(3, 70000, 1, 2, 3), None),
        # (ConfigResponse is gone: configuration travels as CiA 301 SDO; its answer has no hand-written ancestor)
        ("Brain Corners unpack", lambda: old_brain._decode_corners(corners_data),
         lambda: new_corners(corners_data), lambda: corners_msg.decode(corners_data)),
        ("Brain Setpoint pack (TORQUE)", lambda: old_brain._encode_setpoint(12.5, -70.0),
         lambda: new_brain._pack_setpoint(12.5, -70.0),
         lambda: setpoint_msg.encode({"Mode": 3, "AnklePitch_Torque": 12.5, "AnkleRoll_Torque": -60.0})),
        ("Brain JointState ankles unpack", lambda: old_ankles(js_data),
         lambda: new_brain._unpack_ankles(js_data), lambda: js_msg.decode(js_data)),
    ]
    for name, hand, ours, _ in rows:
        a, b = hand(), ours()
        if isinstance(a, (bytes, bytearray)):
            assert bytes(a) == bytes(b), name
        else:
            assert list(a) == list(b), name
    assert codec is not None
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--number", type=int, default=20000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    results = []
    for name, hand, ours, reference in cases():
        best = {"hand": float("inf"), "codec": float("inf"), "cantools": float("inf")}
        for _ in range(args.repeat):          # interleaved: a busy moment hits every variant alike
            for key, fn in (("hand", hand), ("codec", ours), ("cantools", reference)):
                if fn is None:
                    continue
                t = timeit.timeit(fn, number=args.number if key != "cantools" else max(1, args.number // 20))
                n = args.number if key != "cantools" else max(1, args.number // 20)
                best[key] = min(best[key], t / n * 1e9)
        row = {"case": name, "hand_ns": best["hand"], "codec_ns": best["codec"],
               "cantools_ns": best["cantools"] if reference is not None else None,
               "codec_over_hand": best["codec"] / best["hand"]}
        results.append(row)
    if args.json:
        print(json.dumps(results, indent=1))
        return 0
    print(f"{'case':<36} {'hand ns':>9} {'codec ns':>9} {'cantools ns':>12} {'codec/hand':>11}")
    for r in results:
        ct = f"{r['cantools_ns']:12.0f}" if r["cantools_ns"] is not None else f"{'-':>12}"
        print(f"{r['case']:<36} {r['hand_ns']:9.0f} {r['codec_ns']:9.0f} {ct} {r['codec_over_hand']:11.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
