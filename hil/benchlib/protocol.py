"""Joints, frames and decoding for the bench, all found in the DBC (``dbc/robot.dbc``).

Pure: cantools only (frames are ``(frame_id, bytes)``), no python-can, no clock. Frames are packed
and unpacked by ``dbc.codec``; the value tables (modes, NMT commands, states, results) are the DBC's.

The naming plan (docs/protocol.md): a joint pair p of an MCU travels in ``<Prefix>_Setpoint<p>``
(BRAIN -> MCU, multiplexed on ``Mode``; ``<Joint>_Position`` under Mode 2) and
``<Prefix>_JointState<p>`` (MCU -> BRAIN; ``<Joint>_Position/_Velocity/_Current``). A joint's bench
name is ``<Prefix>_<Joint>``, e.g. ``LeftLeg_AnklePitch``. A traffic profile that sends the CAN FD
frames ``<Prefix>_Setpoints`` / ``<Prefix>_JointStates`` (every pair of the MCU in one frame, the
same signal names; ``Pair<p>_Mode`` per pair) carries the joint there instead (``joints(db, traffic)``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from dbc import objects
from dbc.codec import Codec, robot

_TABLES = robot()
_MODES = _TABLES.choices("Mode")                       # the same table in every Setpoint
MODE_OFF, MODE_DUTY, MODE_POSITION, MODE_TORQUE = (_MODES[k] for k in ("OFF", "DUTY", "POSITION", "TORQUE"))
_NMT = _TABLES.choices("Command", "Nmt")
NMT_START, NMT_STOP, NMT_ENTER_PRE_OPERATIONAL, NMT_RESET_NODE, NMT_RESET_COMMUNICATION = (
    _NMT[k] for k in ("START", "STOP", "ENTER_PRE_OPERATIONAL", "RESET_NODE", "RESET_COMMUNICATION"))
NMT_ALL_NODES = _TABLES.choices("NodeId", "Nmt")["ALL"]
STATE_NAMES = {v: k for k, v in _TABLES.choices("State").items()}
SDO_ABORT_NAMES = {code: name for code, name in objects.SDO_ABORT_CODES.items()}

_SETPOINT_RE = re.compile(r"^(?P<prefix>\w+?)_Setpoint(?P<pair>\d+)$")


@dataclass(frozen=True)
class Joint:
    """One joint of the DBC and the frames that carry it."""
    name: str                 # bench name, "<Prefix>_<Joint>"
    prefix: str               # message prefix, "LeftLeg"
    signal: str               # signal prefix, "AnklePitch"
    pair: int
    slot: int                 # index within the pair's frame (0 or 1)
    pair_signals: tuple[str, ...]   # signal prefixes of every joint in the pair, in frame order
    node: str                 # receiving MCU (DBC node name)
    node_id: int              # its NMT node id (DBC attribute NodeId)
    setpoint_message: str
    joint_state_message: str
    position_min_deg: float   # the Setpoint's Position signal range
    position_max_deg: float

    @property
    def status_message(self) -> str:
        return f"{self.prefix}_Status"

    @property
    def sdo_request_message(self) -> str:
        return f"{self.prefix}_SdoRequest"

    @property
    def sdo_response_message(self) -> str:
        return f"{self.prefix}_SdoResponse"

    @property
    def channels(self) -> tuple[int, ...]:
        """The MCU channels (actuator slots 2p, 2p+1) of this joint's pair."""
        return tuple(2 * self.pair + k for k in range(len(self.pair_signals)))


def node_ids(db) -> dict[str, int]:
    """DBC node name -> NMT node id, for nodes with a ``NodeId`` attribute (the MCUs)."""
    out = {}
    for node in db.nodes:
        attrs = node.dbc.attributes if node.dbc is not None else {}
        if "NodeId" in attrs:
            out[node.name] = int(attrs["NodeId"].value)
    return out


def joints(db, traffic=None) -> dict[str, Joint]:
    """Every joint of the DBC by bench name, in frame-id order; ``traffic`` (message names, a robot's
    traffic profile): where it sends a node's FD ``Setpoints``/``JointStates``, the joint's frames
    are those."""
    ids = node_ids(db)
    traffic = set(traffic or ())
    out: dict[str, Joint] = {}
    for msg in sorted(db.messages, key=lambda m: m.frame_id):
        match = _SETPOINT_RE.match(msg.name)
        if not match:
            continue
        prefix, pair = match["prefix"], int(match["pair"])
        state_name = f"{prefix}_JointState{pair}"
        try:
            db.get_message_by_name(state_name)
        except KeyError:
            continue
        positions = [s for s in msg.signals if s.name.endswith("_Position")
                     and (s.multiplexer_ids or [MODE_POSITION])[0] == MODE_POSITION]
        positions.sort(key=lambda s: s.start)
        signals = tuple(s.name[:-len("_Position")] for s in positions)
        receivers = sorted(r for r in msg.receivers if r in ids)
        if not signals or not receivers:
            continue
        node = receivers[0]
        setpoint_name = f"{prefix}_Setpoints" if f"{prefix}_Setpoints" in traffic else msg.name
        state_name = f"{prefix}_JointStates" if f"{prefix}_JointStates" in traffic else state_name
        for slot, (sig, s) in enumerate(zip(signals, positions)):
            name = f"{prefix}_{sig}"
            out[name] = Joint(name, prefix, sig, pair, slot, signals, node, ids[node], setpoint_name,
                              state_name, float(s.minimum), float(s.maximum))
    return out


def find_joint(db, name: str, traffic=None) -> Joint:
    """The joint called ``name`` (case-insensitive); ValueError listing the valid names."""
    table = joints(db, traffic)
    by_lower = {k.lower(): v for k, v in table.items()}
    joint = by_lower.get(name.strip().lower())
    if joint is None:
        raise ValueError(f"--joint: unknown joint {name!r}; valid: {', '.join(table)}")
    return joint


# ---------------------------------------------------------------------------------------- frames

def nmt_frame(db, command: int, node_id: int = NMT_ALL_NODES) -> tuple[int, bytes]:
    msg = Codec.of(db)["Nmt"]
    return msg.frame_id, msg.packer(("Command", "NodeId"), check=True)(command, node_id)


class SyncCounter:
    """``Sync`` frames with ``Counter`` counting 1..240 (its DBC range, CiA 301 7.2.5)."""

    def __init__(self, db):
        self._msg = Codec.of(db)["Sync"]
        self._pack = self._msg.packer(("Counter",), raw=("Counter",))
        self._max = int(self._msg.signal("Counter").maximum)
        self.count = 0

    def next_frame(self) -> tuple[int, bytes]:
        data = self._pack(self.count % self._max + 1)
        self.count += 1
        return self._msg.frame_id, data


def setpoint_frame(db, joint: Joint, mode: int, values: dict[str, float] | None = None) -> tuple[int, bytes]:
    """The pair's Setpoint frame in ``mode``; ``values`` maps signal prefix -> value (deg in
    POSITION, % in DUTY, Nm in TORQUE); missing joints get 0. Out-of-range values raise. In an FD
    ``<Prefix>_Setpoints`` frame the node's other pairs go OFF (as they are when only this pair's
    classic frame is sent)."""
    msg = Codec.of(db)[joint.setpoint_message]
    if msg.multiplexer is None:
        return _fd_setpoint_frame(msg, joint, mode, values or {})
    names = msg.choices(msg.multiplexer)
    name = next((k for k, v in names.items() if v == mode), None)
    if name is None:
        raise ValueError(f"{joint.setpoint_message}: unknown mode {mode!r}")
    suffix = f"_{name.capitalize()}"
    fields = [sig + suffix for sig in joint.pair_signals if sig + suffix in msg.signals]
    values = values or {}
    pack = msg.packer(fields, mux=mode, check=True)
    return msg.frame_id, pack(*(float(values.get(f[:-len(suffix)], 0.0)) for f in fields))


def _fd_setpoint_frame(msg, joint: Joint, mode: int, values: dict[str, float]) -> tuple[int, bytes]:
    """``setpoint_frame`` for a CAN FD ``<Prefix>_Setpoints`` frame (a ``Pair<p>_Mode`` per pair)."""
    mode_signal = f"Pair{joint.pair}_Mode"
    table = msg.choices(mode_signal)
    name = next((k for k, v in table.items() if v == mode), None)
    if name is None:
        raise ValueError(f"{joint.setpoint_message}: unknown mode {mode!r}")
    modes = [n for n in msg.signals if n.startswith("Pair") and n.endswith("_Mode")]
    suffix = f"_{name.capitalize()}"
    fields = [sig + suffix for sig in joint.pair_signals if sig + suffix in msg.signals]
    pack = msg.packer([*modes, *fields], raw=modes, check=True)
    return msg.frame_id, pack(*(mode if m == mode_signal else table["OFF"] for m in modes),
                              *(float(values.get(f[:-len(suffix)], 0.0)) for f in fields))


def fd_frames(db) -> dict[int, bool]:
    """Frame id -> BRS of the DBC's CAN FD messages (what a bench sends as FD)."""
    codec = Codec.of(db)
    return {codec[n].frame_id: codec[n].bitrate_switch for n in codec.names() if codec[n].is_fd}


def sdo_download_frame(db, prefix: str, index: int, subindex: int, bits: int, size: int) -> tuple[int, bytes]:
    """``<prefix>_SdoRequest``: an expedited download (write) of ``size`` (1..4) bytes ``bits``
    to object ``index``:``subindex`` (CiA 301 7.2.4.3.3)."""
    msg = Codec.of(db)[f"{prefix}_SdoRequest"]
    pack = msg.packer(("SizeIndicated", "Expedited", "EmptyBytes", "Index", "SubIndex", "Data"),
                      raw=("SizeIndicated", "Expedited", "EmptyBytes", "Index", "SubIndex", "Data"),
                      mux=msg.choices(msg.multiplexer)["DOWNLOAD"])
    return msg.frame_id, pack(1, 1, 4 - size, index, subindex, bits)


def sdo_upload_frame(db, prefix: str, index: int, subindex: int) -> tuple[int, bytes]:
    """``<prefix>_SdoRequest``: an upload (read) of object ``index``:``subindex``."""
    msg = Codec.of(db)[f"{prefix}_SdoRequest"]
    pack = msg.packer(("Index", "SubIndex"), raw=("Index", "SubIndex"),
                      mux=msg.choices(msg.multiplexer)["UPLOAD"])
    return msg.frame_id, pack(index, subindex)


def parameter_write_frame(db, prefix: str, parameter: str, channel: int, value: float) -> tuple[int, bytes]:
    """The SDO write of configuration parameter ``parameter`` (a ``dbc.objects`` name) of
    ``channel`` (ignored for a node-wide one): object 2000h + k, subindex channel + 1."""
    described = objects.PARAMETER_BY_NAME.get(parameter)
    if described is None:
        raise ValueError(f"unknown config parameter {parameter!r}")
    subindex = channel + 1 if described.per_channel else 0
    return sdo_download_frame(db, prefix, described.index, subindex, objects.real32_bits(float(value)), 4)


def clear_fault_frame(db, prefix: str) -> tuple[int, bytes]:
    """The SDO write of CLEAR_FAULT (2100h = 1): FAULT -> PRE_OPERATIONAL, Warn_EepromError
    acknowledged."""
    return sdo_download_frame(db, prefix, objects.CLEAR_FAULT, 0, objects.CLEAR_FAULT_VALUE, 1)


def decode_sdo_response(db, prefix: str, data: bytes) -> dict:
    """``<prefix>_SdoResponse`` -> {"kind": UPLOAD/DOWNLOAD/ABORT, "index", "subindex", "data" or
    "abort_code" and "abort"}."""
    msg = Codec.of(db)[f"{prefix}_SdoResponse"]
    kinds = {v: k for k, v in msg.choices(msg.multiplexer).items()}
    scs, index, subindex, bits = msg.unpacker((msg.multiplexer, "Index", "SubIndex", "Data"),
                                              raw=(msg.multiplexer, "Index", "SubIndex", "Data"))(bytes(data))
    out = {"kind": kinds.get(scs, str(scs)), "index": index, "subindex": subindex}
    if out["kind"] == "ABORT":
        out["abort_code"] = bits
        out["abort"] = SDO_ABORT_NAMES.get(bits, f"0x{bits:08X}")
    else:
        out["data"] = bits
    return out


# -------------------------------------------------------------------------------------- decoding

def decode_joint_state(db, joint: Joint, data: bytes) -> dict[str, dict[str, float]]:
    """JointState frame -> {signal prefix: {"position_deg", "velocity_deg_s", "current_a"}}."""
    msg = Codec.of(db)[joint.joint_state_message]
    fields = [f"{sig}_{k}" for sig in joint.pair_signals for k in ("Position", "Velocity", "Current")]
    values = iter(msg.unpacker(fields)(data))
    return {sig: {"position_deg": float(next(values)), "velocity_deg_s": float(next(values)),
                  "current_a": float(next(values))} for sig in joint.pair_signals}


@dataclass(frozen=True)
class StatusMessages:
    """Where each MCU's Status and Counters come from: frame id -> (node, kind)."""
    by_id: dict[int, tuple[str, str]]

    @classmethod
    def from_db(cls, db) -> "StatusMessages":
        ids = node_ids(db)
        by_id = {}
        for msg in db.messages:
            for kind in ("Status", "Counters"):
                if msg.name.endswith("_" + kind) and msg.senders and msg.senders[0] in ids:
                    by_id[msg.frame_id] = (msg.senders[0], kind)
        return cls(by_id)


def summarize_status(values: dict) -> dict:
    """Decoded (raw, no choices) Status signals -> state, flag lists and the numbers."""
    state = int(values["State"])
    flags = {prefix: sorted(k[len(prefix) + 1:] for k, v in values.items()
                            if k.startswith(prefix + "_") and int(v))
             for prefix in ("Fault", "Warn", "Event")}
    return {"state": STATE_NAMES.get(state, str(state)), "heartbeat_counter": int(values["HeartbeatCounter"]),
            "faults": flags["Fault"], "warnings": flags["Warn"], "events": flags["Event"],
            "temperature_c": float(values["Temperature"]), "can_tec": int(values["CanTec"]),
            "can_rec": int(values["CanRec"]), "faulted_channels": int(values["FaultedChannels"])}


def decode_signals(db, frame_id: int, data: bytes) -> tuple[str | None, dict | None]:
    """(message name, signals with value-table names) or (None, None) for an unknown/bad frame."""
    try:
        msg = db.get_message_by_frame_id(frame_id)
    except KeyError:
        return None, None
    try:
        values = msg.decode(bytes(data), decode_choices=True)
    except Exception:   # a frame that does not fit its DBC message: shown raw (cantools raises several types)
        return msg.name, None
    return msg.name, {k: (str(v) if not isinstance(v, (int, float)) else v) for k, v in values.items()}
