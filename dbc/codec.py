"""The robot's frame layouts, compiled once from the DBC into fast pack/unpack functions.

Every frame layout, scale, offset and value table that the firmware, the Brain, the bench and the
batched plant use comes from here, read from ``robot.dbc`` (or any DBC) through cantools. cantools'
own ``Message.encode``/``decode`` walk the signal list on every call; a firmware and a Brain that
pack thousands of frames per simulated second cannot afford that. So each packer/unpacker here is
Python source generated for one message and one field list, with the ``struct`` format, shifts,
masks, scales and saturation limits written in as constants, and compiled once.

    codec = dbc.codec.robot()                      # robot.dbc (or Codec.of(db))
    corners = codec["LeftFoot_Corners"]
    data = corners.packer()(f0, f1, f2, f3)        # physical values, DBC signal order -> bytes
    f0, f1, f2, f3 = corners.unpacker()(data)      # bytes (exactly the DLC) -> physical values
    status = codec["LeftLeg_Status"].packer(
        ("State", "HeartbeatCounter", Span(flag_names), "Temperature"), raw=("State", ...))

Packing (as cantools' encode): a physical value v becomes raw = round((v - offset) / scale), then
is saturated to the raw range of its bit field, never wrapped. ``raw=`` names fields passed as raw
integers (no scaling; saturated); ``wrap=`` names raw integer fields kept modulo their bit width
(sequence numbers, heartbeat counters, bit masks). ``limit=True`` saturates physical values to the DBC's
``[minimum|maximum]`` first; ``check=True`` raises ``ValueError`` for a value outside it.
A ``Span`` is a run of adjacent signals packed/unpacked as one unsigned raw integer (a bit mask of
one-bit flags: bit i is the i-th signal). Signals not among the fields are 0.
Multiplexed messages: ``packer(fields, mux=m)`` writes the multiplexer signal as the constant m;
an unpacker reads the fields it is given without looking at the multiplexer.

Unpacking (as cantools' decode without choices): raw * scale + offset; integer signals (scale 1,
offset 0 or integer scale/offset) give ints, IEEE float signals give floats. Data of another
length than the message raises ``struct.error``.

CAN FD messages (``VFrameFormat`` StandardCAN_FD, up to 64 bytes) compile as classic ones;
``is_fd`` and ``bitrate_switch`` (the ``CANFD_BRS`` attribute) say how the frame goes on the wire.

Only little-endian (Intel) signals are compiled (all of robot.dbc's); others raise ``ValueError``.
"""
from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

_INT_CODES = {(8, False): "B", (16, False): "H", (32, False): "I", (64, False): "Q",
              (8, True): "b", (16, True): "h", (32, True): "i", (64, True): "q"}
_FLOAT_CODES = {32: "f", 64: "d"}
_GROUP_CODES = {1: "B", 2: "H", 4: "I", 8: "Q"}


@dataclass(frozen=True)
class SignalLayout:
    """One signal as the codec packs it (read from a cantools signal)."""
    name: str
    start: int              # little-endian start bit (bit 0 = LSB of byte 0)
    length: int
    signed: bool
    is_float: bool          # IEEE float (SIG_VALTYPE_)
    scale: float
    offset: float
    minimum: float | None
    maximum: float | None
    choices: dict           # raw value -> name
    multiplexer_ids: tuple[int, ...] | None
    is_multiplexer: bool

    @classmethod
    def from_cantools(cls, signal) -> "SignalLayout":
        if signal.byte_order != "little_endian":
            raise ValueError(f"{signal.name}: only little-endian signals are compiled")
        return cls(signal.name, signal.start, signal.length, bool(signal.is_signed),
                   bool(signal.is_float), signal.scale, signal.offset, signal.minimum,
                   signal.maximum, {int(k): str(v) for k, v in (signal.choices or {}).items()},
                   tuple(signal.multiplexer_ids) if signal.multiplexer_ids else None,
                   bool(signal.is_multiplexer))

    @property
    def raw_min(self) -> int:
        return -(1 << (self.length - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        return (1 << (self.length - 1)) - 1 if self.signed else (1 << self.length) - 1

    @property
    def is_integer(self) -> bool:
        """Decodes to an int: not float, integer scale and offset (cantools' integer conversions)."""
        return (not self.is_float and float(self.scale).is_integer()
                and float(self.offset).is_integer())


@dataclass(frozen=True)
class Span:
    """Adjacent signals packed/unpacked as one unsigned raw integer (bit i = the i-th signal's
    lowest bit when all are one bit wide)."""
    names: tuple[str, ...]

    def __init__(self, names: Iterable[str]):
        object.__setattr__(self, "names", tuple(names))


@dataclass(frozen=True)
class _Item:
    """One bit field of a compiled frame: its bits and the Python expressions that fill/read it."""
    start: int
    length: int
    signed: bool
    is_float: bool
    pack_expr: str          # raw value (already saturated/masked), in terms of the packer's locals
    constant: int | None    # a known raw value (the multiplexer), or None


class MessageCodec:
    """One message's layout and its compiled packers/unpackers (cached per field list)."""

    def __init__(self, message) -> None:
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.is_extended: bool = bool(message.is_extended_frame)
        self.length: int = message.length
        self.cycle_time_ms = message.cycle_time
        # CAN FD (cantools reads VFrameFormat StandardCAN_FD/ExtendedCAN_FD as is_fd); BRS from the
        # CANFD_BRS attribute (Vector's convention, default "1"), which cantools keeps unread.
        self.is_fd: bool = bool(message.is_fd)
        self.bitrate_switch: bool = self.is_fd and _brs(message)
        self.signals: dict[str, SignalLayout] = {}
        self._errors: dict[str, str] = {}
        for s in message.signals:
            try:
                self.signals[s.name] = SignalLayout.from_cantools(s)
            except ValueError as exc:
                self._errors[s.name] = str(exc)
        muxes = [s.name for s in self.signals.values() if s.is_multiplexer]
        self.multiplexer: str | None = muxes[0] if muxes else None
        self._packers: dict = {}
        self._unpackers: dict = {}

    # ---------------------------------------------------------------- description
    def signal(self, name: str) -> SignalLayout:
        if name in self._errors:
            raise ValueError(f"{self.name}: {self._errors[name]}")
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"{self.name}: no signal {name!r}") from None

    def signal_names(self, mux: int | None = None) -> tuple[str, ...]:
        """The signals present in the frame, in DBC order: the non-multiplexed ones and, with
        ``mux``, those of that multiplexer value."""
        out = []
        for s in self.signals.values():
            if s.multiplexer_ids is None or (mux is not None and mux in s.multiplexer_ids):
                out.append(s.name)
        return tuple(out)

    def mux_values(self) -> tuple[int, ...]:
        """The multiplexer values that select signals (sorted)."""
        ids = {i for s in self.signals.values() for i in (s.multiplexer_ids or ())}
        return tuple(sorted(ids))

    def choices(self, signal: str) -> dict[str, int]:
        """The signal's value table: name -> raw value."""
        return {v: k for k, v in self.signal(signal).choices.items()}

    # ---------------------------------------------------------------- compiled functions
    def packer(self, fields: Sequence | None = None, *, raw: Iterable[str] = (), wrap: Iterable[str] = (),
               mux: int | None = None, limit: bool = False, check: bool = False) -> Callable[..., bytes]:
        """A function ``pack(*values) -> bytes`` over ``fields`` (default: every signal of the frame,
        or of multiplexer value ``mux`` without the multiplexer itself)."""
        if fields is None:
            fields = [n for n in self.signal_names(mux) if n != self.multiplexer]
        key = (tuple(fields), frozenset(raw), frozenset(wrap), mux, limit, check)
        fn = self._packers.get(key)
        if fn is None:
            fn = self._packers[key] = self._compile_packer(*key)
        return fn

    def unpacker(self, fields: Sequence | None = None, *, raw: Iterable[str] = (),
                 mux: int | None = None) -> Callable[[bytes], tuple]:
        """A function ``unpack(data) -> tuple`` of ``fields`` (default: every signal of the frame,
        or of multiplexer value ``mux``)."""
        if fields is None:
            fields = self.signal_names(mux)
        key = (tuple(fields), frozenset(raw))
        fn = self._unpackers.get(key)
        if fn is None:
            fn = self._unpackers[key] = self._compile_unpacker(*key)
        return fn

    def struct_format(self, fields: Sequence | None = None) -> str:
        """The ``struct`` format the compiled functions use for ``fields`` (bit fields that share
        bytes travel as one unsigned integer); ValueError if the frame is packed as one integer."""
        fields = self.signal_names() if fields is None else fields
        layout = self._layout([self._item(f, "", frozenset(), False, False)[0] for f in fields])
        if layout[0] is None:
            raise ValueError(f"{self.name}: these fields do not map to a struct format")
        return layout[0]

    # ---------------------------------------------------------------- code generation
    def _span_bits(self, span: Span) -> tuple[int, int]:
        sigs = sorted((self.signal(n) for n in span.names), key=lambda s: s.start)
        if not sigs:
            raise ValueError(f"{self.name}: empty Span")
        for a, b in zip(sigs, sigs[1:]):
            if a.start + a.length != b.start:
                raise ValueError(f"{self.name}: Span signals {a.name!r} and {b.name!r} are not adjacent")
        if [s.name for s in sigs] != list(span.names):
            raise ValueError(f"{self.name}: Span signals must be given in bit order")
        return sigs[0].start, sigs[-1].start + sigs[-1].length - sigs[0].start

    def _item(self, field, arg: str, raw: frozenset, limit: bool, check: bool,
              wrap: frozenset = frozenset()) -> tuple[_Item, list[str]]:
        """The bit field for ``field`` and the packer lines that compute its raw value from ``arg``."""
        if field in wrap:
            s = self.signal(field)
            if s.is_float:
                raise ValueError(f"{self.name}.{field}: a float signal cannot wrap")
            mask = (1 << s.length) - 1
            if s.signed:     # two's complement of the low bits, for the struct's signed slot
                sb = 1 << (s.length - 1)
                return _Item(s.start, s.length, True, False, f"((({arg} & {mask}) ^ {sb}) - {sb})", None), []
            return _Item(s.start, s.length, False, False, f"({arg} & {mask})", None), []
        if isinstance(field, Span):
            start, length = self._span_bits(field)
            mask = (1 << length) - 1
            return _Item(start, length, False, False, f"({arg} & {mask})", None), []
        s = self.signal(field)
        lines: list[str] = []
        value = arg
        if field not in raw and (limit or check) and s.minimum is not None and s.maximum is not None:
            lo, hi = repr(s.minimum), repr(s.maximum)
            if check:
                lines.append(f"if not {lo} <= {arg} <= {hi}: raise ValueError("
                             f"'{self.name}.{field}: ' + repr({arg}) + ' outside [{s.minimum:g}, {s.maximum:g}]')")
            else:
                lines.append(f"{arg} = {lo} if {arg} < {lo} else {hi} if {arg} > {hi} else {arg}")
        if s.is_float:
            if s.length not in _FLOAT_CODES:
                raise ValueError(f"{self.name}.{field}: float signals must be 32 or 64 bits")
            if field not in raw and not (s.scale == 1 and s.offset == 0):
                value = f"({arg} - {s.offset!r}) / {s.scale!r}" if s.offset else f"{arg} / {s.scale!r}"
            return _Item(s.start, s.length, s.signed, True, value, None), lines
        r = f"r_{arg}"
        if field in raw:
            lines.append(f"{r} = {arg}")
        elif s.scale == 1 and s.offset == 0:
            lines.append(f"{r} = round({arg})")
        elif s.offset:
            lines.append(f"{r} = round(({arg} - {s.offset!r}) / {s.scale!r})")
        else:
            lines.append(f"{r} = round({arg} / {s.scale!r})")
        lo, hi = s.raw_min, s.raw_max
        lines.append(f"{r} = {lo} if {r} < {lo} else {hi} if {r} > {hi} else {r}")
        return _Item(s.start, s.length, s.signed, False, r, None), lines

    def _mux_item(self, mux: int) -> _Item:
        if self.multiplexer is None:
            raise ValueError(f"{self.name}: not a multiplexed message")
        s = self.signal(self.multiplexer)
        if not s.raw_min <= mux <= s.raw_max:
            raise ValueError(f"{self.name}: multiplexer value {mux} does not fit {s.name}")
        return _Item(s.start, s.length, False, False, repr(mux), mux)

    def _check_fields(self, fields, mux) -> None:
        seen = set()
        for f in fields:
            names = f.names if isinstance(f, Span) else (f,)
            for n in names:
                s = self.signal(n)
                if n in seen:
                    raise ValueError(f"{self.name}: signal {n!r} given twice")
                seen.add(n)
                if s.multiplexer_ids is not None and mux is not None and mux not in s.multiplexer_ids:
                    raise ValueError(f"{self.name}: {n!r} is not in multiplexer value {mux}")
                if s.multiplexer_ids is not None and mux is None:
                    raise ValueError(f"{self.name}: {n!r} is multiplexed; give mux=")

    def _layout(self, items: list[_Item]):
        """(struct format or None, groups): groups of items sharing bytes, in frame order, each
        ``(first byte, n bytes, items, struct code)``; format None = the whole frame as one int."""
        items = sorted(items, key=lambda it: it.start)
        for a, b in zip(items, items[1:]):
            if a.start + a.length > b.start:
                raise ValueError(f"{self.name}: fields overlap at bit {b.start}")
        if items and items[-1].start + items[-1].length > 8 * self.length:
            raise ValueError(f"{self.name}: a field runs past the {self.length}-byte frame")
        groups: list[list] = []
        for it in items:
            first, last = it.start // 8, (it.start + it.length - 1) // 8
            if groups and first <= groups[-1][1]:
                groups[-1][1] = max(groups[-1][1], last)
                groups[-1][2].append(it)
            else:
                groups.append([first, last, [it]])
        groups = self._widen(groups)
        fmt, pos, out = "<", 0, []
        for first, last, members in groups:
            n = last - first + 1
            only = members[0] if len(members) == 1 else None
            if only is not None and only.start % 8 == 0 and only.is_float:
                code = _FLOAT_CODES[only.length]
            elif only is not None and only.start % 8 == 0 and (only.length, only.signed) in _INT_CODES:
                code = _INT_CODES[(only.length, only.signed)]
            elif n in _GROUP_CODES and not any(m.is_float for m in members):
                code = _GROUP_CODES[n]
            else:
                if any(m.is_float for m in members):
                    raise ValueError(f"{self.name}: a float signal shares bytes with another field")
                return None, [(0, self.length, items, None)]
            fmt += "x" * (first - pos) + code
            pos = last + 1
            out.append((first, n, members, code))
        fmt += "x" * (self.length - pos)
        return fmt, out

    def _widen(self, groups: list[list]) -> list[list]:
        """Bit-field groups of 3, 5, 6 or 7 bytes grown to 4 or 8 (taking in the fields that follow)
        where the frame has the room, so they travel as one struct integer."""
        out: list[list] = []
        queue = list(groups)
        while queue:
            first, last, members = queue.pop(0)
            n = last - first + 1
            aligned_single = len(members) == 1 and members[0].start % 8 == 0 and members[0].length == 8 * n
            if n not in _GROUP_CODES and not aligned_single:
                want = next((w for w in (4, 8) if w >= n), None)
                if want is not None and first + want <= self.length:
                    last = first + want - 1
                    members = list(members)
                    while queue and queue[0][0] <= last:
                        _f, other_last, other = queue.pop(0)
                        members += other
                        if other_last > last:       # grew past the boundary: try again, wider
                            queue.insert(0, [first, other_last, members])
                            break
                    else:
                        out.append([first, last, members])
                        continue
                    continue
            out.append([first, last, members])
        return out

    @staticmethod
    def _group_pack_expr(first: int, members: list[_Item], code) -> str:
        """The raw integer (or float) a struct slot receives for a group."""
        if code is not None and len(members) == 1 and members[0].start == 8 * first and (
                code in "fd" or code == _INT_CODES.get((members[0].length, members[0].signed))):
            return members[0].pack_expr
        const, terms = 0, []
        for m in members:
            shift = m.start - 8 * first
            mask = (1 << m.length) - 1
            if m.constant is not None:
                const |= (m.constant & mask) << shift
                continue
            term = f"({m.pack_expr} & {mask})" if m.signed else m.pack_expr
            terms.append(f"({term} << {shift})" if shift else term)
        if const or not terms:
            terms.append(str(const))
        return " | ".join(terms)

    def _compile_packer(self, fields, raw, wrap, mux, limit, check):
        self._check_fields(fields, mux)
        args = [f"a{i}" for i in range(len(fields))]
        body, items = [], []
        for f, a in zip(fields, args):
            item, lines = self._item(f, a, raw, limit, check, wrap)
            body += lines
            items.append(item)
        if mux is not None:
            items.append(self._mux_item(mux))
        fmt, groups = self._layout(items)
        if fmt is None:
            expr = self._group_pack_expr(0, groups[0][2], None)
            body.append(f"return ({expr}).to_bytes({self.length}, 'little')")
            env = {}
        else:
            exprs = [self._group_pack_expr(first, members, code) for first, _n, members, code in groups]
            body.append(f"return _pack({', '.join(exprs)})")
            env = {"_pack": struct.Struct(fmt).pack}
        return _compile(f"pack_{_ident(self.name)}", args, body, env)

    def _compile_unpacker(self, fields, raw):
        items, values = [], []
        for i, f in enumerate(fields):
            item, _ = self._item(f, f"a{i}", frozenset(), False, False)
            items.append(item)
        fmt, groups = self._layout(items)
        where = {}
        for g, (first, _n, members, code) in enumerate(groups):
            for m in members:
                where[m.start] = (g, first, code, m)
        body = []
        if fmt is None:
            body += [f"if len(data) != {self.length}: raise _error('unpack requires a buffer of "
                     f"{self.length} bytes')", "g0 = int.from_bytes(data, 'little')"]
            env = {"_error": struct.error}
        else:
            names = [f"g{g}" for g in range(len(groups))]
            body.append(f"{', '.join(names)}, = _unpack(data)")
            env = {"_unpack": struct.Struct(fmt).unpack}
        for f, item in zip(fields, items):
            g, first, code, m = where[item.start]
            whole = code is not None and (code in "fd" or code == _INT_CODES.get((m.length, m.signed))) \
                and m.start == 8 * first and len(groups[g][2]) == 1
            rv = f"g{g}"
            if not whole:
                shift, width = m.start - 8 * first, 8 * groups[g][1]
                rv = f"({rv} >> {shift})" if shift else rv
                if shift + m.length < width:
                    rv = f"({rv} & {(1 << m.length) - 1})"
                if m.signed:
                    sb = 1 << (m.length - 1)
                    rv = f"(({rv} ^ {sb}) - {sb})"
            values.append(rv if isinstance(f, Span) or f in raw else _physical(self.signal(f), rv))
        body.append(f"return ({', '.join(values)},)")
        return _compile(f"unpack_{_ident(self.name)}", ["data"], body, env)


def _brs(message) -> bool:
    """The message's CANFD_BRS attribute (an ENUM "0","1": cantools keeps the index), default on."""
    attributes = message.dbc.attributes if message.dbc is not None else {}
    attribute = attributes.get("CANFD_BRS")
    if attribute is None:
        return True
    value = attribute.value
    choices = getattr(attribute.definition, "choices", None)
    if isinstance(value, int) and choices:
        value = choices[value]
    return str(value) == "1"


def _physical(s: SignalLayout, rv: str) -> str:
    if s.is_float and s.scale == 1 and s.offset == 0:
        return rv
    if s.is_integer:
        scale, offset = int(s.scale), int(s.offset)
        out = rv if scale == 1 else f"{rv} * {scale}"
        return f"{out} + {offset}" if offset else out
    out = f"{rv} * {s.scale!r}"
    return f"{out} + {s.offset!r}" if (s.offset or s.scale < 0) else out


def _ident(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


def _compile(name: str, args: list[str], body: list[str], env: dict) -> Callable:
    source = f"def {name}({', '.join(args)}):\n" + "".join(f"    {line}\n" for line in body)
    namespace = dict(env)
    exec(compile(source, f"<dbc.codec {name}>", "exec"), namespace)   # noqa: S102 (our own text)
    fn = namespace[name]
    fn.source = source
    return fn


class Codec:
    """Every message of a cantools database, compiled on first use."""

    def __init__(self, db) -> None:
        self.db = db
        self._by_name = {m.name: m for m in db.messages}
        self._by_id = {(m.frame_id, bool(m.is_extended_frame)): m.name for m in db.messages}
        self._codecs: dict[str, MessageCodec] = {}

    @classmethod
    def of(cls, db) -> "Codec":
        """The codec of ``db``, one per database object (kept on it, so both go together)."""
        codec = getattr(db, _ATTRIBUTE, None)
        if codec is None:
            codec = cls(db)
            setattr(db, _ATTRIBUTE, codec)
        return codec

    def __getitem__(self, name: str) -> MessageCodec:
        codec = self._codecs.get(name)
        if codec is None:
            if name not in self._by_name:
                raise KeyError(f"no message {name!r} in the DBC")
            codec = self._codecs[name] = MessageCodec(self._by_name[name])
        return codec

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def names(self) -> tuple[str, ...]:
        return tuple(self._by_name)

    def by_frame_id(self, frame_id: int, extended: bool = False) -> MessageCodec:
        try:
            return self[self._by_id[(frame_id, extended)]]
        except KeyError:
            raise KeyError(f"no message with frame id 0x{frame_id:X} in the DBC") from None

    def choices(self, signal: str, message: str | None = None) -> dict[str, int]:
        """A value table (name -> raw value). Without ``message``: the signal's table, which must
        be the same in every message that has a signal of that name with one."""
        if message is not None:
            return self[message].choices(signal)
        tables = {tuple(sorted((int(k), str(v)) for k, v in m.get_signal_by_name(signal).choices.items()))
                  for m in self.db.messages
                  if any(s.name == signal and s.choices for s in m.signals)}
        if len(tables) != 1:
            what = "no message has" if not tables else "messages differ in"
            raise ValueError(f"{what} a value table for signal {signal!r}; name the message")
        return {v: k for k, v in next(iter(tables))}


_ATTRIBUTE = "_dbc_codec"


@functools.lru_cache(maxsize=None)
def robot() -> Codec:
    """The codec of the shipped ``robot.dbc`` (loaded once per process)."""
    from dbc.loader import load
    return Codec.of(load())

