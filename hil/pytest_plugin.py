"""pytest fixtures for HIL tests on a simulated bus (registered through the ``pytest11`` entry point).

    def test_my_firmware(hil_bus, hil_can):
        hil_can.send(can.Message(arbitration_id=0x080, data=b""))
        reply = hil_can.recv(0.01)          # waits 10 ms of simulated time

    def test_under_faults(hil_bus, hil_fault):
        hil_fault("corrupt", can_id=0x181, count=3)

Each test gets a fresh simulated bus on its own channel, so tests never share state.
"""
from __future__ import annotations

import itertools

import pytest

from hil.bus import FaultRule
from hil.world import World, drop_world, get_world

_channels = itertools.count()


@pytest.fixture
def hil_world() -> World:
    """A fresh scheduler and 1 Mbit/s timed bus on a private channel name."""
    channel = f"pytest-hil-{next(_channels)}"
    world = get_world(channel, 1_000_000)
    yield world
    drop_world(channel)


@pytest.fixture
def hil_bus(hil_world):
    """The timed bus (``hil.bus.SimBus``) of ``hil_world``."""
    return hil_world.bus


@pytest.fixture
def hil_can(hil_world):
    """A python-can bus (interface ``hilsim``) joined to ``hil_world``'s wire."""
    import can

    bus = can.Bus(interface="hilsim", channel=hil_world.bus.name, bitrate=hil_world.bus.bitrate_bps)
    yield bus
    bus.shutdown()


@pytest.fixture
def hil_fault(hil_bus):
    """``hil_fault(kind, **rule)`` adds a fault rule (drop, corrupt, delay) to the bus."""

    def add(kind: str, **kwargs) -> FaultRule:
        return hil_bus.add_fault(FaultRule(kind, **kwargs))

    return add
