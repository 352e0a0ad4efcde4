"""hilsim and threads: python-can Notifier threads on buses of one simulated channel.

Each Notifier thread calls ``recv`` in its own thread, so the simulation (firmware kernels, plant,
the wire) is advanced from two threads. Both buses must see every frame, exactly as one
single-threaded bus does; an exception in a Notifier thread is recorded, not lost.
"""
import threading

import can

from hil.robot import build_robot
from hil.world import drop_world, get_world

HORIZON_S = 1.0


class Collect(can.Listener):
    def __init__(self, done: threading.Event):
        self.frames: list[tuple[int, float]] = []
        self.errors: list[BaseException] = []
        self._done = done

    def on_message_received(self, msg: can.Message) -> None:
        if msg.timestamp > HORIZON_S:
            self._done.set()
        else:
            self.frames.append((msg.arbitration_id, round(msg.timestamp * 1e9)))

    def on_error(self, exc: Exception) -> None:
        self.errors.append(exc)
        self._done.set()


def frames_one_thread(channel: str) -> list[tuple[int, int]]:
    world = get_world(channel)
    build_robot(world, "posture_leg", seed=0)
    bus = can.Bus(interface="hilsim", channel=channel)
    got = []
    try:
        while (msg := bus.recv(1.0)) is not None and msg.timestamp <= HORIZON_S:
            got.append((msg.arbitration_id, round(msg.timestamp * 1e9)))
    finally:
        bus.shutdown()
        drop_world(channel)
    return got


def test_two_notifier_threads_on_one_channel_see_every_frame():
    expected = frames_one_thread("threads-ref")
    channel = "threads-two"
    world = get_world(channel)
    build_robot(world, "posture_leg", seed=0)
    buses = [can.Bus(interface="hilsim", channel=channel) for _ in range(2)]
    done = [threading.Event(), threading.Event()]
    listeners = [Collect(d) for d in done]
    notifiers = [can.Notifier(bus, [listener], timeout=0.01) for bus, listener in zip(buses, listeners)]
    try:
        for d in done:
            assert d.wait(300), "a Notifier thread saw no frame past the horizon"
    finally:
        for n in notifiers:
            n.stop()
        for b in buses:
            b.shutdown()
        drop_world(channel)
    assert [l.errors for l in listeners] == [[], []]
    assert len(expected) > 2000
    assert listeners[0].frames == expected
    assert listeners[1].frames == expected
