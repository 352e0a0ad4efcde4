"""The Brain runtime: the posture controller as a python-can program.

It depends on ``can.BusABC`` and a clock (a function returning seconds) and nothing else, so the
same code runs on the in-process simulated bus (lockstep: ``recv`` advances simulated time), over
socketcand, on vcan0, or against the real robot's adapter.

Loop (event-driven on the foot sensor, as the paper's controller reads only the corner forces):

- at start: NMT START to the ankle MCU (after the SDO write CLEAR_FAULT, 2100h = 1, with
  ``start(clear_fault=True)``);
- each ``<Foot>_Corners`` frame -> one controller step of ``period_s`` -> a ``Sync`` and a TORQUE
  ``<Leg>_Setpoint0`` (ankle pitch = tau_y, ankle roll = tau_x) sent at once; a controller that
  also reads the ankle angles gets the latest ``<Leg>_JointState0`` pot readings (they follow the
  Corners frame on the bus, so they are one control period older);
- a Corners frame that does not come within ``period_s * (1 + late_fraction)`` of the previous one
  is *missing*: the controller steps on the last forces (its clock keeps running) and the setpoint
  goes out anyway, so the MCU's watchdog stays fed; frames that arrive with a timestamp older than
  the last one are counted as out of order and dropped.

Frames are packed and unpacked by ``dbc.codec`` functions compiled from the DBC it is given
(layout, scale, offset and value tables all read from there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import can
import numpy as np

from dbc.codec import Codec
from hil.benchlib.protocol import clear_fault_frame
from mcu_emulator import State
# Clock readings this close count as equal: a simulated clock in integer ns read as float seconds
# cannot advance by less than 1 ns, so waiting for a smaller remainder would never end.
CLOCK_TOLERANCE_S = 1e-8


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
        codec = Codec.of(db)
        nmt, sync = codec["Nmt"], codec["Sync"]
        self._nmt_id, self._sync_id = nmt.frame_id, sync.frame_id
        self._nmt_commands = nmt.choices("Command")
        self._pack_nmt = nmt.packer(("Command", "NodeId"), raw=("Command", "NodeId"))
        self._pack_sync = sync.packer(("Counter",), raw=("Counter",))
        self._sync_counter_max = int(sync.signal("Counter").maximum)     # CiA 301: 1..240
        self._leg = leg
        setpoint = codec[f"{leg}_Setpoint0"]
        self._setpoint_id = setpoint.frame_id
        torque_mode = setpoint.choices(setpoint.multiplexer)["TORQUE"]
        # ankle pitch = tau_y, ankle roll = tau_x, clamped to the DBC's [min|max]
        self._pack_setpoint = setpoint.packer(("AnklePitch_Torque", "AnkleRoll_Torque"),
                                              mux=torque_mode, limit=True)
        corners = codec[f"{foot}_Corners"]
        self._corners_id, self._corners_length = corners.frame_id, corners.length
        self._unpack_corners = corners.unpacker()
        status = codec[f"{leg}_Status"]
        self._status_id, self._status_length = status.frame_id, status.length
        self._fault_names = tuple(n for n in status.signals if n.startswith("Fault_"))
        self._unpack_status = status.unpacker(("State", *self._fault_names),
                                              raw=("State", *self._fault_names))
        # A controller may read the ankle potentiometers too (controllers.champion schema 2: inputs
        # forces + ankle angles, x = (F_0..F_3, q_x, q_y) with q in rad): those come from the
        # MCU's JointState frame of the ankle pair.
        self.reads_ankle = getattr(controller, "n_inputs", 4) == 6
        joint_state = codec[f"{leg}_JointState0"]
        self._joint_state_id, self._joint_state_length = joint_state.frame_id, joint_state.length
        self._unpack_ankles = joint_state.unpacker(("AnkleRoll_Position", "AnklePitch_Position"))  # (about x, about y)
        self.inputs = np.zeros((1, 6 if self.reads_ankle else 4))
        self._have_ankle = False
        self.forces_n = self.inputs[:, :4]
        self.torques_nm = np.zeros(2)      # (tau_x, tau_y) last sent
        self._sync_counter = 1
        self._last_corner_t: float | None = None

    # --------------------------------------------------------------- frames
    def _send(self, can_id: int, data: bytes) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
        except can.CanError:
            self.stats.send_errors += 1     # a full queue or a bus-off adapter: try again next step

    def start(self, clear_fault: bool = False) -> None:
        """NMT START to the ankle MCU; with ``clear_fault`` the SDO write CLEAR_FAULT first (a
        faulted MCU, e.g. whose watchdog tripped when a previous Brain stopped, leaves FAULT only
        so; an MCU not in FAULT acknowledges it and stays as it is). The two frames leave in that
        order (one transmit queue); the SDO answer is not awaited."""
        self.controller.reset(1)
        commands = self._nmt_commands
        if clear_fault:
            self._send(*clear_fault_frame(self.db, self._leg))
        self._send(self._nmt_id, self._pack_nmt(commands["START"], self.node_id))

    # --------------------------------------------------------------- control
    def _step(self, t_s: float) -> None:
        out = self.controller.step(self.inputs, self.period_s)
        tau_x, tau_y = float(out[0, 0]), float(out[0, 1])
        self.torques_nm[0], self.torques_nm[1] = tau_x, tau_y
        self._send(self._sync_id, self._pack_sync(self._sync_counter))
        self._sync_counter = self._sync_counter % self._sync_counter_max + 1   # 1..240, CiA 301 7.2.5
        self._send(self._setpoint_id, self._pack_setpoint(tau_y, tau_x))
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
        if msg.arbitration_id == self._corners_id:
            if self._last_corner_t is not None and msg.timestamp < self._last_corner_t:
                self.stats.out_of_order_frames += 1
                return False
            if len(msg.data) != self._corners_length:
                return False
            self.forces_n[0] = self._unpack_corners(bytes(msg.data))
            self.stats.corner_frames += 1
            self._last_corner_t = msg.timestamp
            if self.reads_ankle and not self._have_ankle:
                self.stats.waiting_for_pots += 1    # no ankle reading yet: wait for JointState0
                return True
            self._step(msg.timestamp)
            return True
        if (self.reads_ankle and msg.arbitration_id == self._joint_state_id
                and len(msg.data) == self._joint_state_length):
            for k, angle_deg in enumerate(self._unpack_ankles(bytes(msg.data))):
                self.inputs[0, 4 + k] = math.radians(angle_deg)
            self._have_ankle = True
            return False
        if msg.arbitration_id == self._status_id and len(msg.data) == self._status_length:
            state, *faults = self._unpack_status(bytes(msg.data))
            self.stats.mcu_state = state
            self.stats.mcu_faults = {k: v for k, v in zip(self._fault_names, faults) if v}
            if self.stats.mcu_state == State.OPERATIONAL:   # the firmware's values are the DBC's
                self.stats.mcu_was_operational = True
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
