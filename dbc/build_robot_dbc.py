"""Writes ``dbc/robot.dbc`` from the compact protocol description below.

``robot.dbc`` is the source of truth that everything loads; this script only saves typing the
repetitive per-node, per-pair messages. A test checks that the committed file equals this output,
so edit here and regenerate with ``python -m dbc.build_robot_dbc``.

Each MCU's EDS file (``dbc/eds/<node>.eds``, CiA 306) comes from the object dictionary of
``dbc/objects.py`` and the node plan below: ``python -m hil.canopen_eds`` writes them.

``python -m dbc.build_robot_dbc --profile posture_leg OUT.dbc`` writes the same database with
``GenMsgCycleTime`` set to that traffic profile's cycle times (0 for what it does not send), for
tools that read only the standard attribute (``cantools dump``, cantools' ``Tester``).

Identifier plan (11-bit standard IDs, lower ID = higher priority on the bus). The CANopen services
use the CiA 301 predefined connection set (function code << 7 | node id) with their CiA 301
meanings; the robot's own frames sit in ranges CiA 301 leaves unassigned (0x001-0x07F,
0x101-0x17F, 0x6E0-0x6FF), so a CANopen tool reads none of them as a service of our nodes:

    0x000            Nmt                    BRAIN -> all        event    CiA 301 NMT node control
    0x001            EStop                  BRAIN -> all        event    robot frame, first after NMT
    0x020 + 8(n-1)+p <Node>_Setpoint<p>     BRAIN -> MCU n      cyclic
    0x040 + n        <Foot>_Corners         MCU n -> BRAIN      cyclic (leg MCUs)
    0x048 + n        <Foot>_Wrench          MCU n -> BRAIN      cyclic (leg MCUs)
    0x080            Sync                   BRAIN -> all        cyclic   CiA 301 SYNC (the Brain loop)
    0x080 + n        <Node>_Emcy            MCU n -> BRAIN      event    CiA 301 EMCY
    0x100 + 16n + p  <Node>_JointState<p>   MCU n -> BRAIN      cyclic
    0x580 + n        <Node>_SdoResponse     MCU n -> BRAIN      event    CiA 301 SDO server -> client
    0x600 + n        <Node>_SdoRequest      BRAIN -> MCU n      event    CiA 301 SDO client -> server
    0x6E0 + n        <Node>_Status          MCU n -> BRAIN      cyclic   the robot's rich status
    0x6F0 + n        <Node>_Counters        MCU n -> BRAIN      cyclic
    0x700 + n        <Node>_Heartbeat       MCU n -> BRAIN      cyclic   CiA 301 heartbeat (1017h)

CAN FD frames (the biped15_fd profile; ``VFrameFormat`` StandardCAN_FD, ``CANFD_BRS`` 1):

    0x038 + n        <Node>_Setpoints       BRAIN -> MCU n      cyclic (every pair's setpoint)
    0x108 + 16n      <Node>_JointStates     MCU n -> BRAIN      cyclic (every pair's state)

The object dictionary that the SDO frames address, the NMT and EMCY tables: ``dbc/objects.py``;
``python -m dbc.build_robot_dbc`` writes ``dbc/eds/<node>.eds`` from it too.

n is the node id (1 left leg, 2 right leg, 3 spine; up to 6 fit the JointState plan), p the
joint pair (0..7: a firmware with up to 16 channels has up to 8 pairs; this robot uses 3 per leg
and 2 on the spine). Joints travel in pairs because the ankle and hip pitch/roll actuators are
differential pairs: one frame carries both joints of a pair, and a pair has one control mode.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from dbc import objects
from dbc.fd import fd_length

BRAIN = "BRAIN"


@dataclass(frozen=True)
class NodeSpec:
    dbc_name: str
    short: str  # message-name prefix
    node_id: int
    pairs: tuple[tuple[str, ...], ...]  # joint names per pair (1 or 2 joints)
    foot: str | None  # foot sensor read by this MCU


LEG_PAIRS = (("AnklePitch", "AnkleRoll"), ("HipPitch", "HipRoll"), ("HipYaw", "Knee"))
NODES = (
    NodeSpec("MCU_LEFT_LEG", "LeftLeg", 1, LEG_PAIRS, "LeftFoot"),
    NodeSpec("MCU_RIGHT_LEG", "RightLeg", 2, LEG_PAIRS, "RightFoot"),
    NodeSpec("MCU_SPINE", "Spine", 3, (("SpinePitch", "SpineRoll"), ("SpineYaw",)), None),
)
MCUS = tuple(n.dbc_name for n in NODES)

# Traffic profiles: which periodic messages a robot sends, and at which cycle time (ms). A key is a
# message name or a message kind (the name's last part: "Setpoint" for every <Node>_Setpoint<p>);
# a message a profile does not name is not sent in it. Each profile becomes the message attribute
# GenMsgCycleTime_<profile>; the standard GenMsgCycleTime is DEFAULT_PROFILE's.
PROFILES = {
    # the full robot with the Brain loop at 200 Hz
    "biped15": {"Sync": 5, "Setpoint": 5, "Corners": 5, "Wrench": 10, "JointState": 5,
                "Status": 100, "Counters": 500, "Heartbeat": 100},
    # the one-leg posture bench (paper section 3.1): the left-leg MCU drives the ankle pair and
    # reads one foot; the Brain loop, setpoints, joint state and corner forces run at 1 kHz
    "posture_leg": {"Sync": 1, "LeftLeg_Setpoint0": 1, "LeftLeg_JointState0": 1,
                    "LeftFoot_Corners": 1, "LeftFoot_Wrench": 10, "LeftLeg_Status": 100,
                    "LeftLeg_Counters": 500, "LeftLeg_Heartbeat": 100},
    # the full robot on CAN FD (1 Mbit/s nominal, 5 Mbit/s data with BRS): one Setpoints and one
    # JointStates FD frame per MCU in place of its per-pair frames; the Brain loop at 200 Hz
    "biped15_fd": {"Sync": 5, "Setpoints": 5, "Corners": 5, "Wrench": 10, "JointStates": 5,
                   "Status": 100, "Counters": 500, "Heartbeat": 100},
}
DEFAULT_PROFILE = "biped15"
PROFILE_ATTRIBUTE_PREFIX = "GenMsgCycleTime_"


def profile_cycle_ms(profile: str, message: str, kind: str) -> int | None:
    """The cycle time (ms) of ``message`` (of ``kind``) in ``profile``; None: not sent."""
    table = PROFILES[profile]
    return table.get(message, table.get(kind))

MODE_VALUES = {0: "OFF", 1: "DUTY", 2: "POSITION", 3: "TORQUE"}
STATE_VALUES = {0: "BOOT", 1: "PRE_OPERATIONAL", 2: "OPERATIONAL", 3: "FAULT", 4: "STOPPED"}
# The firmware's reason for the last refused SDO access (Counters.LastConfigResult; finer than
# the abort code the SDO response carries).
CONFIG_RESULTS = {0: "OK", 1: "UNKNOWN_PARAMETER", 2: "BAD_CHANNEL", 3: "OUT_OF_RANGE",
                  4: "NOT_A_NUMBER", 5: "INCONSISTENT", 6: "BAD_COMMAND", 7: "WRONG_STATE",
                  8: "EEPROM_ERROR", 9: "SAFETY_PRE_OPERATIONAL_ONLY", 10: "BAD_SIZE",
                  11: "READ_ONLY", 12: "WRITE_ONLY", 13: "BAD_SIGNATURE"}
# Status bits 8..23: latched faults (cause FAULT), warnings, events since the last Status.
STATUS_BITS = (
    ("Fault_Watchdog", "no SYNC or setpoint within the watchdog time"),
    ("Fault_EStop", "emergency stop received"),
    ("Fault_Overcurrent", "current above the limit for longer than the overcurrent time"),
    ("Fault_Thermal", "LMD18200 thermal flag held longer than the thermal time"),
    ("Fault_PotRail", "potentiometer reading at a supply rail"),
    ("Fault_PotStuck", "potentiometer frozen while the drive pushes hard"),
    ("Warn_Derating", "duty reduced (thermal flag or current limit)"),
    ("Warn_ThermalFlag", "an LMD18200 thermal flag (145 degC) is active"),
    ("Warn_SoftLimit", "a joint is at or beyond a soft limit"),
    ("Warn_CanErrorPassive", "TEC or REC at or above 128"),
    ("Event_SetpointClamped", "a setpoint was clamped since the last Status"),
    ("Event_MalformedFrame", "a malformed frame was dropped since the last Status"),
    ("Event_ConfigRejected", "a configuration request was rejected since the last Status"),
    ("Warn_EepromError", "latched: EEPROM unreadable or corrupt at boot (defaults in effect) or a "
                         "SAVE failed; cleared by a successful SAVE or a CLEAR_FAULT write (2100h)"),
    ("Event_TxOverflow", "the transmit queue overflowed since the last Status"),
    ("Event_BusOff", "the CAN controller went bus-off since the last Status (sent after recovery)"),
)


# A joint's setpoint signals (int16 each): name -> (scale, symmetric range, unit); the n-th is the
# one Mode n selects (1 DUTY, 2 POSITION, 3 TORQUE).
SETPOINT_SIGNALS = {"Duty": (0.01, 100, "%"), "Position": (0.01, 180, "deg"), "Torque": (0.002, 60, "Nm")}


def _joint_state_signals(joint: str, bit: int) -> list:
    """A joint's 32-bit JointState word from ``bit``: Position 13, Velocity 11, Current 8 bits."""
    return [_sig(f"{joint}_Position", bit, 13, True, 0.05, 0, -204.8, 204.75, "deg", [BRAIN]),
            _sig(f"{joint}_Velocity", bit + 13, 11, True, 0.5, 0, -512, 511.5, "deg/s", [BRAIN]),
            _sig(f"{joint}_Current", bit + 24, 8, True, 0.05, 0, -6.4, 6.35, "A", [BRAIN])]


def _sig(name, start, length, signed, scale, offset, lo, hi, unit, receivers, mux="", is_float=False):
    kind = "-" if signed else "+"
    mux_part = f" {mux}" if mux else ""
    rx = ",".join(receivers)
    return (f' SG_ {name}{mux_part} : {start}|{length}@1{kind} ({scale:g},{offset:g}) '
            f'[{lo:g}|{hi:g}] "{unit}" {rx}'), (name, is_float)


class _Writer:
    def __init__(self, default_profile: str = DEFAULT_PROFILE):
        self.default_profile = default_profile
        self.messages: list[str] = []
        self.comments: list[str] = []
        self.attributes: list[str] = []
        self.values: list[str] = []
        self.valtypes: list[str] = []
        self.names: set[str] = set()

    def message(self, frame_id, name, length, sender, signals, comment, kind=None, fd=False):
        """``kind``: the periodic message's kind in PROFILES (None: an event message); ``fd``: a
        CAN FD frame with BRS (VFrameFormat StandardCAN_FD, CANFD_BRS 1: cantools' ``is_fd``)."""
        lines = [f"BO_ {frame_id} {name}: {length} {sender}"]
        if fd:
            self.attributes.append(f'BA_ "VFrameFormat" BO_ {frame_id} {V_FRAME_FORMATS.index("StandardCAN_FD")};')
            self.attributes.append(f'BA_ "CANFD_BRS" BO_ {frame_id} 1;')
        for text, (sig_name, is_float) in signals:
            lines.append(text)
            if is_float:
                self.valtypes.append(f"SIG_VALTYPE_ {frame_id} {sig_name} : 1;")
        self.messages.append("\n".join(lines))
        self.names.add(name)
        if kind is None:
            self.comments.append(f'CM_ BO_ {frame_id} "{comment}";')
            self.attributes.append(f'BA_ "GenMsgSendType" BO_ {frame_id} 1;')
            return
        cycles = {p: profile_cycle_ms(p, name, kind) for p in PROFILES}
        sent = ", ".join(f"{p} {ms} ms" for p, ms in cycles.items() if ms) or "none"
        self.comments.append(f'CM_ BO_ {frame_id} "{comment} Cycle time by profile: {sent}.";')
        default = cycles[self.default_profile]
        self.attributes.append(f'BA_ "GenMsgCycleTime" BO_ {frame_id} {default or 0};')
        for p, ms in cycles.items():
            if ms:
                self.attributes.append(f'BA_ "{PROFILE_ATTRIBUTE_PREFIX}{p}" BO_ {frame_id} {ms};')

    def value_table(self, frame_id, signal, table):
        pairs = " ".join(f'{k} "{v}"' for k, v in table.items())
        self.values.append(f"VAL_ {frame_id} {signal} {pairs} ;")

    def signal_comment(self, frame_id, signal, text):
        self.comments.append(f'CM_ SG_ {frame_id} {signal} "{text}";')


def _broadcast(w: _Writer):
    w.message(0x000, "Nmt", 2, BRAIN,
              [_sig("Command", 0, 8, False, 1, 0, 0, 255, "", MCUS),
               _sig("NodeId", 8, 8, False, 1, 0, 0, 127, "", MCUS)],
              "CiA 301 NMT node control: START, STOP, ENTER_PRE_OPERATIONAL, RESET_NODE, "
              "RESET_COMMUNICATION. NodeId 0 addresses every node.")
    w.value_table(0x000, "Command", objects.NMT_COMMANDS)
    w.value_table(0x000, "NodeId", {0: "ALL", **{n.node_id: n.dbc_name for n in NODES}})
    w.message(0x001, "EStop", 1, BRAIN,
              [_sig("Engage", 0, 1, False, 1, 0, 0, 1, "", MCUS)],
              "Emergency stop (robot frame, the highest priority after NMT): every MCU brakes its "
              "bridges and enters FAULT (Fault_EStop, an EMCY); only a CLEAR_FAULT write (SDO "
              "2100h) or NMT RESET_NODE leaves it.")
    w.value_table(0x001, "Engage", {0: "RELEASE", 1: "STOP"})
    w.message(0x080, "Sync", 1, BRAIN,
              [_sig("Counter", 0, 8, False, 1, 0, 1, 240, "", MCUS)],
              "CiA 301 SYNC, the Brain loop tick; feeds every MCU watchdog. Counter counts "
              "1..240 (CiA 301 7.2.5, synchronous counter overflow 240); the MCUs take SYNC with "
              "or without the counter byte (DLC 1 or 0).",
              kind="Sync")


def _sdo(w: _Writer, node: NodeSpec):
    """CiA 301 7.2.4.3 expedited SDO: byte 0 the command specifier (bits 5-7) with n, e, s;
    bytes 1-2 index, byte 3 subindex, bytes 4-7 data (or the abort code)."""
    n, mcu = node.node_id, node.dbc_name
    for fid, name, sender, rx, spec, table, data_mux in (
            (0x580 + n, f"{node.short}_SdoResponse", mcu, [BRAIN], "Scs",
             {2: "UPLOAD", 3: "DOWNLOAD", 4: "ABORT"}, 2),
            (0x600 + n, f"{node.short}_SdoRequest", BRAIN, [mcu], "Ccs",
             {1: "DOWNLOAD", 2: "UPLOAD", 4: "ABORT"}, 1)):
        sigs = [_sig("SizeIndicated", 0, 1, False, 1, 0, 0, 1, "", rx),
                _sig("Expedited", 1, 1, False, 1, 0, 0, 1, "", rx),
                _sig("EmptyBytes", 2, 2, False, 1, 0, 0, 3, "", rx),
                _sig(spec, 5, 3, False, 1, 0, 0, 7, "", rx, mux="M"),
                _sig("Index", 8, 16, False, 1, 0, 0, 65535, "", rx),
                _sig("SubIndex", 24, 8, False, 1, 0, 0, 255, "", rx),
                _sig("Data", 32, 32, False, 1, 0, 0, 4294967295, "", rx, mux=f"m{data_mux}"),
                _sig("AbortCode", 32, 32, False, 1, 0, 0, 4294967295, "", rx, mux="m4")]
        what = ("SDO server response: UPLOAD carries the object's value (REAL32 parameters as "
                "IEEE float32 bits in Data), DOWNLOAD acknowledges a write, ABORT refuses with a "
                "CiA 301 abort code." if sender == mcu else
                "SDO client request: UPLOAD reads, DOWNLOAD writes (expedited, up to 4 bytes) one "
                "object of the MCU's object dictionary (dbc/objects.py, the EDS files).")
        w.message(fid, name, 8, sender, sigs, what)
        w.value_table(fid, spec, table)
        w.value_table(fid, "Index", objects.index_names())
        w.value_table(fid, "AbortCode", objects.SDO_ABORT_CODES)


def _node(w: _Writer, node: NodeSpec):
    n, mcu = node.node_id, node.dbc_name
    for p, joints in enumerate(node.pairs):
        fid = 0x020 + 8 * (n - 1) + p
        sigs = [_sig("Mode", 0, 4, False, 1, 0, 0, 3, "", [mcu], mux="M")]
        for k, joint in enumerate(joints):
            start = 8 + 16 * k
            for mode, (field, (scale, span, unit)) in enumerate(SETPOINT_SIGNALS.items(), start=1):
                sigs.append(_sig(f"{joint}_{field}", start, 16, True, scale, 0, -span, span, unit, [mcu],
                                 mux=f"m{mode}"))
        w.message(fid, f"{node.short}_Setpoint{p}", 1 + 2 * len(joints), BRAIN, sigs,
                  f"Joint-space setpoints of pair {p} ({', '.join(joints)}); Mode selects the "
                  f"meaning. DUTY drives the actuators directly (bench work); POSITION and TORQUE "
                  f"are joint angles/torques mapped to the actuators by the firmware.",
                  kind="Setpoint")
        w.value_table(fid, "Mode", MODE_VALUES)

    if node.foot:
        fid = 0x040 + n
        # Corner order as sim.posture / sim.foot_sensor: counter-clockwise from front-left (+x, +y).
        corners = ("FrontLeft", "RearLeft", "RearRight", "FrontRight")
        sigs = [_sig(f"Force_{c}", 16 * i, 16, True, 0.02, 0, -655.36, 655.34, "N", [BRAIN])
                for i, c in enumerate(corners)]
        w.message(fid, f"{node.foot}_Corners", 8, mcu, sigs,
                  f"{node.foot} strain-gauge corner forces (calibrated by {mcu}); positive = "
                  f"ground pushes up. x forward, y left; corners counter-clockwise from front-left.", kind="Corners")
        fid = 0x048 + n
        sigs = [_sig("Fz", 0, 16, True, 0.05, 0, -1638.4, 1638.35, "N", [BRAIN]),
                _sig("Mx", 16, 16, True, 0.002, 0, -65.536, 65.534, "Nm", [BRAIN]),
                _sig("My", 32, 16, True, 0.002, 0, -65.536, 65.534, "Nm", [BRAIN])]
        w.message(fid, f"{node.foot}_Wrench", 6, mcu, sigs,
                  f"{node.foot} total vertical force and moments about the foot centre: "
                  f"Fz = sum F, Mx = sum y F, My = -sum x F.", kind="Wrench")

    for p, joints in enumerate(node.pairs):
        fid = 0x100 + 16 * n + p
        sigs = []
        for k, joint in enumerate(joints):
            sigs += _joint_state_signals(joint, 32 * k)
        w.message(fid, f"{node.short}_JointState{p}", 4 * len(joints), mcu, sigs,
                  f"Measured state of pair {p} ({', '.join(joints)}): joint angle and velocity "
                  f"from the potentiometers, signed motor current of the slot's actuator.",
                  kind="JointState")

    fid = 0x080 + n
    fault_names = [name for name, _ in STATUS_BITS if name.startswith("Fault_")]
    sigs = [_sig("ErrorCode", 0, 16, False, 1, 0, 0, 65535, "", [BRAIN]),
            _sig("ErrorRegister", 16, 8, False, 1, 0, 0, 255, "", [BRAIN])]
    sigs += [_sig(name, 24 + i, 1, False, 1, 0, 0, 1, "", [BRAIN]) for i, name in enumerate(fault_names)]
    sigs += [_sig("FaultedChannels", 32, 16, False, 1, 0, 0, 65535, "", [BRAIN]),
             _sig("Temperature", 48, 8, True, 1, 0, -128, 127, "degC", [BRAIN])]
    w.message(fid, f"{node.short}_Emcy", 8, mcu, sigs,
              "CiA 301 EMCY: sent when the MCU enters FAULT (the error code of its first latched "
              "fault, the error register 1001h) and with ERROR_RESET when it leaves FAULT; the "
              "manufacturer-specific bytes carry every latched fault flag, the faulted-channel "
              "mask and the board temperature at the fault.")
    w.value_table(fid, "ErrorCode", objects.EMCY_ERROR_CODES)
    for name in fault_names:
        w.value_table(fid, name, {0: "CLEAR", 1: "ACTIVE"})

    fid = 0x6E0 + n
    sigs = [_sig("State", 0, 4, False, 1, 0, 0, 4, "", [BRAIN]),
            _sig("HeartbeatCounter", 4, 4, False, 1, 0, 0, 15, "", [BRAIN])]
    for i, (name, _) in enumerate(STATUS_BITS):
        sigs.append(_sig(name, 8 + i, 1, False, 1, 0, 0, 1, "", [BRAIN]))
    sigs += [_sig("Temperature", 24, 8, True, 1, 0, -128, 127, "degC", [BRAIN]),
             _sig("CanTec", 32, 8, False, 1, 0, 0, 255, "", [BRAIN]),
             _sig("CanRec", 40, 8, False, 1, 0, 0, 255, "", [BRAIN]),
             _sig("FaultedChannels", 48, 16, False, 1, 0, 0, 65535, "", [BRAIN])]
    w.message(fid, f"{node.short}_Status", 8, mcu, sigs,
              "The robot's status (richer than the CANopen heartbeat): state machine state, "
              "fault/warning/event bits, board temperature, CAN error counters, bit mask of "
              "channels with a latched fault. Also sent at once on a state change.", kind="Status")
    w.value_table(fid, "State", STATE_VALUES)
    for i, (name, text) in enumerate(STATUS_BITS):
        w.value_table(fid, name, {0: "CLEAR", 1: "ACTIVE"})
        w.signal_comment(fid, name, text)

    fid = 0x6F0 + n
    sigs = [_sig("MalformedFrames", 0, 16, False, 1, 0, 0, 65535, "", [BRAIN]),
            _sig("ClampedSetpoints", 16, 16, False, 1, 0, 0, 65535, "", [BRAIN]),
            _sig("RejectedConfig", 32, 16, False, 1, 0, 0, 65535, "", [BRAIN]),
            _sig("WatchdogTrips", 48, 8, False, 1, 0, 0, 255, "", [BRAIN]),
            _sig("LastConfigResult", 56, 4, False, 1, 0, 0, 15, "", [BRAIN]),
            _sig("BusOffEvents", 60, 4, False, 1, 0, 0, 15, "", [BRAIN])]
    w.message(fid, f"{node.short}_Counters", 8, mcu, sigs,
              "Saturating counters since boot of every rejection the firmware made (RejectedConfig: "
              "refused SDO accesses, LastConfigResult the reason of the last), and of the times "
              "its CAN controller went bus-off.",
              kind="Counters")
    w.value_table(fid, "LastConfigResult", CONFIG_RESULTS)

    _sdo(w, node)

    fid = 0x700 + n
    w.message(fid, f"{node.short}_Heartbeat", 1, mcu,
              [_sig("NmtState", 0, 7, False, 1, 0, 0, 127, "", [BRAIN])],
              "CiA 301 heartbeat at the producer heartbeat time (1017h; BOOT_UP once after a "
              "reset). The robot's FAULT is NMT PRE_OPERATIONAL (the error behaviour of CiA 301 "
              "1029h: change to pre-operational), announced by an EMCY.", kind="Heartbeat")
    w.value_table(fid, "NmtState", objects.NMT_STATES)


# cantools' VFrameFormat enumeration (the Vector convention): index 14 is StandardCAN_FD.
V_FRAME_FORMATS = ("StandardCAN", "ExtendedCAN", "reserved", "J1939PG", *("reserved",) * 10,
                   "StandardCAN_FD", "ExtendedCAN_FD")


def _node_fd(w: _Writer, node: NodeSpec):
    """The node's CAN FD frames: every pair's setpoint in one frame, every pair's state in another.

    ``<Node>_Setpoints``: ``Pair<p>_Mode`` (4 bits each, from bit 0), then per joint in channel
    order its Duty, Position and Torque (the classic Setpoint's signals, scales and ranges; the
    pair's Mode says which one acts, as the classic frame's multiplexer does).
    ``<Node>_JointStates``: per joint the classic JointState's Position/Velocity/Current, 32 bits.
    """
    n, mcu = node.node_id, node.dbc_name
    joints = [j for pair in node.pairs for j in pair]
    sigs = [_sig(f"Pair{p}_Mode", 4 * p, 4, False, 1, 0, 0, 3, "", [mcu]) for p in range(len(node.pairs))]
    base = 8 * ((4 * len(node.pairs) + 7) // 8)
    for k, joint in enumerate(joints):
        for f, (field, (scale, span, unit)) in enumerate(SETPOINT_SIGNALS.items()):
            sigs.append(_sig(f"{joint}_{field}", base + 48 * k + 16 * f, 16, True, scale, 0, -span, span,
                             unit, [mcu]))
    fid = 0x038 + n
    w.message(fid, f"{node.short}_Setpoints", fd_length(base // 8 + 6 * len(joints)), BRAIN, sigs,
              f"CAN FD: the joint-space setpoints of every pair ({', '.join(joints)}) in one frame; "
              f"Pair<p>_Mode selects which of the joint's Duty/Position/Torque acts, as the Mode of "
              f"{node.short}_Setpoint<p> does.", kind="Setpoints", fd=True)
    for p in range(len(node.pairs)):
        w.value_table(fid, f"Pair{p}_Mode", MODE_VALUES)
    sigs = [sig for k, joint in enumerate(joints) for sig in _joint_state_signals(joint, 32 * k)]
    w.message(0x108 + 16 * n, f"{node.short}_JointStates", fd_length(4 * len(joints)), mcu, sigs,
              f"CAN FD: the measured state of every pair ({', '.join(joints)}) in one frame, each "
              f"joint as in {node.short}_JointState<p>.", kind="JointStates", fd=True)


_KINDS = ("Sync", "Setpoint", "Corners", "Wrench", "JointState", "Status", "Counters", "Heartbeat",
          "Setpoints", "JointStates")


def render(default_profile: str = DEFAULT_PROFILE) -> str:
    """The DBC text; ``GenMsgCycleTime`` holds ``default_profile``'s cycle times."""
    if default_profile not in PROFILES:
        raise ValueError(f"--profile: unknown profile {default_profile!r} (known: {', '.join(PROFILES)})")
    w = _Writer(default_profile)
    _broadcast(w)
    for node in NODES:
        _node(w, node)
    for node in NODES:
        _node_fd(w, node)
    head = [
        'VERSION ""', "",
        "NS_ :", "\tCM_", "\tBA_DEF_", "\tBA_", "\tVAL_", "\tBA_DEF_DEF_", "\tSIG_VALTYPE_", "",
        "BS_:", "",
        "BU_: " + " ".join([BRAIN, *MCUS]), "",
    ]
    unknown = sorted(k for table in PROFILES.values() for k in table
                     if k not in w.names and k not in _KINDS)
    if unknown:
        raise ValueError(f"PROFILES: no message or kind {unknown[0]!r}")
    defs = [
        'BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;',
        *(f'BA_DEF_ BO_ "{PROFILE_ATTRIBUTE_PREFIX}{p}" INT 0 65535;' for p in PROFILES),
        'BA_DEF_ BO_ "GenMsgSendType" ENUM "Cyclic","Event";',
        'BA_DEF_ BU_ "NodeId" INT 0 127;',
        'BA_DEF_DEF_ "GenMsgCycleTime" 0;',
        *(f'BA_DEF_DEF_ "{PROFILE_ATTRIBUTE_PREFIX}{p}" 0;' for p in PROFILES),
        'BA_DEF_DEF_ "GenMsgSendType" "Cyclic";',
        'BA_DEF_DEF_ "NodeId" 0;',
        'BA_DEF_ BO_ "VFrameFormat" ENUM ' + ",".join(f'"{f}"' for f in V_FRAME_FORMATS) + ";",
        'BA_DEF_ BO_ "CANFD_BRS" ENUM "0","1";',
        'BA_DEF_DEF_ "VFrameFormat" "StandardCAN";',
        'BA_DEF_DEF_ "CANFD_BRS" "1";',
    ]
    node_attrs = [f'BA_ "NodeId" BU_ {n.dbc_name} {n.node_id};' for n in NODES]
    body = "\n\n".join(w.messages)
    tail = [
        'CM_ "Chalmers 15-DOF biped CAN protocol, 1 Mbit/s, generated by dbc/build_robot_dbc.py";',
        *w.comments, *defs, *node_attrs, *w.attributes, *w.values, *w.valtypes,
    ]
    return "\n".join(head) + "\n" + body + "\n\n" + "\n".join(tail) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse
    parser = argparse.ArgumentParser(prog="python -m dbc.build_robot_dbc",
                                     description="write robot.dbc (or OUT) from this description")
    parser.add_argument("out", nargs="?", type=Path, default=Path(__file__).with_name("robot.dbc"))
    parser.add_argument("--profile", default=DEFAULT_PROFILE,
                        help=f"the traffic profile GenMsgCycleTime holds (default {DEFAULT_PROFILE}; "
                             f"known: {', '.join(PROFILES)})")
    args = parser.parse_args(argv)
    try:
        text = render(args.profile)
    except ValueError as exc:
        parser.error(str(exc))
    args.out.write_text(text, encoding="ascii")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
