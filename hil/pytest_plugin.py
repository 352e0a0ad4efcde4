"""pytest fixtures for HIL tests on a simulated bus (registered through the ``pytest11`` entry point).

    def test_my_firmware(hil_bus, hil_can):
        hil_can.send(can.Message(arbitration_id=0x080, data=b""))
        reply = hil_can.recv(0.01)          # waits 10 ms of simulated time

    def test_under_faults(hil_bus, hil_fault):
        hil_fault("corrupt", can_id=0x181, count=3)

    @pytest.mark.hil_robot("biped15")          # default: posture_leg; a robot TOML path works too
    def test_the_leg_mcu(hil_robot, hil_can):
        hil_can.send(...)                      # the emulated MCUs answer on the same bus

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


def pytest_configure(config):
    config.addinivalue_line("markers", "hil_robot(name, seed=0): the robot the hil_robot fixture builds")


@pytest.fixture
def hil_robot(request, hil_world):
    """The emulated robot (``hil.robot.Robot``: MCU firmware, PDUs, actuators, plant) on
    ``hil_world``'s bus; ``posture_leg`` unless the test is marked ``hil_robot(NAME, seed=N)``."""
    from hil.robot import build_robot
    marker = request.node.get_closest_marker("hil_robot")
    name = marker.args[0] if marker and marker.args else "posture_leg"
    seed = marker.kwargs.get("seed", 0) if marker else 0
    return build_robot(hil_world, name, seed=seed)


@pytest.fixture
def hil_fault(hil_bus):
    """``hil_fault(kind, **rule)`` adds a fault rule (drop, corrupt, delay) to the bus."""

    def add(kind: str, **kwargs) -> FaultRule:
        return hil_bus.add_fault(FaultRule(kind, **kwargs))

    return add
