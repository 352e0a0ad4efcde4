"""Frames per ID in bounded memory: a flood of distinct IDs keeps the table small, totals exact."""
import json
import tracemalloc

import pytest

from hil.bus import Frame, SimBus
from hil.bus.stats import BoundedIdCounter, BusStatistics
from hil.clock import Scheduler

HEAVY = {0x080: 5000, 0x181: 3000, 0x701: 200}      # a robot's own IDs, interleaved with the flood


def _flooded(stats: BusStatistics, distinct: int = 100_000) -> None:
    heavy = [cid for cid, n in HEAVY.items() for _ in range(n)]
    step = distinct // len(heavy) + 1
    h = 0
    for i in range(distinct):
        stats.frame(0x1000000 + i, 130)              # extended IDs, each seen once
        if i % step == 0 and h < len(heavy):
            stats.frame(heavy[h], 111)
            h += 1
    for cid in heavy[h:]:
        stats.frame(cid, 111)


def test_100k_distinct_ids_keep_the_table_bounded_and_the_totals_exact():
    stats = BusStatistics(max_ids=64)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        _flooded(stats)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    per_id = stats.frames_per_id
    assert len(per_id) <= 2 * 64
    assert grown < 100_000, grown      # bytes: flat (a dict of 100k ints would be ~10 MB)
    total = 100_000 + sum(HEAVY.values())
    assert stats.frames == total == per_id.total()
    for cid, n in HEAVY.items():
        assert per_id[cid] == n        # the busy IDs were never pruned: exact
    out = stats.as_dict(10**9)
    assert len(out["frames_per_id"]) <= 64
    assert sum(out["frames_per_id"].values()) + out["frames_per_id_other"] == total
    assert {f"0x{cid:X}": n for cid, n in HEAVY.items()}.items() <= out["frames_per_id"].items()
    assert len(json.dumps(out)) < 5_000


def test_few_ids_are_counted_exactly_with_nothing_in_other():
    counter = BoundedIdCounter(max_ids=4)
    for i in range(1000):
        counter.add(i % 8)               # 8 IDs = 2 * max_ids: still exact
    assert dict(counter.items()) == {k: 125 for k in range(8)}
    assert counter.other_frames == 0 and counter.pruned_ids == 0
    assert counter[99] == 0 and 99 not in counter


def test_pruning_keeps_the_largest_counts_ties_to_the_first_seen():
    counter = BoundedIdCounter(max_ids=2)
    for cid, n in ((1, 5), (2, 1), (3, 7), (4, 1)):
        for _ in range(n):
            counter.add(cid)
    counter.add(5)                       # a fifth ID: prune to the two largest, then count it
    assert dict(counter.items()) == {3: 7, 1: 5, 5: 1}
    assert counter.other_frames == 2 and counter.pruned_ids == 2
    assert counter.top() == {3: 7, 1: 5}
    assert counter.total() == 15


def test_the_bus_counts_frames_per_id():
    scheduler = Scheduler()
    bus = SimBus(scheduler)
    a, _ = bus.attach("a"), bus.attach("rx")
    for i in range(20):
        a.send(Frame(0x10 + i % 2, bytes(2)))
    scheduler.run_until(10_000_000)
    assert bus.stats.frames_per_id[0x10] == 10 and bus.stats.frames_per_id[0x11] == 10
    assert bus.status()["frames_per_id_other"] == 0


def test_bad_max_ids():
    with pytest.raises(ValueError, match="max_ids"):
        BoundedIdCounter(0)
