"""Per-frame cost of the timed bus (``hilsim``) against python-can's ``virtual`` bus, same frames.

    python benchmarks/bus_vs_virtual.py [--frames 20000] [--repeat 5] [--profile]

Each side: two python-can buses on one channel; for every frame ``a.send(msg)`` then
``b.recv(timeout)``. The hilsim side also computes the frame's bitstream (CRC, stuff bits),
arbitrates, schedules the end-of-frame event and advances simulated time in ``recv``; the virtual
side copies the message into the other bus's queue. Best of ``--repeat`` runs, interleaved,
in CPU time (``time.process_time``: on a machine shared with other jobs, wall time also counts the
time the process waits for a core).
Three traffic mixes, all in one run: classic frames of 0..8 bytes (standard and extended IDs),
classic 8-byte frames, and 64-byte CAN FD frames with BRS (hilsim on a 1 Mbit/s / 5 Mbit/s FD
channel, virtual with ``protocol=CAN_FD``); random payloads, so no frame repeats.
``--profile`` prints where the hilsim time goes for the first mix (cProfile, sorted by own time).
"""
from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import random
import time
import uuid

import can

from hil.world import drop_world


def make_messages(n: int, seed: int = 0, n_bytes: int | None = None, fd: bool = False) -> list[can.Message]:
    """Standard and extended IDs, random payloads (seeded) of ``n_bytes`` (None: 0..8 at random)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        ext = rng.random() < 0.2
        can_id = rng.randrange(0x20000000 if ext else 0x800)
        size = rng.randrange(9) if n_bytes is None else n_bytes
        data = bytes(rng.randrange(256) for _ in range(size))
        out.append(can.Message(arbitration_id=can_id, is_extended_id=ext, data=data, is_fd=fd, bitrate_switch=fd))
    return out


MIXES = {  # name: (messages' n_bytes, FD)
    "classic 0..8 B": (None, False),
    "classic 8 B": (8, False),
    "FD 64 B + BRS": (64, True),
}


def bus_options(interface: str, fd: bool) -> dict:
    if not fd:
        return {}
    if interface == "hilsim":
        return {"fd": True, "data_bitrate": 5_000_000}
    return {"protocol": can.CanProtocol.CAN_FD}


def run(interface: str, messages: list[can.Message], fd: bool = False) -> float:
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    a = can.Bus(interface=interface, channel=channel, **bus_options(interface, fd))
    b = can.Bus(interface=interface, channel=channel, **bus_options(interface, fd))
    try:
        recv = b.recv
        send = a.send
        t0 = time.process_time()
        for msg in messages:
            send(msg)
            got = recv(1.0)
            if got is None:
                raise RuntimeError(f"{interface}: frame lost")
        return time.process_time() - t0
    finally:
        a.shutdown()
        b.shutdown()
        if interface == "hilsim":
            drop_world(channel)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    print(f"machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, python-can {can.__version__}")
    traffic = {name: (make_messages(args.frames, n_bytes=n_bytes, fd=fd), fd)
               for name, (n_bytes, fd) in MIXES.items()}
    best = {(name, interface): float("inf") for name in MIXES for interface in ("virtual", "hilsim")}
    for _ in range(args.repeat):
        for (name, interface) in best:
            messages, fd = traffic[name]
            best[name, interface] = min(best[name, interface], run(interface, messages, fd))
    per = {k: v / args.frames * 1e6 for k, v in best.items()}
    print(f"{args.frames} frames per mix, send + recv, best of {args.repeat} (µs/frame):")
    print(f"  {'mix':<16} {'virtual':>8} {'hilsim':>8} {'hilsim/virtual':>15}")
    for name in MIXES:
        v, h = per[name, "virtual"], per[name, "hilsim"]
        print(f"  {name:<16} {v:8.2f} {h:8.2f} {h / v:14.2f}x")
    print("  (goal for classic traffic: hilsim/virtual <= 1.5x)")
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        run("hilsim", traffic["classic 0..8 B"][0])
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(18)


if __name__ == "__main__":
    main()
