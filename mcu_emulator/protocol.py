"""The frames one MCU node sends and receives, found in the DBC, with fast struct/bit packing.

The hot-path frames are packed with plain integer arithmetic (little-endian Intel signals) and
checked against cantools in tests/unit/test_mcu_protocol.py. ``NodeProtocol.from_db`` finds the
node's messages by the naming plan of ``dbc/build_robot_dbc.py``: ``<Prefix>_Setpoint<p>``
(received), ``<Prefix>_JointState<p>``, ``<Foot>_Corners``, ``<Foot>_Wrench``, ``<Prefix>_Status``,
``<Prefix>_Counters``, ``<Prefix>_ConfigResponse`` (sent), ``<Prefix>_ConfigRequest`` (received),
and the broadcast ``EStop``, ``Nmt``, ``Sync``.
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field

_PAIR_RE = re.compile(r"_(Setpoint|JointState)(\d+)$")

# Scalings as in robot.dbc.
SETPOINT_SCALE = {1: 0.01, 2: 0.01, 3: 0.002}      # DUTY %, POSITION deg, TORQUE Nm per raw
SETPOINT_RANGE = {1: 100.0, 2: 180.0, 3: 60.0}     # DBC [min|max] = +/- these
JS_POS_DEG, JS_VEL_DEG_S, JS_CUR_A = 0.05, 0.5, 0.05
FOOT_N, WRENCH_FZ_N, WRENCH_M_NM = 0.02, 0.05, 0.002
CONFIG_REQUEST = struct.Struct("<BBfB")     # cmd|channel<<4, parameter, value, sequence
CONFIG_RESPONSE = struct.Struct("<BBfBB")   # ... + result
COUNTERS = struct.Struct("<HHHBB")
INT16X4 = struct.Struct("<hhhh")
INT16X3 = struct.Struct("<hhh")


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
    config_request_id: int
    config_response_id: int
    periodic: tuple[PeriodicTx, ...]
    joints_per_pair: dict[int, int] = field(default_factory=dict)

    @classmethod
    def from_db(cls, db, node_name: str, cycle_overrides_ms: dict | None = None) -> "NodeProtocol":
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
            if not (isinstance(cycle, (int, float)) and cycle > 0):
                raise ValueError(f"tx_cycle_ms: cycle time of {name!r} must be > 0 ms, got {cycle!r}")
        for name in ("EStop", "Nmt", "Sync"):
            if name not in by_name:
                raise ValueError(f"db: message {name!r} missing")
        setpoints, periodic, joints_per_pair = {}, [], {}
        request = response = None
        for m in db.messages:
            sent = node_name in m.senders
            received = node_name in m.receivers or any(node_name in s.receivers for s in m.signals)
            match = _PAIR_RE.search(m.name)
            cycle = overrides.get(m.name, m.cycle_time)
            if match and match.group(1) == "Setpoint" and received and not sent:
                pair = int(match.group(2))
                setpoints[m.frame_id] = (pair, (m.length - 1) // 2)
            elif match and sent:
                pair = int(match.group(2))
                joints_per_pair[pair] = m.length // 4
                periodic.append(PeriodicTx(m.name, m.frame_id, cycle, "JointState", pair))
            elif sent and m.name.endswith(("_Corners", "_Wrench", "_Status", "_Counters")):
                periodic.append(PeriodicTx(m.name, m.frame_id, cycle, m.name.rsplit("_", 1)[1]))
            elif sent and m.name.endswith("_ConfigResponse"):
                response = m.frame_id
            elif received and m.name.endswith("_ConfigRequest"):
                request = m.frame_id
        if request is None or response is None:
            raise ValueError(f"db: no ConfigRequest/ConfigResponse for {node_name!r}")
        for tx in periodic:
            if not tx.cycle_ms or tx.cycle_ms <= 0:
                raise ValueError(f"db: periodic message {tx.name!r} has no cycle time")
        return cls(node_name, int(attr.value), by_name["EStop"].frame_id, by_name["Nmt"].frame_id,
                   by_name["Sync"].frame_id, setpoints, request, response,
                   tuple(sorted(periodic, key=lambda t: t.frame_id)), joints_per_pair)


def _clamp(v: int, lo: int, hi: int) -> int:
    return lo if v < lo else hi if v > hi else v


def pack_joint_state(angles_deg, velocities_deg_s, currents_a) -> bytes:
    """One JointState frame: per joint a 32-bit word (13-bit angle, 11-bit velocity, 8-bit current)."""
    out = bytearray()
    for a, v, i in zip(angles_deg, velocities_deg_s, currents_a):
        p = _clamp(round(a / JS_POS_DEG), -4096, 4095) & 0x1FFF
        w = _clamp(round(v / JS_VEL_DEG_S), -1024, 1023) & 0x7FF
        c = _clamp(round(i / JS_CUR_A), -128, 127) & 0xFF
        out += (p | (w << 13) | (c << 24)).to_bytes(4, "little")
    return bytes(out)


def pack_corners(forces_n) -> bytes:
    return INT16X4.pack(*(_clamp(round(f / FOOT_N), -32768, 32767) for f in forces_n))


def pack_wrench(fz_n: float, mx_nm: float, my_nm: float) -> bytes:
    return INT16X3.pack(_clamp(round(fz_n / WRENCH_FZ_N), -32768, 32767),
                        _clamp(round(mx_nm / WRENCH_M_NM), -32768, 32767),
                        _clamp(round(my_nm / WRENCH_M_NM), -32768, 32767))


def pack_status(state: int, heartbeat: int, flag_bits: int, temperature_c: float, tec: int,
                rec: int, faulted_channels: int) -> bytes:
    temp = _clamp(round(temperature_c), -128, 127) & 0xFF
    return bytes((
        (state & 0x0F) | ((heartbeat & 0x0F) << 4),
        flag_bits & 0xFF, (flag_bits >> 8) & 0xFF, temp,
        _clamp(tec, 0, 255), _clamp(rec, 0, 255),
        faulted_channels & 0xFF, (faulted_channels >> 8) & 0xFF))


def pack_counters(malformed: int, clamped: int, rejected: int, watchdog_trips: int,
                  last_result: int, bus_off_events: int = 0) -> bytes:
    return COUNTERS.pack(min(malformed, 0xFFFF), min(clamped, 0xFFFF), min(rejected, 0xFFFF),
                         min(watchdog_trips, 0xFF), (last_result & 0x0F) | (min(bus_off_events, 0x0F) << 4))


def pack_config_response(command: int, channel: int, parameter: int, value: float,
                         sequence: int, result: int) -> bytes:
    return CONFIG_RESPONSE.pack((command & 0x0F) | ((channel & 0x0F) << 4), parameter & 0xFF,
                                value, sequence & 0xFF, result & 0xFF)
