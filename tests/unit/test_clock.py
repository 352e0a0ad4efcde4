import pytest

from hil.clock import Scheduler


def test_events_run_in_time_priority_then_insertion_order():
    s = Scheduler()
    order = []
    s.call_at(20, order.append, "late")
    s.call_at(10, order.append, "b", priority=5)
    s.call_at(10, order.append, "a", priority=1)
    s.call_at(10, order.append, "c", priority=5)
    s.run_until(100)
    assert order == ["a", "b", "c", "late"] and s.now_ns == 100


def test_periodic_is_exact_and_cancellable():
    s = Scheduler()
    times = []
    task = s.every(333_333, times.append, start_ns=7)
    s.run_until(1_000_000)
    assert times == [7, 333_340, 666_673]  # the next would be at 1_000_006
    task.cancel()
    s.run_until(5_000_000)
    assert len(times) == 3


def test_run_until_true_stops_at_condition_or_deadline():
    s = Scheduler()
    hits = []
    s.every(1000, hits.append)
    assert s.run_until_true(lambda: len(hits) == 3, deadline_ns=None)
    assert s.now_ns == 2000
    assert not s.run_until_true(lambda: False, deadline_ns=5500)
    assert s.now_ns == 5500 and hits[-1] == 5000


def test_cancel_and_past_scheduling():
    s = Scheduler()
    ran = []
    ev = s.call_at(10, ran.append, 1)
    ev.cancel()
    s.run_until(20)
    assert ran == [] and s.peek_ns() is None
    with pytest.raises(ValueError, match="past"):
        s.call_at(5, ran.append, 2)
    with pytest.raises(ValueError, match="period"):
        s.every(0, ran.append)
