"""The firmware's C codec, generated from robot.dbc by ``cantools generate_c_source``, and the
Python codec (``dbc.codec``) agree byte for byte on every message.

One compile (``cc -std=c99 -Wall -Wextra -Werror``) of the generated ``robot.c`` and a small driver
generated here from the DBC; one run of the driver over every case. Per message and multiplexer
value: random in-range raw values -> C ``<msg>_pack`` and the Python packer must give the same
bytes; C ``<msg>_unpack`` + ``<signal>_decode`` of those bytes must give the values the Python
unpacker gives. Random frames are unpacked by both as well. Buffers hold 64 bytes, the longest
CAN FD frame (the FD Setpoints/JointStates messages are 12..48).
"""
from __future__ import annotations

import math
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

import dbc
from dbc.codec import Codec

CASES_PER_VARIANT = 200
RANDOM_FRAMES_PER_VARIANT = 100
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH")


def _snake(name: str) -> str:
    from cantools.database.can.c_source import camel_to_snake_case   # the generator's own naming
    return camel_to_snake_case(name)


def _driver(codec: Codec, messages: list[str]) -> str:
    """C source: reads 'P k raw...' (pack these raw values of message k, then unpack the result)
    or 'U k hex' (unpack this frame) per line, prints the frame hex and every signal's raw value
    (float signals: IEEE bits) and decoded value."""
    out = ["#include <stdio.h>", "#include <stdint.h>", "#include <string.h>", '#include "robot.h"', "",
           "static void hex(const uint8_t *b, int n) { for (int i = 0; i < n; i++) printf(\"%02x\", b[i]); }",
           "static int unhex(const char *s, uint8_t *b) { int n = 0; unsigned v;",
           "    while (sscanf(s + 2 * n, \"%2x\", &v) == 1) { b[n++] = (uint8_t)v; } return n; }", ""]
    for k, name in enumerate(messages):
        mc, m = codec[name], _snake(name)
        sigs = list(mc.signals.values())
        out.append(f"static void run_{k}(int pack, const long long *raw, const uint8_t *frame, int n) {{")
        out.append(f"    struct robot_{m}_t s, u; uint8_t buf[64]; memset(&s, 0, sizeof s); memset(&u, 0, sizeof u);")
        out.append("    memset(buf, 0, sizeof buf);")
        fills, prints = [], []
        for i, s in enumerate(sigs):     # float signals travel as their IEEE bits
            f = _snake(s.name)
            fills.append(f"{{ uint32_t b = (uint32_t)raw[{i}]; memcpy(&s.{f}, &b, sizeof b); }}" if s.is_float
                         else f"s.{f} = raw[{i}];")
            prints.append(f"{{ uint32_t b; memcpy(&b, &u.{f}, sizeof b); printf(\" %lu\", (unsigned long)b); }}"
                          if s.is_float else f"printf(\" %lld\", (long long)u.{f});")
            prints.append(f"printf(\" %.17g\", robot_{m}_{f}_decode(u.{f}));")
        out.append("    if (pack) {")
        out += [f"        {line}" for line in fills]
        out.append(f"        n = robot_{m}_pack(buf, &s, sizeof buf);")
        out.append("    } else { memcpy(buf, frame, (size_t)n); }")
        out.append("    if (n < 0) { printf(\"ERR\\n\"); return; }")
        out.append("    hex(buf, n);")
        out.append(f"    if (robot_{m}_unpack(&u, buf, (size_t)n) != 0) {{ printf(\" ERR\\n\"); return; }}")
        out += [f"    {line}" for line in prints]
        out.append("    printf(\"\\n\");")
        out.append("}")
    out.append("int main(void) {")
    out.append("    char line[4096];")
    out.append("    while (fgets(line, sizeof line, stdin)) {")
    out.append("        char kind; int k, used, pos; long long raw[64]; uint8_t frame[64]; int n = 0;")
    out.append("        if (sscanf(line, \" %c %d%n\", &kind, &k, &pos) != 2) continue;")
    out.append("        if (kind == 'P') { while (n < 64 && sscanf(line + pos, \" %lld%n\", &raw[n], &used) == 1) { pos += used; n++; } }")
    out.append("        else { while (line[pos] == ' ') pos++; n = unhex(line + pos, frame); }")
    out.append("        switch (k) {")
    for k in range(len(messages)):
        out.append(f"        case {k}: run_{k}(kind == 'P', raw, frame, n); break;")
    out.append("        default: printf(\"ERR\\n\");")
    out.append("        }")
    out.append("    }")
    out.append("    return 0;")
    out.append("}")
    return "\n".join(out) + "\n"


def _raw_range(s):
    lo = max(s.raw_min, math.ceil((s.minimum - s.offset) / s.scale - 1e-9))
    hi = min(s.raw_max, math.floor((s.maximum - s.offset) / s.scale + 1e-9))
    return lo, hi


def _cases(codec: Codec, messages: list[str], rng: np.random.Generator):
    """(line for the driver, message, multiplexer value, raw values by signal or None, frame)."""
    cases = []
    for k, name in enumerate(messages):
        mc = codec[name]
        for mux in mc.mux_values() or [None]:
            present = set(mc.signal_names(mux))
            for _ in range(CASES_PER_VARIANT):
                raw = {}
                for s in mc.signals.values():
                    if s.name not in present:
                        raw[s.name] = 0
                    elif s.is_multiplexer:
                        raw[s.name] = mux
                    elif s.is_float:
                        value = float(np.float32(rng.uniform(s.minimum, s.maximum)))
                        raw[s.name] = struct.unpack("<I", struct.pack("<f", value))[0]
                    else:
                        lo, hi = _raw_range(s)
                        raw[s.name] = int(rng.integers(lo, hi, endpoint=True))
                line = f"P {k} " + " ".join(str(raw[n]) for n in mc.signals)
                cases.append((line, name, mux, raw, None))
            for _ in range(RANDOM_FRAMES_PER_VARIANT):
                frame = bytearray(rng.integers(0, 256, mc.length, dtype=np.uint8).tobytes())
                if mux is not None:
                    m = mc.signal(mc.multiplexer)
                    bits = int.from_bytes(frame, "little") & ~(((1 << m.length) - 1) << m.start) | (mux << m.start)
                    frame = bytearray(bits.to_bytes(mc.length, "little"))
                cases.append((f"U {k} {bytes(frame).hex()}", name, mux, None, bytes(frame)))
    return cases


def _python_frame(mc, mux, raw: dict) -> bytes:
    """The Python codec's frame for these raw values, packed from their physical values."""
    fields = [n for n in mc.signal_names(mux) if n != mc.multiplexer]
    values = []
    for n in fields:
        s = mc.signal(n)
        if s.is_float:
            values.append(struct.unpack("<f", struct.pack("<I", raw[n]))[0])
        else:
            values.append(raw[n] * s.scale + s.offset if not s.is_integer else raw[n])
    return mc.packer(fields, mux=mux)(*values)


@pytest.fixture(scope="module")
def c_driver(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("c_codec")
    gen = subprocess.run([sys.executable, "-m", "cantools", "generate_c_source", str(dbc.DEFAULT_DBC_PATH),
                          "-o", str(tmp)], capture_output=True, text=True)
    assert gen.returncode == 0, gen.stderr
    codec = Codec.of(dbc.load())
    messages = list(codec.names())
    (tmp / "driver.c").write_text(_driver(codec, messages))
    build = subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "robot.c", "driver.c",
                            "-o", "driver"], cwd=tmp, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return tmp / "driver", codec, messages


def test_c_pack_and_unpack_agree_with_the_python_codec(c_driver):
    driver, codec, messages = c_driver
    cases = _cases(codec, messages, np.random.default_rng(20021))
    run = subprocess.run([str(driver)], input="\n".join(c[0] for c in cases) + "\n",
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == len(cases)
    checked = set()
    for (line, name, mux, raw, frame), got in zip(cases, lines):
        mc = codec[name]
        hex_c, *rest = got.split()
        assert "ERR" not in rest, (line, got)
        c_raw = [int(v) for v in rest[0::2]]
        c_value = [float(v) for v in rest[1::2]]
        c_frame = bytes.fromhex(hex_c)
        if raw is not None:
            assert c_frame == _python_frame(mc, mux, raw), (name, mux, raw)
            assert c_raw == [raw[n] for n in mc.signals], (name, mux)
        else:
            assert c_frame == frame
        names = mc.signal_names(mux)
        py_values = mc.unpacker(names)(c_frame)
        by_name = dict(zip(mc.signals, zip(c_raw, c_value)))
        for n, v in zip(names, py_values):
            cv = by_name[n][1]
            assert cv == v or (math.isnan(cv) and math.isnan(v)), (name, mux, n, cv, v)
        checked.add((name, mux))
    assert checked == {(n, m) for n in messages for m in (codec[n].mux_values() or [None])}
