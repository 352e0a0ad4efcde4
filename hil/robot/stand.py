"""The bench stand a robot sits on, as a node on its bus: the way to stand a fallen robot up again.

A bench leg is held on a stand until its controller runs, and put back on it by hand after a fall.
Here the stand listens to the DBC's ``Nmt`` frame like any CANopen node (CiA 301 NMT: command,
node id; node id 0 addresses every node): ``RESET_NODE`` addressed to ``STAND_NODE_ID`` or to 0
puts the plant back on the stand in its initial posture (plant time 0, the drive chain at rest) and
holds it there. The same frame with node id 0 also reboots every MCU (their own firmware handles
it: BOOT, then PRE_OPERATIONAL at the next control tick), so one frame resets the whole bench:

    ID 0x000 data 81 7F     the stand alone       (Nmt: Command 0x81 = RESET_NODE, NodeId 0x7F)
    ID 0x000 data 81 00     the stand and every MCU

The stand sends nothing (no heartbeat): it is a listener, not a CANopen device a master manages.

A held plant is released at the first control tick at which every MCU is OPERATIONAL (a Brain's
NMT START). The stand keeps when it was released and whether the plant fell since, per reset.
"""
from __future__ import annotations

from hil.clock import NS_PER_S

# CANopen node ids are 1..127 (CiA 301); the robot's MCUs have theirs in the DBC (NodeId
# attribute, 1..3). The stand takes the highest, clear of any MCU a robot file may add.
STAND_NODE_ID = 0x7F


class Stand:
    """The stand of ``robot``: a listen-only node on its bus (``held``: the plant starts on it)."""

    def __init__(self, robot, node_id: int = STAND_NODE_ID, held: bool = False, name: str = "stand"):
        from mcu_emulator.protocol import NMT_ALL_NODES, NMT_COMMANDS, unpack_nmt
        if not 1 <= node_id <= 127:
            raise ValueError(f"node_id must be a CANopen node id 1..127, got {node_id}")
        self.robot = robot
        self.node_id = node_id
        from dbc.codec import robot as robot_codec
        self._nmt_id = robot_codec()["Nmt"].frame_id
        self._unpack_nmt, self._reset_node = unpack_nmt, NMT_COMMANDS["RESET_NODE"]
        self._addressed = (NMT_ALL_NODES, node_id)
        self.node = robot.world.bus.attach(name, queue_size=1)
        self.node.listeners.append(self._on_frame)
        robot.on_step.append(self._watch)
        self.resets: list[int] = []             # simulated times (ns) of each reset
        self.released_at_ns: int | None = None  # since the last reset (or the start)
        self.fell_at_s: float | None = None     # plant time (from its release) of a fall since then
        robot.plant.held = held
        self.kept = False                       # hold(): on the stand whatever the MCUs do

    @property
    def held(self) -> bool:
        return self.robot.plant.held

    def _on_frame(self, frame, t_ns: int) -> None:
        data = frame.data
        if (frame.can_id == self._nmt_id and not frame.is_extended
                and not frame.is_remote and len(data) == 2):
            command, node = self._unpack_nmt(bytes(data))
            if command == self._reset_node and node in self._addressed:
                self.reset(t_ns)

    def reset(self, t_ns: int) -> None:
        """Back on the stand in the initial posture, held (what RESET_NODE does, at its frame's end)."""
        self.robot.reset_plant()
        self.robot.plant.held = True
        self.kept = False
        self.resets.append(t_ns)
        self.released_at_ns = None
        self.fell_at_s = None

    def hold(self) -> None:
        """Keep the plant on the stand, joints blocked, even once every MCU is OPERATIONAL (the
        drive's bench tests: every duty then stalls the motors), until ``reset``."""
        self.robot.plant.held = True
        self.kept = True

    def _watch(self, t_ns: int) -> None:
        robot = self.robot
        plant = robot.plant
        if plant.held:
            if self.released_at_ns is None and not self.kept and all(_operational(u) for u in robot.mcus):
                plant.held = False
                self.released_at_ns = t_ns
        elif self.fell_at_s is None and plant.fallen:
            self.fell_at_s = plant.t_s

    def status(self) -> dict:
        return {
            "node_id": self.node_id,
            "held": self.held,
            "released_at_s": None if self.released_at_ns is None else self.released_at_ns / NS_PER_S,
            "fell_at_s": self.fell_at_s,
            "resets": len(self.resets),
            "last_reset_at_s": self.resets[-1] / NS_PER_S if self.resets else None,
        }


def _operational(unit) -> bool:
    from mcu_emulator import State
    return unit.firmware.state == State.OPERATIONAL
