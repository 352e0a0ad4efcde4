"""``dbc.codec`` agrees with cantools' own encode/decode on every message of robot.dbc."""
import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

import dbc
from dbc.codec import Codec, Span

DB = dbc.load()
CODEC = Codec.of(DB)
VARIANTS = [(m.name, mux) for m in DB.messages for mux in (CODEC[m.name].mux_values() or [None])]


def _raw_bounds(s):
    lo = max(s.raw_min, math.ceil((s.minimum - s.offset) / s.scale - 1e-9))
    hi = min(s.raw_max, math.floor((s.maximum - s.offset) / s.scale + 1e-9))
    return lo, hi


def _value(s, on_grid: bool):
    """In-range values of a signal: a raw step (exactly representable) or any float in [min, max]."""
    if s.is_float:
        return st.floats(s.minimum, s.maximum, width=s.length)
    lo, hi = _raw_bounds(s)
    grid = st.integers(lo, hi).map(lambda r: r * s.scale + s.offset if not s.is_integer else int(r))
    if on_grid or s.is_integer:
        return grid
    return st.floats(lo * s.scale + s.offset, hi * s.scale + s.offset)


def _fields(name, mux):
    mc = CODEC[name]
    return mc, [n for n in mc.signal_names(mux) if n != mc.multiplexer]


def _cantools(name, mux, fields, values):
    signals = dict(zip(fields, values))
    if mux is not None:
        signals[CODEC[name].multiplexer] = mux
    return DB.get_message_by_name(name).encode(signals, strict=True)


@pytest.mark.parametrize("name, mux", VARIANTS, ids=[f"{n}-{m}" for n, m in VARIANTS])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_pack_and_unpack_agree_with_cantools(name, mux, data):
    mc, fields = _fields(name, mux)
    on_grid = data.draw(st.booleans(), label="on_grid")
    values = [data.draw(_value(mc.signal(f), on_grid), label=f) for f in fields]
    packed = mc.packer(fields, mux=mux)(*values)
    assert packed == _cantools(name, mux, fields, values)
    names = mc.signal_names(mux)
    decoded = DB.get_message_by_name(name).decode(packed, decode_choices=False)
    unpacked = mc.unpacker(names)(packed)
    assert unpacked == tuple(decoded[n] for n in names)
    assert [type(v) for v in unpacked] == [type(decoded[n]) for n in names]


@pytest.mark.parametrize("name, mux", VARIANTS, ids=[f"{n}-{m}" for n, m in VARIANTS])
@settings(max_examples=20, deadline=None)
@given(data=st.data())
def test_any_frame_unpacks_as_cantools_decodes_it(name, mux, data):
    mc = CODEC[name]
    frame = bytearray(data.draw(st.binary(min_size=mc.length, max_size=mc.length)))
    if mux is not None:       # the multiplexer selects which signals cantools decodes
        m = mc.signal(mc.multiplexer)
        raw = int.from_bytes(frame, "little") & ~(((1 << m.length) - 1) << m.start) | (mux << m.start)
        frame = bytearray(raw.to_bytes(mc.length, "little"))
    names = mc.signal_names(mux)
    decoded = DB.get_message_by_name(name).decode(bytes(frame), decode_choices=False, allow_truncated=False)
    got = mc.unpacker(names)(bytes(frame))
    for n, v in zip(names, got):
        ref = decoded[n]
        assert v == ref or (isinstance(v, float) and math.isnan(v) and math.isnan(ref)), n


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
def test_out_of_range_values_saturate_at_the_bit_field(pos, vel, cur):
    mc = CODEC["LeftLeg_JointState0"]
    fields = ["AnklePitch_Position", "AnklePitch_Velocity", "AnklePitch_Current"]
    got = mc.unpacker(fields)(mc.packer(fields)(pos, vel, cur))
    for f, v, out in zip(fields, (pos, vel, cur), got):
        s = mc.signal(f)
        lo, hi = s.raw_min * s.scale, s.raw_max * s.scale
        assert lo <= out <= hi
        if lo <= v <= hi:
            assert abs(out - v) <= s.scale / 2 + 1e-9


def test_limit_saturates_to_the_dbc_range_and_check_raises():
    mc = CODEC["LeftLeg_Setpoint0"]
    fields = ("AnklePitch_Torque", "AnkleRoll_Torque")
    clamped = mc.packer(fields, mux=3, limit=True)(75.0, -61.0)
    assert clamped == _cantools("LeftLeg_Setpoint0", 3, fields, [60.0, -60.0])
    with pytest.raises(ValueError, match=r"AnklePitch_Torque: 75.0 outside \[-60, 60\]"):
        mc.packer(fields, mux=3, check=True)(75.0, 0.0)
    with pytest.raises(ValueError, match="multiplexed; give mux="):
        mc.packer(fields)
    with pytest.raises(ValueError, match="not in multiplexer value 2"):
        mc.packer(fields, mux=2)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, (1 << 15) - 1), st.integers(-1000, 1000), st.integers(0, 0x1FFFF))
def test_span_packs_adjacent_flags_as_one_mask_and_wrap_keeps_low_bits(flags, heartbeat, mask):
    mc = CODEC["LeftLeg_Status"]
    names = tuple(n for n in mc.signals if n.split("_")[0] in ("Fault", "Warn", "Event"))
    pack = mc.packer(("HeartbeatCounter", Span(names), "FaultedChannels"),
                     wrap=("HeartbeatCounter", "FaultedChannels"))
    decoded = DB.get_message_by_name("LeftLeg_Status").decode(pack(heartbeat, flags, mask), decode_choices=False)
    assert [decoded[n] for n in names] == [(flags >> i) & 1 for i in range(len(names))]
    assert decoded["HeartbeatCounter"] == heartbeat % 16 and decoded["FaultedChannels"] == mask & 0xFFFF
    assert mc.unpacker((Span(names),))(pack(heartbeat, flags, mask)) == (flags,)


def test_layouts_become_struct_formats():
    assert CODEC["LeftFoot_Corners"].struct_format() == "<hhhh"
    assert CODEC["LeftLeg_JointState0"].struct_format() == "<II"
    assert CODEC["LeftLeg_SdoRequest"].struct_format(
        ("SizeIndicated", "Expedited", "EmptyBytes", "Ccs", "Index", "SubIndex", "Data")) == "<BHBI"
    with pytest.raises(struct.error):
        CODEC["LeftFoot_Corners"].unpacker()(bytes(7))


def test_value_tables_come_from_the_dbc():
    assert CODEC.choices("Command", "Nmt")["RESET_COMMUNICATION"] == 130      # CiA 301
    assert CODEC.choices("Mode") == {"OFF": 0, "DUTY": 1, "POSITION": 2, "TORQUE": 3}
    with pytest.raises(ValueError, match="name the message"):
        CODEC.choices("Data")             # no message has a value table for it
