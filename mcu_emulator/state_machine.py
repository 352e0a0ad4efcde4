"""The MCU state machine as data: a transition table and a pure ``next_state``.

    BOOT --BOOT_COMPLETE--> PRE_OPERATIONAL --START--> OPERATIONAL
    OPERATIONAL --ENTER_PRE_OPERATIONAL--> PRE_OPERATIONAL
    PRE_OPERATIONAL, OPERATIONAL --STOP--> STOPPED --START / ENTER_PRE_OPERATIONAL--> ...
    PRE_OPERATIONAL, OPERATIONAL, STOPPED --RESET_COMMUNICATION--> PRE_OPERATIONAL
    PRE_OPERATIONAL, OPERATIONAL, STOPPED --FAULT_DETECTED--> FAULT
    FAULT --CLEAR_FAULT (SDO write 2100h)--> PRE_OPERATIONAL   (the only way out besides RESET_NODE)
    any --RESET_NODE (NMT)--> BOOT

START, STOP, ENTER_PRE_OPERATIONAL and RESET_NODE are the CiA 301 NMT commands (7.3.2); the
NMT state a CANopen master sees in the heartbeat is BOOT_UP for BOOT, PRE_OPERATIONAL for
PRE_OPERATIONAL and FAULT (CiA 301 1029h error behaviour "change to pre-operational"), STOPPED,
OPERATIONAL (``NMT_STATE_OF``). FAULT ignores the NMT state commands: a fault is left only on
purpose (CLEAR_FAULT) or by a reset.

An event without an entry leaves the state unchanged (as canopen's p402 table ignores commands
that are not valid in the present state). The states and their values are the DBC's Status.State
value table (BOOT, PRE_OPERATIONAL, OPERATIONAL, FAULT, STOPPED).
"""
from __future__ import annotations

from enum import IntEnum

from mcu_emulator.protocol import NMT_STATES, STATES

State = IntEnum("State", STATES, module=__name__)


class Event(IntEnum):
    BOOT_COMPLETE = 0
    START = 1
    STOP = 2
    ENTER_PRE_OPERATIONAL = 3
    FAULT_DETECTED = 4
    CLEAR_FAULT = 5
    RESET_NODE = 6
    RESET_COMMUNICATION = 7


_RUNNING = (State.PRE_OPERATIONAL, State.OPERATIONAL, State.STOPPED)
TRANSITIONS: dict[tuple[State, Event], State] = {
    (State.BOOT, Event.BOOT_COMPLETE): State.PRE_OPERATIONAL,
    (State.PRE_OPERATIONAL, Event.START): State.OPERATIONAL,
    (State.STOPPED, Event.START): State.OPERATIONAL,
    (State.OPERATIONAL, Event.ENTER_PRE_OPERATIONAL): State.PRE_OPERATIONAL,
    (State.STOPPED, Event.ENTER_PRE_OPERATIONAL): State.PRE_OPERATIONAL,
    (State.PRE_OPERATIONAL, Event.STOP): State.STOPPED,
    (State.OPERATIONAL, Event.STOP): State.STOPPED,
    **{(s, Event.RESET_COMMUNICATION): State.PRE_OPERATIONAL for s in _RUNNING},
    **{(s, Event.FAULT_DETECTED): State.FAULT for s in _RUNNING},
    (State.FAULT, Event.CLEAR_FAULT): State.PRE_OPERATIONAL,
    **{(s, Event.RESET_NODE): State.BOOT for s in State},
}

# States in which the bridges may be driven; everywhere else the outputs are braked.
DRIVING_STATES = frozenset({State.OPERATIONAL})

# The NMT state byte of the heartbeat in each state (dbc: <Node>_Heartbeat.NmtState).
NMT_STATE_OF: dict[State, int] = {
    State.BOOT: NMT_STATES["BOOT_UP"], State.PRE_OPERATIONAL: NMT_STATES["PRE_OPERATIONAL"],
    State.OPERATIONAL: NMT_STATES["OPERATIONAL"], State.STOPPED: NMT_STATES["STOPPED"],
    State.FAULT: NMT_STATES["PRE_OPERATIONAL"],
}


def next_state(state: State, event: Event) -> State:
    """The state after ``event`` in ``state`` (unchanged when the table has no entry)."""
    return TRANSITIONS.get((state, event), state)
