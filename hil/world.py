"""Named simulated buses in this process: a channel name → one scheduler and one timed bus.

``can.Bus(interface="hilsim", channel="hil0")`` and the robot wiring both find the bus here, so
emulated MCUs and python-can programs in the same process share one clock and one wire.
"""
from __future__ import annotations

from dataclasses import dataclass

from hil.bus import SimBus
from hil.clock import Scheduler


@dataclass
class World:
    scheduler: Scheduler
    bus: SimBus


_worlds: dict[str, World] = {}


def get_world(channel: str = "hil0", bitrate: int | None = None, seed: int = 0) -> World:
    """The world of ``channel``, created on first use (1 Mbit/s unless ``bitrate`` says otherwise).

    Joining an existing channel with a different bit rate is an error, as on a real bus.
    """
    world = _worlds.get(channel)
    if world is None:
        scheduler = Scheduler()
        world = World(scheduler, SimBus(scheduler, bitrate or 1_000_000, name=channel, seed=seed))
        _worlds[channel] = world
    elif bitrate is not None and bitrate != world.bus.bitrate_bps:
        raise ValueError(f"channel {channel!r} runs at {world.bus.bitrate_bps} bit/s, not {bitrate}")
    return world


def drop_world(channel: str) -> None:
    _worlds.pop(channel, None)


def drop_all_worlds() -> None:
    _worlds.clear()
