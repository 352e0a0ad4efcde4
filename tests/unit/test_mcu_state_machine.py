"""The firmware state machine table and next_state."""
import itertools

from mcu_emulator.state_machine import DRIVING_STATES, TRANSITIONS, Event, State, next_state


def test_boot_to_operational_and_back():
    s = next_state(State.BOOT, Event.BOOT_COMPLETE)
    assert s == State.PRE_OPERATIONAL
    s = next_state(s, Event.START)
    assert s == State.OPERATIONAL
    assert next_state(s, Event.ENTER_PRE_OPERATIONAL) == State.PRE_OPERATIONAL


def test_nmt_stop_and_reset_communication_as_cia_301():
    for s in (State.PRE_OPERATIONAL, State.OPERATIONAL):
        assert next_state(s, Event.STOP) == State.STOPPED
    assert next_state(State.STOPPED, Event.START) == State.OPERATIONAL
    assert next_state(State.STOPPED, Event.ENTER_PRE_OPERATIONAL) == State.PRE_OPERATIONAL
    assert next_state(State.STOPPED, Event.FAULT_DETECTED) == State.FAULT
    for s in (State.PRE_OPERATIONAL, State.OPERATIONAL, State.STOPPED):
        assert next_state(s, Event.RESET_COMMUNICATION) == State.PRE_OPERATIONAL
    assert next_state(State.FAULT, Event.RESET_COMMUNICATION) == State.FAULT   # the fault stays
    assert next_state(State.FAULT, Event.STOP) == State.FAULT


def test_the_heartbeat_state_bytes_are_cia_301s():
    from mcu_emulator.state_machine import NMT_STATE_OF
    assert {s.name: NMT_STATE_OF[s] for s in State} == {
        "BOOT": 0x00, "PRE_OPERATIONAL": 0x7F, "OPERATIONAL": 0x05, "STOPPED": 0x04, "FAULT": 0x7F}


def test_faults_from_every_running_state():
    assert next_state(State.OPERATIONAL, Event.FAULT_DETECTED) == State.FAULT
    assert next_state(State.PRE_OPERATIONAL, Event.FAULT_DETECTED) == State.FAULT
    assert next_state(State.BOOT, Event.FAULT_DETECTED) == State.BOOT


def test_fault_is_left_only_by_clear_fault_or_reset():
    leaving = {e for e in Event if next_state(State.FAULT, e) != State.FAULT}
    assert leaving == {Event.CLEAR_FAULT, Event.RESET_NODE}
    assert next_state(State.FAULT, Event.CLEAR_FAULT) == State.PRE_OPERATIONAL
    assert next_state(State.FAULT, Event.START) == State.FAULT


def test_reset_node_from_every_state_goes_to_boot():
    assert all(next_state(s, Event.RESET_NODE) == State.BOOT for s in State)


def test_events_without_entry_leave_the_state_unchanged():
    for s, e in itertools.product(State, Event):
        if (s, e) not in TRANSITIONS:
            assert next_state(s, e) == s
    assert DRIVING_STATES == {State.OPERATIONAL}


def test_state_values_match_the_dbc_value_table():
    import dbc
    table = dbc.load().get_message_by_name("LeftLeg_Status").get_signal_by_name("State").choices
    assert {int(k): str(v) for k, v in table.items()} == {s.value: s.name for s in State}
