"""The MCU state machine as data: a transition table and a pure ``next_state``.

    BOOT --BOOT_COMPLETE--> PRE_OPERATIONAL --START--> OPERATIONAL
    OPERATIONAL --STOP / ENTER_PRE_OPERATIONAL--> PRE_OPERATIONAL
    PRE_OPERATIONAL, OPERATIONAL --FAULT_DETECTED--> FAULT
    FAULT --CLEAR_FAULT (NMT)--> PRE_OPERATIONAL          (the only way out besides RESET_NODE)
    any --RESET_NODE (NMT)--> BOOT

An event without an entry leaves the state unchanged (as canopen's p402 table ignores commands
that are not valid in the present state). The states and their values are the DBC's Status.State
value table (BOOT, PRE_OPERATIONAL, OPERATIONAL, FAULT).
"""
from __future__ import annotations

from enum import IntEnum

from mcu_emulator.protocol import STATES

State = IntEnum("State", STATES, module=__name__)


class Event(IntEnum):
    BOOT_COMPLETE = 0
    START = 1
    STOP = 2
    ENTER_PRE_OPERATIONAL = 3
    FAULT_DETECTED = 4
    CLEAR_FAULT = 5
    RESET_NODE = 6


TRANSITIONS: dict[tuple[State, Event], State] = {
    (State.BOOT, Event.BOOT_COMPLETE): State.PRE_OPERATIONAL,
    (State.PRE_OPERATIONAL, Event.START): State.OPERATIONAL,
    (State.OPERATIONAL, Event.STOP): State.PRE_OPERATIONAL,
    (State.OPERATIONAL, Event.ENTER_PRE_OPERATIONAL): State.PRE_OPERATIONAL,
    (State.PRE_OPERATIONAL, Event.FAULT_DETECTED): State.FAULT,
    (State.OPERATIONAL, Event.FAULT_DETECTED): State.FAULT,
    (State.FAULT, Event.CLEAR_FAULT): State.PRE_OPERATIONAL,
    **{(s, Event.RESET_NODE): State.BOOT for s in State},
}

# States in which the bridges may be driven; everywhere else the outputs are braked.
DRIVING_STATES = frozenset({State.OPERATIONAL})


def next_state(state: State, event: Event) -> State:
    """The state after ``event`` in ``state`` (unchanged when the table has no entry)."""
    return TRANSITIONS.get((state, event), state)
