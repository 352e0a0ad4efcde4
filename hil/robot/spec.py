"""Robot descriptions as data: a TOML file -> ``RobotSpec`` (validated, one-line errors).

A robot file lists its MCUs (DBC node, channels and the joints they drive, differential pairs,
firmware tunables), the actuators (overrides of ``pdu_model.LeadScrewActuatorParams``), the plant
and the bus traffic: ``[traffic] profile = "NAME"`` names one of the DBC's traffic profiles
(message -> cycle time in ms, ``dbc.profile``: what ``hil bus-load --robot`` counts and what the
Brain and the MCUs send); without it every periodic message runs at its DBC GenMsgCycleTime. Bundled robots live in ``hil/robots/NAME.toml``; any path works too.

``extends = "NAME|PATH"`` starts from another robot file (each top-level key here replaces its).
``[bus]`` says what the robot's bus must be: ``bitrate_bps`` (nominal) and, for a robot whose
profile sends CAN FD frames, ``data_bitrate_bps`` (the data phase's rate, BRS); a robot is built
only on a bus that matches (``hil.robot.build_robot``). Without it any classic bus will do.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import dbc
from pdu_model import LeadScrewActuatorParams

PLANT_KINDS = ("posture", "biped")

# The keys each table of a robot file may hold; anything else is a typo and is refused (a misspelt
# key would otherwise leave its default in force without a word).
TOP_KEYS = ("name", "description", "plant", "mcu", "actuator", "traffic", "bus")
PLANT_KEYS = ("kind", "step_us")
MCU_KEYS = ("node", "channel", "differential", "foot", "watchdog_ms", "control_period_us",
            "current_loop_divider", "supply_v")
CHANNEL_KEYS = ("joint", "plant_joint", "actuator", "tunables")
PAIR_KEYS = ("pitch", "roll", "roll_ratio")


@dataclass(frozen=True)
class ChannelSpec:
    joint: str                   # DBC joint name: message prefix + signal prefix, "LeftLeg_AnklePitch"
    plant_joint: str             # the plant's joint: "ankle_pitch"/"ankle_roll" (posture), sim.biped names
    actuator: str                # key of [actuator.NAME]
    tunables: dict = field(default_factory=dict)   # mcu_emulator.config.ChannelTunables overrides


@dataclass(frozen=True)
class PairSpec:
    pitch: str                   # joint names (of this MCU's channels)
    roll: str
    roll_ratio: float = 1.0      # k = b / a: roll offset over pitch lever (pdu_model.DifferentialPairParams)


@dataclass(frozen=True)
class McuSpec:
    node: str                    # DBC node name, "MCU_LEFT_LEG"
    channels: tuple[ChannelSpec, ...]
    differential: tuple[PairSpec, ...] = ()
    foot: str | None = None      # "left"/"right": the plant foot whose corner forces this MCU reads
    watchdog_ms: float = 50.0
    control_period_us: int = 1000
    current_loop_divider: int = 10
    supply_v: float = 24.0

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(c.joint for c in self.channels)


@dataclass(frozen=True)
class PlantSpec:
    kind: str                    # "posture" (sim.posture, the paper's one-leg model) or "biped"
    step_us: int = 1000
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BusSpec:
    """The bus a robot needs (None: any)."""
    bitrate_bps: int | None = None
    data_bitrate_bps: int | None = None   # CAN FD data phase; None: classic CAN

    @property
    def world_kwargs(self) -> dict:
        """``hil.world.get_world`` arguments for a new channel of this bus."""
        out = {} if self.bitrate_bps is None else {"bitrate": self.bitrate_bps}
        if self.data_bitrate_bps is not None:
            out.update(fd=True, data_bitrate=self.data_bitrate_bps)
        return out


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    plant: PlantSpec
    mcus: tuple[McuSpec, ...]
    actuators: dict              # name -> LeadScrewActuatorParams
    traffic_ms: dict             # DBC message name -> cycle time (ms), from the profile
    source: str                  # the file it came from
    traffic_profile: str | None = None   # the DBC traffic profile named in [traffic]
    bus: BusSpec = BusSpec()

    @property
    def fd_messages(self) -> tuple[str, ...]:
        """The CAN FD messages of the robot's traffic (its profile's)."""
        return fd_messages(self.traffic_ms)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j for m in self.mcus for j in m.joint_names)

    def mcu_of(self, joint: str) -> McuSpec:
        for m in self.mcus:
            if joint in m.joint_names:
                return m
        raise KeyError(joint)


def fd_messages(names) -> tuple[str, ...]:
    """Those of the DBC message ``names`` that are CAN FD frames (``VFrameFormat``)."""
    from dbc.codec import robot
    codec = robot()
    return tuple(n for n in names if n in codec and codec[n].is_fd)


def bundled_robots() -> list[str]:
    folder = resources.files("hil") / "robots"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def robot_path(name_or_path: str | Path) -> Path:
    """A bundled robot's file (by name) or the given path; ValueError when neither exists."""
    text = str(name_or_path)
    if text in bundled_robots():
        return Path(str(resources.files("hil") / "robots" / f"{text}.toml"))
    path = Path(text)
    if path.suffix == ".toml" and path.is_file():
        return path
    raise ValueError(f"robot {text!r}: not a bundled robot ({', '.join(bundled_robots())}) "
                     "and not a .toml file; give one of those names or the path of a robot .toml (copy "
                     "hil/robots/posture_leg.toml to start one)")


def unknown_key_message(key: str, known, where: str) -> str:
    """One line naming the misspelt ``key``, the nearest valid one (difflib) and the valid ones."""
    known = list(known)
    near = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return f"{where}: unknown field {key!r}{hint} (valid: {', '.join(known) or 'none'})"


def _check_keys(table, known, where: str) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    for key in table:
        if key not in known:
            raise ValueError(unknown_key_message(key, known, where))


def _dataclass_with(obj, overrides: dict, where: str):
    """``obj`` (a frozen dataclass) with fields replaced from a nested dict, recursively."""
    names = {f.name: f for f in dataclasses.fields(obj)}
    _check_keys(overrides, names, where)
    changes = {}
    for key, value in overrides.items():
        current = getattr(obj, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f"{where}.{key}: expected a table")
            changes[key] = _dataclass_with(current, value, f"{where}.{key}")
        else:
            if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if type(value) is not type(current):
                raise ValueError(f"{where}.{key}: expected {type(current).__name__}, got {value!r}")
            changes[key] = value
    try:
        return dataclasses.replace(obj, **changes)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def _actuator(name: str, table: dict, where: str) -> LeadScrewActuatorParams:
    table = dict(table)
    # Degrees are friendlier in a file; the model takes radians.
    linkage = dict(table.get("linkage", {}))
    if "angle_offset_deg" in linkage:
        linkage["angle_offset_rad"] = math.radians(float(linkage.pop("angle_offset_deg")))
    screw = dict(table.get("screw", {}))
    if "thread_half_angle_deg" in screw:
        screw["thread_half_angle_rad"] = math.radians(float(screw.pop("thread_half_angle_deg")))
    if linkage:
        table["linkage"] = linkage
    if screw:
        table["screw"] = screw
    return _dataclass_with(LeadScrewActuatorParams(), table, f"{where}: actuator.{name}")


def _tunables(table, where: str) -> dict:
    """A channel's ``tunables``: only ``mcu_emulator.config.ChannelTunables`` fields."""
    from mcu_emulator.config import ChannelTunables
    _check_keys(table, [f.name for f in dataclasses.fields(ChannelTunables)], where)
    return dict(table)


def _require(table: dict, key: str, kind, where: str):
    if key not in table:
        raise ValueError(f"{where}: missing {key!r}")
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind):
        raise ValueError(f"{where}.{key}: expected {kind.__name__}, got {value!r}")
    return value


def parse_robot(doc: dict, source: str = "<dict>") -> RobotSpec:
    where = Path(source).name
    _check_keys(doc, TOP_KEYS, where)
    name = _require(doc, "name", str, where)
    actuators = {k: _actuator(k, v, where) for k, v in doc.get("actuator", {}).items()}
    if not actuators:
        raise ValueError(f"{where}: no [actuator.NAME] table")
    plant_doc = dict(doc.get("plant", {}))
    kind = _require(plant_doc, "kind", str, f"{where}: plant")
    if kind not in PLANT_KINDS:
        raise ValueError(f"{where}: plant.kind must be one of {', '.join(PLANT_KINDS)}, got {kind!r}")
    from hil.robot.plants import PLANTS
    _check_keys(plant_doc, PLANT_KEYS + PLANTS[kind].OPTIONS, f"{where}: plant")
    step_us = plant_doc.pop("step_us", 1000)
    plant_doc.pop("kind")
    if not isinstance(step_us, int) or step_us <= 0:
        raise ValueError(f"{where}: plant.step_us must be a positive integer")
    mcus = []
    seen_joints: set[str] = set()
    for i, m in enumerate(doc.get("mcu", [])):
        w = f"{where}: mcu[{i}]"
        _check_keys(m, MCU_KEYS, w)
        node = _require(m, "node", str, w)
        channels = []
        for j, c in enumerate(m.get("channel", [])):
            wc = f"{w}.channel[{j}]"
            _check_keys(c, CHANNEL_KEYS, wc)
            joint = _require(c, "joint", str, wc)
            if joint in seen_joints:
                raise ValueError(f"{wc}: joint {joint!r} listed twice")
            seen_joints.add(joint)
            act = _require(c, "actuator", str, wc)
            if act not in actuators:
                raise ValueError(f"{wc}: unknown actuator {act!r} (defined: {', '.join(actuators)})")
            channels.append(ChannelSpec(joint=joint, plant_joint=_require(c, "plant_joint", str, wc),
                                        actuator=act, tunables=_tunables(c.get("tunables", {}), f"{wc}.tunables")))
        if not 1 <= len(channels) <= 16:
            raise ValueError(f"{w}: needs 1..16 channels, got {len(channels)}")
        pairs = []
        names = [c.joint for c in channels]
        for k, p in enumerate(m.get("differential", [])):
            _check_keys(p, PAIR_KEYS, f"{w}.differential[{k}]")
            pair = PairSpec(pitch=_require(p, "pitch", str, w), roll=_require(p, "roll", str, w),
                            roll_ratio=float(p.get("roll_ratio", 1.0)))
            if not (math.isfinite(pair.roll_ratio) and pair.roll_ratio > 0):
                raise ValueError(f"{w}: differential roll_ratio must be > 0")
            for joint in (pair.pitch, pair.roll):
                if joint not in names:
                    raise ValueError(f"{w}: differential pair joint {joint!r} is not a channel of this MCU")
            pairs.append(pair)
        foot = m.get("foot")
        if foot not in (None, "left", "right"):
            raise ValueError(f"{w}.foot: expected 'left' or 'right', got {foot!r}")
        mcu = McuSpec(node=node, channels=tuple(channels), differential=tuple(pairs), foot=foot,
                      watchdog_ms=float(m.get("watchdog_ms", 50.0)),
                      control_period_us=int(m.get("control_period_us", 1000)),
                      current_loop_divider=int(m.get("current_loop_divider", 10)),
                      supply_v=float(m.get("supply_v", 24.0)))
        if mcu.control_period_us * 1000 % mcu.current_loop_divider:
            raise ValueError(f"{w}: control period must split evenly into current_loop_divider sub-steps")
        if mcu.control_period_us % step_us and step_us % mcu.control_period_us:
            raise ValueError(f"{w}: control period and plant step must be multiples of each other")
        mcus.append(mcu)
    if not mcus:
        raise ValueError(f"{where}: no [[mcu]] entries")
    profile_name, traffic = _traffic(doc.get("traffic", {}), where)
    bus = _bus(doc.get("bus", {}), where, fd_messages(traffic), profile_name)
    return RobotSpec(name=name, description=str(doc.get("description", "")),
                     plant=PlantSpec(kind=kind, step_us=step_us, options=plant_doc),
                     mcus=tuple(mcus), actuators=actuators,
                     traffic_ms={k: float(v) for k, v in traffic.items()}, source=source,
                     traffic_profile=profile_name, bus=bus)


def _bus(doc, where: str, fd: tuple[str, ...], profile_name: str | None) -> BusSpec:
    """``[bus]``: ``bitrate_bps``, ``data_bitrate_bps`` (needed, and only allowed, with CAN FD traffic)."""
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: [bus] must be a table (bitrate_bps, data_bitrate_bps)")
    other = sorted(set(doc) - {"bitrate_bps", "data_bitrate_bps"})
    if other:
        raise ValueError(f"{where}: bus.{other[0]}: unknown field (known: bitrate_bps, data_bitrate_bps)")
    values = {}
    for key in ("bitrate_bps", "data_bitrate_bps"):
        value = doc.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value <= 0):
            raise ValueError(f"{where}: bus.{key} must be a positive integer (bit/s), got {value!r}")
        values[key] = value
    nominal, data = values["bitrate_bps"], values["data_bitrate_bps"]   # their ratio: SimBus checks it
    if fd and data is None:
        raise ValueError(f"{where}: traffic profile {profile_name} sends CAN FD frames ({fd[0]}, ...); "
                         f"give the bus's data phase rate as bus.data_bitrate_bps")
    if data is not None and not fd:
        raise ValueError(f"{where}: bus.data_bitrate_bps is for CAN FD traffic; the traffic sends none")
    return BusSpec(nominal, data)


def _traffic(doc, where: str) -> tuple[str | None, dict]:
    """``[traffic]``: ``profile = "NAME"``, one of the DBC's profiles (cycle times live there)."""
    if not isinstance(doc, dict):
        raise ValueError(f"{where}: [traffic] must be a table with profile = \"NAME\"")
    other = sorted(set(doc) - {"profile"})
    if other:
        raise ValueError(f"{where}: traffic.{other[0]}: cycle times live in the DBC's traffic profiles; "
                         f"name one with traffic.profile (known: {', '.join(dbc.profile_names())})")
    if "profile" not in doc:
        return None, {}
    name = doc["profile"]
    if not isinstance(name, str):
        raise ValueError(f"{where}: traffic.profile must be a profile name (a string), got {name!r}")
    try:
        return name, dbc.profile(name)
    except ValueError as exc:
        raise ValueError(f"{where}: traffic.{exc}") from None


def load_robot_spec(name_or_path: str | Path) -> RobotSpec:
    """Parse a bundled robot (``posture_leg``, ``biped15``) or a robot TOML file."""
    if isinstance(name_or_path, RobotSpec):
        return name_or_path
    path = robot_path(name_or_path)
    return parse_robot(_read_robot(path, ()), str(path))


def _read_robot(path: Path, seen: tuple[Path, ...]) -> dict:
    """The file's tables; ``extends = "NAME|PATH"`` starts from that robot's, each top-level key
    given here replacing the base's (a table as a whole)."""
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    base = doc.pop("extends", None)
    if base is None:
        return doc
    if not isinstance(base, str):
        raise ValueError(f"{path.name}: extends must be a robot name or path, got {base!r}")
    base_path = robot_path(base)
    if base_path in seen or base_path == path:
        raise ValueError(f"{path.name}: extends {base!r} goes round in a circle")
    return {**_read_robot(base_path, (*seen, path)), **doc}
