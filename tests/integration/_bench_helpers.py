"""A tiny stand-in MCU for the bench tests: known dynamics, so measured metrics have known answers.

``FirstOrderMcu`` joins a simulated bus as MCU_LEFT_LEG: NMT START/ENTER_PRE_OPERATIONAL, a
Status frame at once on a state change and every 100 ms, LeftLeg_JointState0 every ``period_ns``.
In POSITION mode each joint of pair 0 follows its setpoint as a first-order lag (time constant
``tau_s``, exact discretisation per tick); in any other state the joints stay put.
``overcurrent_at_s``: go to FAULT (Fault_Overcurrent) at that simulated time if OPERATIONAL.
"""
import math

import dbc

from hil.bus import Frame
from hil.clock import NS_PER_MS, PRIORITY_HARDWARE


class FirstOrderMcu:
    def __init__(self, world, tau_s=0.02, start_deg=(1.0, -2.0), period_ns=NS_PER_MS, overcurrent_at_s=None):
        self.db = dbc.load()
        self.node = world.bus.attach("fake_mcu", queue_size=32)
        self.node.listeners.append(self._on_frame)
        self.tau_s = tau_s
        self.period_ns = period_ns
        self.theta = list(start_deg)
        self.setpoint = None
        self.state = 1                          # PRE_OPERATIONAL
        self.overcurrent_at_ns = None if overcurrent_at_s is None else round(overcurrent_at_s * 1e9)
        self.faults = {}
        self.sync_times_ns = []
        self.setpoints_seen = []                # (t_ns, mode, {signal: value})
        self.nmt_seen = []
        self._status_counter = 0
        self._js = self.db.get_message_by_name("LeftLeg_JointState0")
        self._status = self.db.get_message_by_name("LeftLeg_Status")
        self._sp = self.db.get_message_by_name("LeftLeg_Setpoint0")
        self._sync_id = self.db.get_message_by_name("Sync").frame_id
        self._nmt = self.db.get_message_by_name("Nmt")
        self._sched = world.scheduler
        self._sched.every(period_ns, self._tick, priority=PRIORITY_HARDWARE)
        self._sched.every(100 * NS_PER_MS, lambda t: self._send_status(), priority=PRIORITY_HARDWARE)

    def _on_frame(self, frame: Frame, t_ns: int) -> None:
        if frame.can_id == self._sync_id:
            self.sync_times_ns.append(t_ns)
        elif frame.can_id == self._nmt.frame_id:
            values = self._nmt.decode(frame.data, decode_choices=False)
            command, node = values["Command"], values["NodeId"]
            self.nmt_seen.append((t_ns, command, node))
            if node in (0, 1):
                new = {1: 2, 128: 1}.get(command, self.state)      # START, ENTER_PRE_OPERATIONAL
                if new != self.state:
                    self.state = new
                    self._send_status()
        elif frame.can_id == self._sp.frame_id:
            values = self._sp.decode(frame.data, decode_choices=False)
            mode = int(values["Mode"])
            self.setpoints_seen.append((t_ns, mode, {k: v for k, v in values.items() if k != "Mode"}))
            if self.state == 2:
                self.setpoint = ((values["AnklePitch_Position"], values["AnkleRoll_Position"])
                                 if mode == 2 else None)

    def _tick(self, t_ns: int) -> None:
        if self.overcurrent_at_ns is not None and t_ns >= self.overcurrent_at_ns and self.state == 2:
            self.state, self.faults, self.setpoint = 3, {"Fault_Overcurrent": 1}, None
            self._send_status()
        if self.state == 2 and self.setpoint is not None:
            a = math.exp(-self.period_ns * 1e-9 / self.tau_s)
            self.theta = [sp + (th - sp) * a for th, sp in zip(self.theta, self.setpoint)]
        data = self._js.encode({"AnklePitch_Position": self.theta[0], "AnklePitch_Velocity": 0,
                                "AnklePitch_Current": 0, "AnkleRoll_Position": self.theta[1],
                                "AnkleRoll_Velocity": 0, "AnkleRoll_Current": 0})
        self.node.send(Frame(self._js.frame_id, bytes(data)))

    def _send_status(self) -> None:
        signals = {s.name: 0 for s in self._status.signals}
        signals.update(State=self.state, HeartbeatCounter=self._status_counter & 15, Temperature=31, CanTec=3,
                       **self.faults)
        self._status_counter += 1
        self.node.send(Frame(self._status.frame_id, bytes(self._status.encode(signals))))
