"""The timed CAN bus model (pure simulation; python-can appears only in the faces of hil/)."""
from hil.bus.bus import Node, SimBus
from hil.bus.confinement import ErrorCounters, NodeState
from hil.bus.faults import FaultRule
from hil.bus.frame import FdFrame, Frame, frame_bit_length, worst_case_bit_length

__all__ = ["FdFrame", "Frame", "FaultRule", "ErrorCounters", "Node", "NodeState", "SimBus",
           "frame_bit_length", "worst_case_bit_length"]
