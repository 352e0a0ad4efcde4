"""The frames one MCU node sends and receives, compiled from the DBC by ``dbc.codec``.

Nothing here writes a layout, scale or value down: the packers below are ``dbc.codec`` functions
compiled from ``robot.dbc``, and the constants are read from it. ``NodeProtocol.from_db`` finds the
node's messages by the naming plan of ``dbc/build_robot_dbc.py``: ``<Prefix>_Setpoint<p>``
(received), ``<Prefix>_JointState<p>``, ``<Foot>_Corners``, ``<Foot>_Wrench``, ``<Prefix>_Status``,
``<Prefix>_Counters``, ``<Prefix>_Heartbeat``, ``<Prefix>_Emcy``, ``<Prefix>_SdoResponse`` (sent),
``<Prefix>_SdoRequest`` (received), and the broadcast ``EStop``, ``Nmt``, ``Sync``. Every message of a kind has the same layout (checked
when this module loads), so the packers take no message argument.

CAN FD frames (a node's every pair in one frame): ``<Prefix>_Setpoints`` (received; ``Pair<p>_Mode``
and each joint's ``_Duty``/``_Position``/``_Torque``) and ``<Prefix>_JointStates`` (sent when the
traffic profile gives it a cycle time). Their layouts differ per node, so ``NodeProtocol`` carries
their compiled unpackers and packer (``FdSetpoints``, ``FdJointStates``), found by DBC name.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from dbc.codec import Codec, Span, robot

_PAIR_RE = re.compile(r"_(Setpoint|JointState)(\d+)$")
_KIND_RE = re.compile(r"_(Setpoint|JointState|Corners|Wrench|Status|Counters|Heartbeat|Emcy|SdoRequest|SdoResponse)\d*$")
_CODEC = robot()


def _messages_of(kind: str) -> list:
    return [_CODEC[n] for n in _CODEC.names() if (m := _KIND_RE.search(n)) and m.group(1) == kind]


def _joints_in(message) -> int:
    """Joints a Setpoint/JointState message (cantools or codec) carries: its ``<Joint>_Position``
    signals."""
    names = message.signals if isinstance(message.signals, dict) else [s.name for s in message.signals]
    return sum(1 for n in names if n.endswith("_Position"))


def _layout_key(mc) -> tuple:
    """A message's layout without the signals' names (two messages of one kind must agree)."""
    return mc.length, tuple((s.start, s.length, s.signed, s.is_float, s.scale, s.offset,
                             s.minimum, s.maximum, tuple(sorted(s.choices.items())), s.multiplexer_ids)
                            for s in mc.signals.values())


def _one_layout(kind: str, by=lambda mc: 0) -> dict:
    """Representative message per ``by`` key among the messages of ``kind``; ValueError if two
    with the same key differ in layout."""
    out: dict = {}
    for mc in _messages_of(kind):
        key = by(mc)
        if key in out and _layout_key(out[key]) != _layout_key(mc):
            raise ValueError(f"robot.dbc: {mc.name} is laid out unlike {out[key].name}")
        out.setdefault(key, mc)
    if not out:
        raise ValueError(f"robot.dbc: no {kind} message")
    return out


# ---------------------------------------------------------------- value tables (from the DBC)
_SETPOINT = _one_layout("Setpoint", by=_joints_in)
_SETPOINT_ANY = next(iter(_SETPOINT.values()))
MODES: dict[str, int] = _SETPOINT_ANY.choices(_SETPOINT_ANY.multiplexer)        # OFF, DUTY, ...
NMT_COMMANDS: dict[str, int] = _CODEC.choices("Command", "Nmt")                  # START, ...
NMT_ALL_NODES: int = _CODEC.choices("NodeId", "Nmt")["ALL"]
STATES: dict[str, int] = _CODEC.choices("State")                                 # BOOT, ...
_SDO_REQUEST = _one_layout("SdoRequest")[0]
_SDO_RESPONSE = _one_layout("SdoResponse")[0]
SDO_CLIENT_COMMANDS: dict[str, int] = _SDO_REQUEST.choices(_SDO_REQUEST.multiplexer)     # UPLOAD, ...
SDO_SERVER_COMMANDS: dict[str, int] = _SDO_RESPONSE.choices(_SDO_RESPONSE.multiplexer)
SDO_ABORT_CODES: dict[str, int] = _SDO_RESPONSE.choices("AbortCode")
_HEARTBEAT = _one_layout("Heartbeat")[0]
NMT_STATES: dict[str, int] = _HEARTBEAT.choices("NmtState")                      # BOOT_UP, ...
_EMCY = _one_layout("Emcy")[0]
EMCY_ERROR_CODES: dict[str, int] = _EMCY.choices("ErrorCode")
_COUNTERS = _one_layout("Counters")[0]
CONFIG_RESULTS: dict[str, int] = _COUNTERS.choices("LastConfigResult")          # OK, ...

# Setpoint scaling per Mode: raw -> value factor and the DBC's symmetric [min|max] span.
SETPOINT_SCALE: dict[int, float] = {}
SETPOINT_RANGE: dict[int, float] = {}
for _mode in _SETPOINT_ANY.mux_values():
    _sigs = {(s.scale, s.maximum, -s.minimum) for s in _SETPOINT_ANY.signals.values()
             if s.multiplexer_ids and _mode in s.multiplexer_ids}
    if len(_sigs) != 1 or len({v for v in next(iter(_sigs))[1:]}) != 1:
        raise ValueError(f"robot.dbc: Setpoint Mode {_mode} signals differ in scale or are not symmetric")
    SETPOINT_SCALE[_mode], SETPOINT_RANGE[_mode], _ = next(iter(_sigs))

# ---------------------------------------------------------------- packers (compiled from the DBC)
_JOINT_STATE = _one_layout("JointState", by=_joints_in)
_JOINT_STATE_PACK = {n: mc.packer() for n, mc in _JOINT_STATE.items()}
_js = _JOINT_STATE[min(_JOINT_STATE)]
_js_first = [s for s in _js.signals.values()][:3]       # position, velocity, current of joint 0
JS_POS_DEG, JS_VEL_DEG_S, JS_CUR_A = (s.scale for s in _js_first)

_CORNERS = _one_layout("Corners")[0]
_WRENCH = _one_layout("Wrench")[0]
FOOT_N = _CORNERS.signal(next(iter(_CORNERS.signals))).scale
_pack_corners = _CORNERS.packer()
pack_wrench = _WRENCH.packer()
pack_wrench.__doc__ = "Wrench frame from (Fz N, Mx Nm, My Nm)."

_STATUS = _one_layout("Status")[0]
STATUS_FLAGS: tuple[str, ...] = tuple(n for n in _STATUS.signals if n.split("_")[0] in ("Fault", "Warn", "Event"))
_STATUS_FIELDS = ("State", "HeartbeatCounter", Span(STATUS_FLAGS), "Temperature", "CanTec", "CanRec",
                  "FaultedChannels")
pack_status = _STATUS.packer(_STATUS_FIELDS, raw=("CanTec", "CanRec"),
                             wrap=("State", "HeartbeatCounter", "FaultedChannels"))
pack_status.__doc__ = ("Status frame from (state, heartbeat, flag bits (bit i = STATUS_FLAGS[i]), "
                       "temperature degC, TEC, REC, faulted-channel mask).")

pack_counters = _COUNTERS.packer(raw=tuple(_COUNTERS.signals))
pack_counters.__doc__ = "Counters frame; every counter saturates at its field's maximum."

pack_heartbeat = _HEARTBEAT.packer(raw=("NmtState",))
pack_heartbeat.__doc__ = "Heartbeat frame from (NMT state byte,)."
EMCY_FAULT_FLAGS: tuple[str, ...] = tuple(n for n in _EMCY.signals if n.startswith("Fault_"))
pack_emcy = _EMCY.packer(("ErrorCode", "ErrorRegister", Span(EMCY_FAULT_FLAGS), "FaultedChannels",
                          "Temperature"), raw=("ErrorCode", "ErrorRegister"), wrap=("FaultedChannels",))
pack_emcy.__doc__ = ("EMCY frame from (error code, error register, fault bits (bit i = "
                     "EMCY_FAULT_FLAGS[i]), faulted-channel mask, temperature degC).")

# SDO (CiA 301 7.2.4.3.3-7): the server's expedited upload answer, download acknowledgement, abort.
_SDO_HEAD = ("SizeIndicated", "Expedited", "EmptyBytes")
pack_sdo_upload = _SDO_RESPONSE.packer((*_SDO_HEAD, "Index", "SubIndex", "Data"),
                                       raw=(*_SDO_HEAD, "Index", "SubIndex", "Data"),
                                       mux=SDO_SERVER_COMMANDS["UPLOAD"])
pack_sdo_upload.__doc__ = "SdoResponse UPLOAD from (1, 1, 4 - size, index, subindex, data bits)."
pack_sdo_download_ack = _SDO_RESPONSE.packer(("Index", "SubIndex"), raw=("Index", "SubIndex"),
                                             mux=SDO_SERVER_COMMANDS["DOWNLOAD"])
pack_sdo_download_ack.__doc__ = "SdoResponse DOWNLOAD (the write acknowledged) from (index, subindex)."
pack_sdo_abort = _SDO_RESPONSE.packer(("Index", "SubIndex", "AbortCode"),
                                      raw=("Index", "SubIndex", "AbortCode"),
                                      mux=SDO_SERVER_COMMANDS["ABORT"])
pack_sdo_abort.__doc__ = "SdoResponse ABORT from (index, subindex, abort code)."

# ---------------------------------------------------------------- unpackers of the received frames
_SDO_REQUEST_FIELDS = (_SDO_REQUEST.multiplexer, *_SDO_HEAD, "Index", "SubIndex", "Data")
unpack_sdo_request = _SDO_REQUEST.unpacker(_SDO_REQUEST_FIELDS, raw=_SDO_REQUEST_FIELDS)
unpack_sdo_request.__doc__ = ("SdoRequest -> (client command, size indicated, expedited, empty bytes, "
                              "index, subindex, data bits).")
unpack_nmt = _CODEC["Nmt"].unpacker(raw=_CODEC["Nmt"].signal_names())
unpack_nmt.__doc__ = "Nmt -> (command, node id)."
unpack_estop = _CODEC["EStop"].unpacker(raw=_CODEC["EStop"].signal_names())
unpack_estop.__doc__ = "EStop -> (engage,)."
# joints in the frame -> Setpoint frame -> (mode,); joints -> mode -> frame -> the raw values (the
# firmware core scales and clamps them: mcu_emulator.core.setpoint_rows)
SETPOINT_MODE = {n: mc.unpacker((mc.multiplexer,), raw=(mc.multiplexer,)) for n, mc in _SETPOINT.items()}
SETPOINT_RAW = {n: {mode: mc.unpacker(fields, raw=fields)
                    for mode in mc.mux_values()
                    for fields in [[f for f in mc.signal_names(mode) if f != mc.multiplexer]]}
                for n, mc in _SETPOINT.items()}


def pack_joint_state(angles_deg, velocities_deg_s, currents_a) -> bytes:
    """One JointState frame for 1 or 2 joints (the DBC's JointState layouts); out-of-range values
    saturate."""
    if len(angles_deg) == 2:
        return _JOINT_STATE_PACK[2](angles_deg[0], velocities_deg_s[0], currents_a[0],
                                    angles_deg[1], velocities_deg_s[1], currents_a[1])
    return _JOINT_STATE_PACK[len(angles_deg)](
        *[v for joint in zip(angles_deg, velocities_deg_s, currents_a) for v in joint])


def pack_corners(forces_n) -> bytes:
    """Corners frame from the four corner forces (N, the DBC's corner order)."""
    return _pack_corners(*forces_n)


# Mode -> the Setpoint signal suffix that acts in it ("Duty", "Position", "Torque"), from the DBC.
MODE_FIELDS: dict[int, str] = {}
for _mode in _SETPOINT_ANY.mux_values():
    _suffixes = {n.rsplit("_", 1)[1] for n in _SETPOINT_ANY.signal_names(_mode) if n != _SETPOINT_ANY.multiplexer}
    if len(_suffixes) != 1:
        raise ValueError(f"robot.dbc: Setpoint Mode {_mode} signals differ in kind: {sorted(_suffixes)}")
    MODE_FIELDS[_mode] = _suffixes.pop()


def _pair_joints(db, prefix: str) -> list[tuple[int, list[str]]]:
    """(pair, joint signal prefixes in frame order) of the node's classic ``<Prefix>_Setpoint<p>``."""
    out = []
    for m in db.messages:
        match = _PAIR_RE.search(m.name)
        if match and match.group(1) == "Setpoint" and m.name == f"{prefix}_Setpoint{match.group(2)}":
            positions = sorted((s for s in m.signals if s.name.endswith("_Position")), key=lambda s: s.start)
            out.append((int(match.group(2)), [s.name[:-len("_Position")] for s in positions]))
    return sorted(out)


@dataclass(frozen=True)
class FdSetpoints:
    """A node's ``<Prefix>_Setpoints`` CAN FD frame, compiled: ``unpack_modes(data)`` -> every
    pair's raw Mode; ``raw_values[pair][mode](data)`` -> that pair's joint values in that mode,
    unscaled (the firmware core scales and clamps them: ``mcu_emulator.core.setpoint_rows``), in
    slot order."""
    frame_id: int
    length: int
    unpack_modes: object
    raw_values: tuple[dict, ...]

    @classmethod
    def from_db(cls, db, message) -> "FdSetpoints":
        mc = Codec.of(db)[message.name]
        prefix = message.name[:-len("_Setpoints")]
        pairs = _pair_joints(db, prefix)
        modes = tuple(f"Pair{p}_Mode" for p, _ in pairs)
        fields = [{mode: [f"{j}_{field}" for j in joints] for mode, field in MODE_FIELDS.items()}
                  for _, joints in pairs]
        raw_values = tuple({mode: mc.unpacker(f, raw=f) for mode, f in by_mode.items()} for by_mode in fields)
        return cls(mc.frame_id, mc.length, mc.unpacker(modes, raw=modes), raw_values)


@dataclass(frozen=True)
class FdJointStates:
    """A node's ``<Prefix>_JointStates`` CAN FD frame: ``pack(*values)`` over ``channels`` (the
    MCU channel of each joint in frame order), position/velocity/current per joint."""
    frame_id: int
    channels: tuple[int, ...]
    pack: object

    @classmethod
    def from_db(cls, db, message) -> "FdJointStates":
        mc = Codec.of(db)[message.name]
        joints = [(2 * p + k, j) for p, names in _pair_joints(db, message.name[:-len("_JointStates")])
                  for k, j in enumerate(names)]
        fields = [f"{j}_{q}" for _, j in joints for q in ("Position", "Velocity", "Current")]
        return cls(mc.frame_id, tuple(c for c, _ in joints), mc.packer(fields))


@dataclass(frozen=True)
class PeriodicTx:
    name: str
    frame_id: int
    cycle_ms: float
    kind: str           # "JointState", "Corners", "Wrench", "Status", "Counters"
    pair: int = -1


@dataclass(frozen=True)
class NodeProtocol:
    node_name: str
    node_id: int
    estop_id: int
    nmt_id: int
    sync_id: int
    setpoint_ids: dict[int, tuple[int, int]]       # frame id -> (pair, joints in frame)
    sdo_request_id: int
    sdo_response_id: int
    periodic: tuple[PeriodicTx, ...]
    joints_per_pair: dict[int, int] = field(default_factory=dict)
    heartbeat_id: int = 0
    heartbeat_ms: float = 0.0      # the producer heartbeat time at power-on (1017h; 0 = none)
    emcy_id: int = 0
    setpoints_fd: FdSetpoints | None = None        # <Prefix>_Setpoints, if the DBC has it
    joint_states_fd: FdJointStates | None = None   # <Prefix>_JointStates, if the profile sends it

    @classmethod
    def from_db(cls, db, node_name: str, cycle_overrides_ms: dict | None = None) -> "NodeProtocol":
        """The node's frames; ``cycle_overrides_ms`` maps a message to its cycle time (ms) in place
        of the DBC's GenMsgCycleTime, or to None: not sent (a traffic profile that leaves it out;
        the Status cannot be left out; a profile without the Heartbeat powers on with 1017h = 0)."""
        overrides = dict(cycle_overrides_ms or {})
        nodes = {n.name: n for n in db.nodes}
        if node_name not in nodes:
            raise ValueError(f"node_name: {node_name!r} is not a node of the DBC")
        attr = nodes[node_name].dbc.attributes.get("NodeId") if nodes[node_name].dbc else None
        if attr is None:
            raise ValueError(f"node_name: DBC node {node_name!r} has no NodeId attribute")
        by_name = {m.name: m for m in db.messages}
        for name, cycle in overrides.items():
            if name not in by_name:
                raise ValueError(f"tx_cycle_ms: unknown message {name!r}")
            if cycle is None and name.endswith("_Status"):
                raise ValueError(f"tx_cycle_ms: {name!r} is the robot's status and cannot be left out")
            if cycle is not None and not (isinstance(cycle, (int, float)) and cycle > 0):
                raise ValueError(f"tx_cycle_ms: cycle time of {name!r} must be > 0 ms, got {cycle!r}")
        for name in ("EStop", "Nmt", "Sync"):
            if name not in by_name:
                raise ValueError(f"db: message {name!r} missing")
        setpoints, periodic, joints_per_pair = {}, [], {}
        request = response = heartbeat = emcy = setpoints_fd = joint_states_fd = None
        heartbeat_ms = 0.0
        for m in db.messages:
            sent = node_name in m.senders
            received = node_name in m.receivers or any(node_name in s.receivers for s in m.signals)
            match = _PAIR_RE.search(m.name)
            cycle = overrides.get(m.name, m.cycle_time)
            if m.name in overrides and cycle is None:
                continue                                   # left out of the traffic profile
            if sent and m.name.endswith("_Heartbeat"):
                heartbeat, heartbeat_ms = m.frame_id, float(cycle or 0.0)
                continue
            if match and match.group(1) == "Setpoint" and received and not sent:
                pair = int(match.group(2))
                setpoints[m.frame_id] = (pair, _joints_in(m))
            elif match and sent:
                pair = int(match.group(2))
                joints_per_pair[pair] = _joints_in(m)
                periodic.append(PeriodicTx(m.name, m.frame_id, cycle, "JointState", pair))
            elif sent and m.name.endswith(("_Corners", "_Wrench", "_Status", "_Counters")):
                periodic.append(PeriodicTx(m.name, m.frame_id, cycle, m.name.rsplit("_", 1)[1]))
            elif received and not sent and m.name.endswith("_Setpoints"):
                setpoints_fd = FdSetpoints.from_db(db, m)
            elif sent and m.name.endswith("_JointStates"):
                if cycle:                                  # sent only in a profile that names it
                    joint_states_fd = FdJointStates.from_db(db, m)
                    periodic.append(PeriodicTx(m.name, m.frame_id, cycle, "JointStates"))
            elif sent and m.name.endswith("_SdoResponse"):
                response = m.frame_id
            elif received and m.name.endswith("_SdoRequest"):
                request = m.frame_id
            elif sent and m.name.endswith("_Emcy"):
                emcy = m.frame_id
        if request is None or response is None or emcy is None:
            raise ValueError(f"db: no SdoRequest/SdoResponse/Emcy for {node_name!r}")
        if heartbeat is None:
            heartbeat = next((m.frame_id for m in db.messages
                              if node_name in m.senders and m.name.endswith("_Heartbeat")), None)
        if heartbeat is None:
            raise ValueError(f"db: no Heartbeat for {node_name!r}")
        for tx in periodic:
            if not tx.cycle_ms or tx.cycle_ms <= 0:
                raise ValueError(f"db: periodic message {tx.name!r} has no cycle time")
        return cls(node_name, int(attr.value), by_name["EStop"].frame_id, by_name["Nmt"].frame_id,
                   by_name["Sync"].frame_id, setpoints, request, response,
                   tuple(sorted(periodic, key=lambda t: t.frame_id)), joints_per_pair,
                   heartbeat, heartbeat_ms, emcy, setpoints_fd, joint_states_fd)
