"""Fuzz targets (hypothesis strategies + the properties they must not break), shared by the CI fuzz
tests and ``hil fuzz`` for long runs.

``firmware``: one MCU's firmware (each DBC MCU's build: legs 6 channels with two differential pairs
and a foot, spine 3) takes a sequence of actions — frames with any id (standard, extended, out of
range, not an int), any data (any length, not bytes), at any time in any order (negative, repeated,
going back); control and current ISRs with in-range ADC readings; transmit polls; CAN error
counters; garbage or well-formed-but-wrong EEPROM images before a reset. After every action the
firmware must not have raised, and its state must be valid: a State; PWM registers 0..1023, braked
outside OPERATIONAL; every tunable finite and accepted by the same checks as a configuration write;
counters non-negative; every frame it transmits one of its node's DBC messages, of the DBC length,
decoding with cantools.

``socketcand``: the server (``hil.socketcand.SocketcandServer``) on a lockstep scheduler with a
manual clock, clients over loopback TCP in one asyncio loop. A client does the handshake, then
sends a mix of well-formed ``< send >`` elements (written by python-can's own socketcand client
code), junk elements and garbage between elements, cut into arbitrary TCP writes. Properties: the
server answers every later ``< echo >`` (the connection survives), an observer client in raw mode
receives exactly the well-formed frames in order, and (``raw`` mode of the strategy, arbitrary
bytes including brackets) the server keeps serving both clients. ``parse_send`` alone: any tokens
give a valid Frame or a ``BadCommand``, nothing else.

A failing input is a plain JSON-able value (``encode_case``/``decode_case``) so that ``hil fuzz``
can keep it as a regression case (``tests/fuzz_cases/<target>/*.json``) that the suite replays.
"""
from __future__ import annotations

import asyncio
import json
import math
import struct
import tempfile
import zlib
from pathlib import Path

from hypothesis import strategies as st


# ---------------------------------------------------------------------------------- firmware
# Each DBC MCU as the biped15 robot file builds it (channel count, differential pairs, foot).
MCU_BUILDS = {
    "MCU_LEFT_LEG": (6, ((0, 1, 0.64), (2, 3, 0.64)), True),
    "MCU_RIGHT_LEG": (6, ((0, 1, 0.64), (2, 3, 0.64)), True),
    "MCU_SPINE": (3, ((0, 1, 0.64),), False),
}
_T_NS = st.one_of(st.integers(0, 100_000_000), st.integers(0, 2_000_000_000),
                  st.integers(-(1 << 63), (1 << 63) - 1),
                  st.sampled_from([0, 1, -1, 999_999, 1_000_000, 50_000_000]))
_ANY_ID = st.one_of(st.integers(0, 0x7FF), st.integers(0, 0x1FFFFFFF), st.integers(-(1 << 40), 1 << 40))


def _received_ids() -> dict[str, list[int]]:
    """The frame ids the MCUs receive, by kind, read from the DBC (NMT, EStop, SYNC, setpoints,
    SDO requests)."""
    from dbc.codec import robot
    db = robot().db
    mcus = {n.name for n in db.nodes if n.dbc is not None and "NodeId" in n.dbc.attributes}
    out: dict = {"all": [], "Setpoint": [], "SdoRequest": [], "Nmt": robot()["Nmt"].frame_id}
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        if mcus & (set(m.receivers) | {r for s in m.signals for r in s.receivers}):
            out["all"].append(m.frame_id)
            for kind in ("Setpoint", "SdoRequest"):
                if m.name.rstrip("0123456789").endswith("_" + kind):
                    out[kind].append(m.frame_id)
    return out


_IDS = _received_ids()
_RX_IDS = st.sampled_from(_IDS["all"])
_DATA = st.one_of(st.binary(max_size=8), st.binary(min_size=9, max_size=16))
_NOT_BYTES = st.sampled_from(["text", "None", "int", "list"])


def _sdo_request():
    """An 8-byte SdoRequest packed by the DBC's codec: any client command specifier (UPLOAD,
    DOWNLOAD, ABORT and the unserved ones), n/e/s bits, an object of the dictionary or any index,
    any subindex and data (REAL32 bits of NaN, inf, out of range ...)."""
    from dbc import objects
    from dbc.codec import robot
    request = robot()[next(n for n in robot().names() if n.endswith("_SdoRequest"))]
    head = ("SizeIndicated", "Expedited", "EmptyBytes", "Index", "SubIndex")
    packers = {}
    for ccs in range(8):     # the data bytes are the signal of the command's multiplexer value, if any
        tail = tuple(n for n in ("Data", "AbortCode") if ccs in (request.signal(n).multiplexer_ids or ()))
        pack = request.packer(head + tail, raw=head + tail, mux=ccs)
        packers[ccs] = (lambda pack, n: lambda *v: pack(*v[:5 + n]))(pack, len(tail))
    index = st.one_of(st.sampled_from(sorted(objects.index_names())), st.integers(0, 0xFFFF))
    return st.tuples(st.integers(0, 7), st.integers(0, 1), st.integers(0, 1), st.integers(0, 3), index,
                     st.integers(0, 20), st.integers(0, 0xFFFFFFFF)).map(
        lambda t: packers[t[0]](*t[1:]))


def _nmt_start_all() -> bytes:
    from mcu_emulator.protocol import NMT_ALL_NODES, NMT_COMMANDS
    from dbc.codec import robot
    return robot()["Nmt"].packer(("Command", "NodeId"), raw=("Command", "NodeId"))(
        NMT_COMMANDS["START"], NMT_ALL_NODES)


def _nmt():
    from dbc import objects
    from dbc.codec import robot
    nmt = robot()["Nmt"]
    pack = nmt.packer(("Command", "NodeId"), raw=("Command", "NodeId"))
    return st.tuples(st.sampled_from([*objects.NMT_COMMANDS, 0, 255]), st.integers(0, 4)).map(
        lambda t: pack(*t))


def _setpoint():
    # Mode (low nibble, junk in the high one) then int16 joint values: a Setpoint of 3 or 5 bytes
    return st.tuples(st.integers(0, 255), st.lists(st.integers(-32768, 32767), min_size=1, max_size=2)).map(
        lambda t: bytes([t[0] & 0x0F if t[0] < 200 else t[0]]) + b"".join(v.to_bytes(2, "little", signed=True)
                                                                          for v in t[1]))


_FIRMWARE_ACTION = st.one_of(
    st.tuples(st.just("frame"), st.sampled_from(_IDS["Setpoint"]), _setpoint(), _T_NS),
    st.tuples(st.just("frame"), _ANY_ID, _DATA, _T_NS),
    st.tuples(st.just("frame"), _RX_IDS, _DATA, _T_NS),
    st.tuples(st.just("frame"), st.sampled_from(_IDS["SdoRequest"]), _sdo_request(), _T_NS),
    st.tuples(st.just("frame"), st.just(_IDS["Nmt"]), _nmt(), _T_NS),
    st.tuples(st.just("junk"), _RX_IDS, _NOT_BYTES, _T_NS),
    st.tuples(st.just("control"), _T_NS, st.lists(st.integers(0, 4095), min_size=6, max_size=6),
              st.lists(st.booleans(), min_size=6, max_size=6),
              st.lists(st.integers(-32768, 32767), min_size=4, max_size=4),
              st.one_of(st.none(), st.integers(0, 4095))),
    st.tuples(st.just("current"), _T_NS, st.lists(st.integers(0, 4095), min_size=6, max_size=6)),
    st.tuples(st.just("poll"), _T_NS),
    # A well-formed Setpoint for one of the node's own pairs, and stretches of regular 1 kHz ticks
    # (control ISR, current ISRs, transmit poll) on a clock of their own: the firmware driving.
    st.tuples(st.just("drive"), st.integers(0, 7), st.integers(1, 3), st.integers(-32768, 32767),
              st.integers(-32768, 32767)),
    st.tuples(st.just("run"), st.integers(1, 40), st.integers(0, 4095), st.integers(0, 4095)),
    st.tuples(st.just("errors"), st.integers(0, 300), st.integers(0, 300)),
    st.tuples(st.just("eeprom"), st.binary(max_size=400), st.booleans()),
)
# (node, started, actions): ``started`` boots the MCU and STARTs it at t = 0 before the actions,
# so that most cases exercise OPERATIONAL (setpoints driving the bridges), not only BOOT.
FIRMWARE_CASE = st.tuples(st.sampled_from(sorted(MCU_BUILDS)), st.booleans(),
                          st.lists(_FIRMWARE_ACTION, min_size=1, max_size=60))


def _junk(kind: str):
    return {"text": "\x01\x02", "None": None, "int": 5, "list": [1, 2]}[kind]


def _eeprom_image(raw: bytes, n_channels: int) -> bytes:
    """A well-formed EEPROM image (right header and CRC) holding whatever float32 values ``raw``
    spells (NaN, inf, out of range, inconsistent limits), or zeros if it is too short."""
    from mcu_emulator.config import CHANNEL_FIELDS
    from mcu_emulator.eeprom import encode_image
    k = len(CHANNEL_FIELDS)
    need = 4 * (k * n_channels + 1)
    raw = (raw * (need // max(1, len(raw)) + 1))[:need] if raw else bytes(need)
    floats = struct.unpack(f"<{k * n_channels + 1}f", raw)
    channels = [dict(zip(CHANNEL_FIELDS, floats[c * k:(c + 1) * k])) for c in range(n_channels)]
    return encode_image(channels, floats[-1])


def run_firmware_case(case, workdir: Path | None = None, observe=None) -> None:
    """Play one firmware case; raises AssertionError (or whatever the firmware raised) on a break.
    ``observe(fw)`` is called after every action (coverage measurements)."""
    from mcu_emulator import DifferentialPair, Firmware, FirmwareConfig, FootSensorConfig, Inputs
    node, started, actions = case
    n, pairs, foot = MCU_BUILDS[node]
    db = _db()
    config = FirmwareConfig(node_name=node, n_channels=n,
                            differential_pairs=tuple(DifferentialPair(*p) for p in pairs),
                            foot=FootSensorConfig() if foot else None)
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        eeprom_path = Path(tmp) / "mcu.eeprom"
        fw = Firmware(config, db, eeprom_path=eeprom_path)
        inputs = Inputs(n)
        tx = _tx_messages(db, node)
        clock_ns = [0]          # the "run" ticks' own clock
        setpoints = sorted(fw.protocol.setpoint_ids.items())
        if started:
            fw.control_isr(0, inputs)
            fw.on_frame(fw.protocol.nmt_id, _nmt_start_all(), 0)
            check_firmware_state(fw)
        for action in actions:
            kind = action[0]
            if kind == "frame":
                fw.on_frame(action[1], action[2], action[3])
            elif kind == "junk":
                fw.on_frame(action[1], _junk(action[2]), action[3])
            elif kind == "control":
                _, t_ns, pots, flags, foot_counts, board = action
                inputs.pot_counts, inputs.thermal_flag = pots[:n], flags[:n]
                inputs.foot_counts, inputs.board_temperature_counts = foot_counts, board
                fw.control_isr(t_ns, inputs)
            elif kind == "current":
                inputs.current_counts = action[2][:n]
                fw.current_isr(action[1], inputs)
            elif kind == "poll":
                for can_id, data in fw.poll_tx(action[1]):
                    _check_tx(tx, node, can_id, data)
            elif kind == "drive":
                can_id, (_, joints) = setpoints[action[1] % len(setpoints)]
                values = (action[3], action[4])[:joints]
                fw.on_frame(can_id, bytes([action[2]]) + b"".join(v.to_bytes(2, "little", signed=True)
                                                                  for v in values), clock_ns[0])
            elif kind == "run":
                _run_ticks(fw, inputs, clock_ns, action[1], action[2], action[3], tx, node)
            elif kind == "errors":
                fw.set_can_error_counters(action[1], action[2])
            elif kind == "eeprom":     # what the next RESET_NODE boots from
                eeprom_path.write_bytes(_eeprom_image(action[1], n) if action[2] else action[1])
            check_firmware_state(fw)
            if observe is not None:
                observe(fw)


def _run_ticks(fw, inputs, clock_ns: list, ticks: int, pot_counts: int, current_counts: int, tx, node) -> None:
    """``ticks`` control periods as the wiring runs them, ADC readings held at the given counts."""
    period = fw.config.control_period_ns
    sub = fw.config.current_period_ns
    n = fw.n
    inputs.pot_counts, inputs.current_counts = [pot_counts] * n, [current_counts] * n
    for _ in range(ticks):
        t = clock_ns[0]
        fw.control_isr(t, inputs)
        for j in range(fw.config.current_loop_divider):
            fw.current_isr(t + (j + 1) * sub, inputs)
        for can_id, data in fw.poll_tx(t):
            _check_tx(tx, node, can_id, data)
        check_firmware_state(fw)
        clock_ns[0] = t + period


_DB = None


def _db():
    global _DB
    if _DB is None:
        import dbc
        _DB = dbc.load()
    return _DB


def _tx_messages(db, node: str) -> dict:
    return {m.frame_id: m for m in db.messages if node in m.senders}


def _check_tx(tx: dict, node: str, can_id, data) -> None:
    msg = tx.get(can_id)
    assert msg is not None, f"{node} sent id {can_id!r}, not one of its DBC messages"
    assert isinstance(data, bytes) and len(data) == msg.length, f"{msg.name}: {data!r} is not {msg.length} bytes"
    msg.decode(data, decode_choices=False)          # raises if it does not decode


def check_firmware_state(fw) -> None:
    """The firmware's state is one a real MCU could be in (see the module docstring)."""
    from mcu_emulator import State
    from mcu_emulator.config import PARAMETERS, PWM_MAX_COUNTS, validate_value
    from mcu_emulator.protocol import STATUS_FLAGS
    assert isinstance(fw.state, State), fw.state
    out = fw.outputs
    for c in range(fw.n):
        pwm = out.pwm_counts[c]
        assert isinstance(pwm, int) and 0 <= pwm <= PWM_MAX_COUNTS, (c, pwm)
        assert isinstance(out.direction[c], bool) and isinstance(out.brake[c], bool)
        if fw.state != State.OPERATIONAL:
            assert out.brake[c] and pwm == PWM_MAX_COUNTS, f"channel {c} driven in {fw.state.name}"
        values = fw.tunables(c)
        for param in PARAMETERS.values():
            if param.per_channel:
                assert validate_value(param, values[param.field], values) == 0, (c, param.name, values[param.field])
    assert validate_value(PARAMETERS[32], fw.watchdog_ms, {}) == 0, fw.watchdog_ms
    assert isinstance(fw.heartbeat_ms, int) and 0 <= fw.heartbeat_ms <= 0xFFFF, fw.heartbeat_ms
    for name in ("malformed_frames", "clamped_setpoints", "rejected_config", "watchdog_trips"):
        value = getattr(fw, name)
        assert isinstance(value, int) and value >= 0, (name, value)
    flags = fw.status_flags()
    assert isinstance(flags, int) and 0 <= flags < 1 << len(STATUS_FLAGS), flags
    assert all(math.isfinite(x) for x in fw.joint_angles_deg() + fw.joint_velocities_deg_s() + fw.duty_pct())


# -------------------------------------------------------------------------------- socketcand
_SOCKETCAND_MESSAGE = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.just(False), st.binary(max_size=8)),
    st.tuples(st.integers(0, 0x1FFFFFFF), st.just(True), st.binary(max_size=8)),
)
# Junk that cannot turn into a valid command or swallow a neighbour: no brackets, and inside an
# element a first word that is no command.
_WORDS = st.text(st.characters(blacklist_characters="<>", codec="utf-8"), max_size=40)
_SOCKETCAND_PIECE = st.one_of(
    st.tuples(st.just("send"), _SOCKETCAND_MESSAGE),
    st.tuples(st.just("element"), _WORDS.map(lambda w: "x" + w)),
    st.tuples(st.just("between"), _WORDS),
    st.tuples(st.just("long"), st.integers(1025, 3000)),
    st.tuples(st.just("send"), st.tuples(st.integers(0, 0x7FF), st.just(False), st.binary(min_size=9, max_size=12))),
)
# Raw bytes, and protocol commands that change the client's mode or ask for statistics: both can
# legitimately change what happens to later sends, so a case holding them has no exact oracle.
_COMMANDS = st.sampled_from([b"< controlmode >", b"< rawmode >", b"< bcmmode >", b"< statistics 10 >",
                             b"< statistics 0 >", b"< statistics 5 >", b"< open hil0 >", b"< open nope >",
                             b"< isotpmode >", b"< sendrtr 123 2 >", b"< sendrtr 1FFFFFFF 8 >", b"< echo >",
                             b"<<>>", b"< >", b"<", b">"])
_RAW_PIECE = st.tuples(st.just("raw"), st.one_of(st.binary(max_size=64), _COMMANDS))
SOCKETCAND_CASE = st.tuples(
    st.one_of(st.lists(_SOCKETCAND_PIECE, max_size=30), st.lists(st.one_of(_SOCKETCAND_PIECE, _RAW_PIECE), max_size=30)),
    st.lists(st.sampled_from([1, 2, 3, 7, 16, 64, 300, 1500]), min_size=1, max_size=8),   # TCP writes, cycled
)
TOKENS = st.lists(st.one_of(st.sampled_from(["send", "sendrtr", "0", "8", "9", "7FF", "800", "1FFFFFFF",
                                             "20000000", "FF", "G", "", "-1", "00000001"]),
                            st.text(max_size=10)), max_size=12)


def check_parse_send(tokens) -> None:
    """``parse_send`` on any tokens: a valid Frame or BadCommand, nothing else."""
    from hil.bus.frame import EXTENDED_ID_MAX, STANDARD_ID_MAX
    from hil.socketcand import BadCommand, parse_send
    tokens = ["send"] + list(tokens) if not tokens or tokens[0] not in ("send", "sendrtr") else list(tokens)
    try:
        frame = parse_send(tokens, remote=tokens[0] == "sendrtr")
    except BadCommand:
        return
    assert 0 <= frame.can_id <= (EXTENDED_ID_MAX if frame.is_extended else STANDARD_ID_MAX), frame
    assert 0 <= frame.length <= 8 and len(frame.data) <= 8, frame


def _pieces_bytes(pieces) -> tuple[bytes, list[tuple[int, bool, bytes]] | None]:
    """The client's byte stream and the frames an observer must get (None: raw bytes among the
    pieces, no exact expectation)."""
    import can
    from can.interfaces.socketcand.socketcand import convert_can_message_to_ascii_message
    stream, frames = b"", []
    for piece in pieces:
        tag = piece[0]
        if tag == "send":
            can_id, extended, data = piece[1]
            if len(data) > 8:   # more than a classic frame carries: the server must refuse it
                text = f"< send {can_id:03X} {len(data)} {' '.join(f'{b:02X}' for b in data)} >"
            else:
                msg = can.Message(arbitration_id=can_id, is_extended_id=extended, data=data)
                text = convert_can_message_to_ascii_message(msg)
                frames.append((can_id, extended, bytes(data)))
            stream += text.encode()
        elif tag == "element":
            stream += f"< {piece[1]} >".encode("utf-8", "replace")
        elif tag == "between":
            stream += piece[1].encode("utf-8", "replace")
        elif tag == "long":
            stream += b"< send 123 8 " + b"0" * piece[1] + b" >"
        else:
            stream += piece[1]
    return stream, (frames if all(p[0] != "raw" for p in pieces) else None)


def run_socketcand_case(case) -> None:
    """Play one socketcand case against a fresh server (see the module docstring)."""
    asyncio.run(_socketcand_case(case))


class _ManualClock:
    def __init__(self):
        self.now_ns = 0

    def __call__(self) -> int:
        return self.now_ns


async def _socketcand_case(case) -> None:
    from can.interfaces.socketcand.socketcand import convert_ascii_message_to_can_message
    from hil.bus import SimBus
    from hil.clock import NS_PER_MS, Scheduler
    from hil.realtime import RealtimeRunner
    from hil.socketcand import SocketcandServer
    pieces, sizes = case
    stream, expected = _pieces_bytes(pieces)
    scheduler, clock = Scheduler(), _ManualClock()
    bus = SimBus(scheduler, 1_000_000, name="hil0")
    runner = RealtimeRunner(scheduler, clock_ns=clock)
    server = SocketcandServer(bus, runner, port=0, handshake_grace_s=0)
    await server.start()
    observer = fuzzer = None
    try:
        observer = await _Client.connect(server.port)
        fuzzer = await _Client.connect(server.port)
        nodes_before = len(bus.nodes)
        pos, i = 0, 0
        while pos < len(stream):
            size = sizes[i % len(sizes)]
            fuzzer.writer.write(stream[pos:pos + size])
            await fuzzer.writer.drain()
            pos, i = pos + size, i + 1
            await _advance(clock, runner, NS_PER_MS)
        # End any element left open, then a fence: the echo comes once everything before it is done.
        fuzzer.writer.write(b">< echo >")
        await fuzzer.writer.drain()
        for _ in range(2000):
            await _advance(clock, runner, NS_PER_MS)
            if b"< echo >" in fuzzer.received:
                break
        assert b"< echo >" in fuzzer.received, f"no echo after the input; got {fuzzer.received[-300:]!r}"
        for _ in range(5):                          # the last frames' bus time
            await _advance(clock, runner, NS_PER_MS)
        got = [convert_ascii_message_to_can_message(e) for e in observer.elements() if e.startswith("< frame")]
        if expected is not None:
            seen = [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got]
            assert seen == expected, f"observer got {seen[:5]}... ({len(seen)}), expected {expected[:5]}... ({len(expected)})"
        # Both clients still served: the observer's echo comes back too.
        observer.writer.write(b"< echo >")
        await observer.writer.drain()
        for _ in range(200):
            await _advance(clock, runner, NS_PER_MS)
            if observer.received.endswith(b"< echo >"):
                break
        assert observer.received.endswith(b"< echo >"), observer.received[-200:]
        status = server.status()
        assert status["connections"] == 2 and len(status["clients"]) == 2, status
        fuzzer.writer.close()                       # its node leaves the bus with it
        for _ in range(200):
            await _advance(clock, runner, NS_PER_MS)
            if len(bus.nodes) == nodes_before - 1:
                break
        assert len(bus.nodes) == nodes_before - 1, [n.name for n in bus.nodes]
    finally:
        for client in (observer, fuzzer):
            if client is not None:
                client.writer.close()
        await server.close()


async def _advance(clock: _ManualClock, runner, step_ns: int) -> None:
    clock.now_ns += step_ns
    runner.sync()
    for _ in range(3):                 # let the server flush and the clients read
        await asyncio.sleep(0)


class _Client:
    """A socketcand client on asyncio streams that records everything it receives."""

    def __init__(self, reader, writer):
        self.reader, self.writer = reader, writer
        self.received = b""
        self._task = asyncio.get_running_loop().create_task(self._read())

    @classmethod
    async def connect(cls, port: int) -> "_Client":
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        client = cls(reader, writer)
        writer.write(b"< open hil0 >< rawmode >")
        await writer.drain()
        for _ in range(1000):
            if client.received.startswith(b"< hi >< ok >< ok >"):
                break
            await asyncio.sleep(0.001)
        assert client.received.startswith(b"< hi >< ok >< ok >"), client.received
        return client

    async def _read(self) -> None:
        while True:
            chunk = await self.reader.read(65536)
            if not chunk:
                return
            self.received += chunk

    def elements(self) -> list[str]:
        out, buf = [], self.received
        while True:
            start = buf.find(b"<")
            end = buf.find(b">", start + 1)
            if start < 0 or end < 0:
                return out
            out.append(buf[start:end + 1].decode("ascii", "replace"))
            buf = buf[end + 1:]


# ------------------------------------------------------------------------ regression cases
STRATEGIES = {"firmware": FIRMWARE_CASE, "socketcand": SOCKETCAND_CASE}


def run_case(target: str, case) -> None:
    if target == "firmware":
        run_firmware_case(case)
    elif target == "socketcand":
        run_socketcand_case(case)
    else:
        raise ValueError(f"unknown fuzz target {target!r}; targets: {', '.join(sorted(STRATEGIES))}")


def _to_json(value):
    if isinstance(value, (bytes, bytearray)):
        return {"hex": bytes(value).hex()}
    if isinstance(value, (list, tuple)):
        return [_to_json(v) for v in value]
    return value


def _from_json(value):
    if isinstance(value, dict) and set(value) == {"hex"}:
        return bytes.fromhex(value["hex"])
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    return value


def encode_case(target: str, case, error: str) -> str:
    return json.dumps({"target": target, "error": error, "case": _to_json(case)}, indent=1)


def decode_case(text: str) -> tuple[str, object]:
    doc = json.loads(text)
    case = _from_json(doc["case"])
    if doc["target"] == "firmware":     # the action list is a list in the strategy
        case = (case[0], case[1], list(case[2]))
    return doc["target"], case


def save_case(target: str, case, error: str, directory: Path) -> Path:
    """Keep a failing input as ``<directory>/<target>/<crc>.json`` (the suite replays them)."""
    text = encode_case(target, case, error)
    path = Path(directory) / target / f"{zlib.crc32(text.encode()):08x}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
    return path
