"""The Brain runtime: the posture controller as a python-can program.

It depends on ``can.BusABC`` and a clock (a function returning seconds) and nothing else, so the
same code runs on the in-process simulated bus (lockstep: ``recv`` advances simulated time), over
socketcand, on vcan0, or against the real robot's adapter.

Loop (event-driven on the foot sensor, as the paper's controller reads only the corner forces):

- at start: NMT START to the ankle MCU (after an NMT CLEAR_FAULT with ``start(clear_fault=True)``);
- each ``<Foot>_Corners`` frame -> one controller step of ``period_s`` -> a ``Sync`` and a TORQUE
  ``<Leg>_Setpoint0`` (ankle pitch = tau_y, ankle roll = tau_x) sent at once; a controller that
  also reads the ankle angles gets the latest ``<Leg>_JointState0`` pot readings (they follow the
  Corners frame on the bus, so they are one control period older);
- a Corners frame that does not come within ``period_s * (1 + late_fraction)`` of the previous one
  is *missing*: the controller steps on the last forces (its clock keeps running) and the setpoint
  goes out anyway, so the MCU's watchdog stays fed; frames that arrive with a timestamp older than
  the last one are counted as out of order and dropped.

Frames are packed and unpacked with the layouts read from the DBC (scale, offset, start bit,
length, sign); byte-aligned little-endian fields go through ``struct``, anything else through
cantools.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Callable

import can
import numpy as np

from mcu_emulator import State

NMT_START = 1
NMT_CLEAR_FAULT = 130
# Clock readings this close count as equal: a simulated clock in integer ns read as float seconds
# cannot advance by less than 1 ns, so waiting for a smaller remainder would never end.
CLOCK_TOLERANCE_S = 1e-8


class _LittleEndianField:
    """One little-endian DBC signal, unpacked from the frame as an integer bit field."""

    def __init__(self, signal) -> None:
        if signal.byte_order != "little_endian":
            raise ValueError(f"{signal.name}: only little-endian signals are unpacked here")
        self.start, self.length, self.signed = signal.start, signal.length, signal.is_signed
        self.scale, self.offset = signal.scale, signal.offset
        self.mask = (1 << signal.length) - 1

    def value(self, frame_int: int) -> float:
        raw = (frame_int >> self.start) & self.mask
        if self.signed and raw >> (self.length - 1):
            raw -= 1 << self.length
        return raw * self.scale + self.offset


def _fast_layout(message, names: list[str]):
    """struct format and scales for the named signals if they are byte-aligned little-endian
    8/16-bit fields in that order after an optional leading byte, else None."""
    fmt, scales, offsets, pos = "<", [], [], None
    sigs = [message.get_signal_by_name(n) for n in names]
    for s in sigs:
        if s.byte_order != "little_endian" or s.start % 8 or s.length not in (8, 16):
            return None
        if pos is not None and s.start != pos:
            return None
        pos = s.start + s.length
        fmt += {8: "b", 16: "h"}[s.length] if s.is_signed else {8: "B", 16: "H"}[s.length]
        scales.append(s.scale)
        offsets.append(s.offset)
    return sigs[0].start // 8, struct.Struct(fmt), scales, offsets


@dataclass
class BrainStats:
    steps: int = 0
    corner_frames: int = 0
    missing_frames: int = 0
    out_of_order_frames: int = 0
    setpoints_sent: int = 0
    send_errors: int = 0
    waiting_for_pots: int = 0     # Corners frames before the first JointState (ankle controllers)
    mcu_state: int | None = None
    mcu_was_operational: bool = False     # a Status said OPERATIONAL during the run
    mcu_faults: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class PostureBrain:
    """Runs a posture controller on a bus: ``reset(1)``, ``step(x, dt_s) -> (1, 2)`` torques, with
    ``x`` the corner forces (1, 4), or forces and ankle angles (1, 6) when ``n_inputs == 6``."""

    def __init__(self, bus: can.BusABC, controller, db, clock: Callable[[], float], *,
                 leg: str = "LeftLeg", foot: str = "LeftFoot", node_id: int = 1,
                 period_s: float = 0.001, late_fraction: float = 0.5,
                 on_step: Callable | None = None,
                 on_message: Callable[[can.Message], None] | None = None) -> None:
        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"period_s must be positive, got {period_s!r}")
        self.bus, self.controller, self.db, self.clock = bus, controller, db, clock
        self.period_s = period_s
        self.late_s = period_s * (1.0 + late_fraction)
        self.node_id = node_id
        self.on_step = on_step
        self.on_message = on_message      # sees every received frame first (e.g. arrival timing)
        self.stats = BrainStats()
        self._nmt = db.get_message_by_name("Nmt")
        self._sync = db.get_message_by_name("Sync")
        self._setpoint = db.get_message_by_name(f"{leg}_Setpoint0")
        self._corners = db.get_message_by_name(f"{foot}_Corners")
        self._status = db.get_message_by_name(f"{leg}_Status")
        self._corner_names = [s.name for s in self._corners.signals]
        self._corner_fast = _fast_layout(self._corners, self._corner_names)
        torque = [f"{j}_Torque" for j in ("AnklePitch", "AnkleRoll")]
        self._torque_fast = _fast_layout(self._setpoint, torque)
        self._torque_names = torque
        mode = self._setpoint.get_signal_by_name("Mode")
        choices = mode.choices or {}
        self._torque_mode = next((int(k) for k, v in choices.items() if str(v) == "TORQUE"), 3)
        self._torque_limits = [(self._setpoint.get_signal_by_name(n).minimum,
                                self._setpoint.get_signal_by_name(n).maximum) for n in torque]
        # A controller may read the ankle potentiometers too (hil.brain.champion schema 2: inputs
        # forces + ankle angles, x = (F_0..F_3, q_x, q_y) with q in rad): those come from the
        # MCU's JointState frame of the ankle pair.
        self.reads_ankle = getattr(controller, "n_inputs", 4) == 6
        self._joint_state = db.get_message_by_name(f"{leg}_JointState0")
        self._ankle_fields = [_LittleEndianField(self._joint_state.get_signal_by_name(f"{j}_Position"))
                              for j in ("AnkleRoll", "AnklePitch")]   # (about x, about y)
        self.inputs = np.zeros((1, 6 if self.reads_ankle else 4))
        self._have_ankle = False
        self.forces_n = self.inputs[:, :4]
        self.torques_nm = np.zeros(2)      # (tau_x, tau_y) last sent
        self._sync_counter = 0
        self._last_corner_t: float | None = None

    # --------------------------------------------------------------- frames
    def _send(self, can_id: int, data: bytes) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        except can.CanError:
            self.stats.send_errors += 1     # a full queue or a bus-off adapter: try again next step

    def start(self, clear_fault: bool = False) -> None:
        """NMT START to the ankle MCU; with ``clear_fault`` an NMT CLEAR_FAULT first (a faulted
        MCU, e.g. whose watchdog tripped when a previous Brain stopped, leaves FAULT only so;
        ignored by an MCU that is not in FAULT)."""
        self.controller.reset(1)
        if clear_fault:
            self._send(self._nmt.frame_id, self._nmt.encode({"Command": NMT_CLEAR_FAULT, "NodeId": self.node_id}))
        self._send(self._nmt.frame_id, self._nmt.encode({"Command": NMT_START, "NodeId": self.node_id}))

    def _decode_corners(self, data: bytes) -> list[float] | None:
        if len(data) != self._corners.length:
            return None
        fast = self._corner_fast
        if fast is not None:
            first, st, scales, offsets = fast
            raw = st.unpack_from(data, first)
            return [r * s + o for r, s, o in zip(raw, scales, offsets)]
        values = self._corners.decode(data, decode_choices=False)
        return [values[n] for n in self._corner_names]

    def _encode_setpoint(self, tau_pitch: float, tau_roll: float) -> bytes:
        values = []
        for v, (lo, hi) in zip((tau_pitch, tau_roll), self._torque_limits):
            values.append(min(max(v, lo), hi))
        fast = self._torque_fast
        if fast is not None and fast[0] == 1:
            _first, st, scales, offsets = fast
            raw = [int(round((v - o) / s)) for v, s, o in zip(values, scales, offsets)]
            return bytes([self._torque_mode]) + st.pack(*raw)
        return self._setpoint.encode({"Mode": self._torque_mode, **dict(zip(self._torque_names, values))})

    # --------------------------------------------------------------- control
    def _step(self, t_s: float) -> None:
        out = self.controller.step(self.inputs, self.period_s)
        tau_x, tau_y = float(out[0, 0]), float(out[0, 1])
        self.torques_nm[0], self.torques_nm[1] = tau_x, tau_y
        self._send(self._sync.frame_id, bytes([self._sync_counter]))
        self._sync_counter = (self._sync_counter + 1) & 0xFF
        self._send(self._setpoint.frame_id, self._encode_setpoint(tau_y, tau_x))
        self.stats.setpoints_sent += 1
        self.stats.steps += 1
        if self.on_step is not None:
            self.on_step(t_s, self.forces_n[0], self.torques_nm)

    def _handle(self, msg: can.Message) -> bool:
        """True if the frame was a usable Corners frame (the controller stepped)."""
        if self.on_message is not None:
            self.on_message(msg)
        if msg.is_error_frame or msg.is_remote_frame:
            return False
        if msg.arbitration_id == self._corners.frame_id:
            if self._last_corner_t is not None and msg.timestamp < self._last_corner_t:
                self.stats.out_of_order_frames += 1
                return False
            forces = self._decode_corners(bytes(msg.data))
            if forces is None:
                return False
            self.forces_n[0] = forces
            self.stats.corner_frames += 1
            self._last_corner_t = msg.timestamp
            if self.reads_ankle and not self._have_ankle:
                self.stats.waiting_for_pots += 1    # no ankle reading yet: wait for JointState0
                return True
            self._step(msg.timestamp)
            return True
        if (self.reads_ankle and msg.arbitration_id == self._joint_state.frame_id
                and len(msg.data) == self._joint_state.length):
            bits = int.from_bytes(bytes(msg.data), "little")
            for k, ankle in enumerate(self._ankle_fields):
                self.inputs[0, 4 + k] = math.radians(ankle.value(bits))
            self._have_ankle = True
            return False
        if msg.arbitration_id == self._status.frame_id and len(msg.data) == self._status.length:
            values = self._status.decode(bytes(msg.data), decode_choices=False)
            self.stats.mcu_state = int(values.get("State", -1))
            if self.stats.mcu_state == State.OPERATIONAL:   # the firmware's values are the DBC's
                self.stats.mcu_was_operational = True
            self.stats.mcu_faults = {k: int(v) for k, v in values.items() if k.startswith("Fault_") and v}
        return False

    def run(self, duration_s: float) -> BrainStats:
        """Run for ``duration_s`` seconds of the clock (simulated or wall)."""
        clock = self.clock
        eps = CLOCK_TOLERANCE_S
        t_end = clock() + duration_s
        deadline = clock() + self.late_s
        while True:
            now = clock()
            if now >= t_end - eps:
                break
            msg = self.bus.recv(max(0.0, min(deadline, t_end) - now))
            if msg is not None:
                if self._handle(msg):
                    deadline = clock() + self.late_s
                continue
            now = clock()
            if now >= deadline - eps and now < t_end - eps:
                self.stats.missing_frames += 1
                if self._have_ankle or not self.reads_ankle:
                    self._step(now)
                deadline += self.period_s
        return self.stats
