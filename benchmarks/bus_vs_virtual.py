"""Per-frame cost of the timed bus (``hilsim``) against python-can's ``virtual`` bus, same frames.

    python benchmarks/bus_vs_virtual.py [--frames 20000] [--repeat 5] [--profile]

Each side: two python-can buses on one channel; for every frame ``a.send(msg)`` then
``b.recv(timeout)``. The hilsim side also computes the frame's bitstream (CRC, stuff bits),
arbitrates, schedules the end-of-frame event and advances simulated time in ``recv``; the virtual
side copies the message into the other bus's queue. Best of ``--repeat`` runs, interleaved.
``--profile`` prints where the hilsim time goes (cProfile, sorted by own time).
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


def make_messages(n: int, seed: int = 0) -> list[can.Message]:
    """Mixed traffic: standard and extended IDs, 0..8 bytes, random payloads (seeded)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        ext = rng.random() < 0.2
        can_id = rng.randrange(0x20000000 if ext else 0x800)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        out.append(can.Message(arbitration_id=can_id, is_extended_id=ext, data=data))
    return out


def run(interface: str, messages: list[can.Message]) -> float:
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    a = can.Bus(interface=interface, channel=channel)
    b = can.Bus(interface=interface, channel=channel)
    try:
        recv = b.recv
        send = a.send
        t0 = time.perf_counter()
        for msg in messages:
            send(msg)
            got = recv(1.0)
            if got is None:
                raise RuntimeError(f"{interface}: frame lost")
        return time.perf_counter() - t0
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
    messages = make_messages(args.frames)
    best = {"virtual": float("inf"), "hilsim": float("inf")}
    for _ in range(args.repeat):
        for interface in best:
            best[interface] = min(best[interface], run(interface, messages))
    per = {k: v / args.frames * 1e6 for k, v in best.items()}
    print(f"{args.frames} frames, send + recv, best of {args.repeat}:")
    print(f"  virtual: {per['virtual']:.2f} µs/frame")
    print(f"  hilsim : {per['hilsim']:.2f} µs/frame")
    print(f"  ratio hilsim/virtual: {per['hilsim'] / per['virtual']:.2f}x (goal <= 1.5x)")
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        run("hilsim", messages)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(18)


if __name__ == "__main__":
    main()
