"""Named simulated buses in this process: a channel name → one scheduler and one timed bus.

``can.Bus(interface="hilsim", channel="hil0")`` and the robot wiring both find the bus here, so
emulated MCUs and python-can programs in the same process share one clock and one wire.

A world's ``lock`` guards its simulation: whoever advances the scheduler or puts a frame on the
wire from a thread of its own (python-can's ``Notifier`` runs ``recv`` in one) holds it, and
``activity`` (a condition on that lock) wakes a ``recv`` waiting on an idle simulation.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

from hil.bus import SimBus
from hil.clock import Scheduler


@dataclass
class World:
    scheduler: Scheduler
    bus: SimBus
    lock: threading.RLock = field(default_factory=threading.RLock)
    activity: threading.Condition = field(init=False)
    idle_waiters: int = 0

    def __post_init__(self):
        self.activity = threading.Condition(self.lock)

    def notify_activity(self) -> None:
        """Wake ``recv`` calls waiting on an idle simulation (call with ``lock`` held)."""
        if self.idle_waiters:
            self.activity.notify_all()


_worlds: dict[str, World] = {}
_worlds_lock = threading.Lock()  # two threads opening the first bus of a channel get one world


def get_world(channel: str = "hil0", bitrate: int | None = None, seed: int = 0, fd: bool = False,
              data_bitrate: int | None = None) -> World:
    """The world of ``channel``, created on first use (1 Mbit/s unless ``bitrate`` says otherwise).

    ``fd`` makes a new channel a CAN FD bus whose data phase runs at ``data_bitrate`` (the nominal
    bit rate unless given); without it the channel is classic CAN only. Joining an existing
    channel with a different bit rate, or with ``fd`` on a classic-only one, is an error, as on a
    real bus.
    """
    if data_bitrate is not None and not fd:
        raise ValueError("a data bit rate is for CAN FD: pass fd=True with it")
    with _worlds_lock:
        world = _worlds.get(channel)
        if world is None:
            scheduler = Scheduler()
            nominal = bitrate or 1_000_000
            bus = SimBus(scheduler, nominal, name=channel, seed=seed,
                         data_bitrate_bps=(data_bitrate or nominal) if fd else None)
            world = World(scheduler, bus)
            _worlds[channel] = world
            return world
    bus = world.bus
    if bitrate is not None and bitrate != bus.bitrate_bps:
        raise ValueError(f"channel {channel!r} runs at {bus.bitrate_bps} bit/s, not {bitrate}")
    if fd and bus.data_bitrate_bps is None:
        raise ValueError(f"channel {channel!r} is classic CAN only, it cannot be joined with fd=True")
    if data_bitrate is not None and data_bitrate != bus.data_bitrate_bps:
        raise ValueError(f"channel {channel!r} runs its data phase at {bus.data_bitrate_bps} bit/s, not {data_bitrate}")
    return world


def drop_world(channel: str) -> None:
    _worlds.pop(channel, None)


def drop_all_worlds() -> None:
    _worlds.clear()
