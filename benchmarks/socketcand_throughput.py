"""socketcand server throughput: a raw-socket reader and python-can's stock client, with loss checks.

    python benchmarks/socketcand_throughput.py [--raw-seconds 10] [--raw-rates 1,2]
                                               [--pycan-seconds 60] [--pycan-fps 4000]

The server runs in its own process (``hil.serving.Service``, realtime), the reader in this one.

1. Raw reader at 100 % bus load: one emulated node keeps its transmit queue full of 8-byte frames
   (ID 0x555) whose payloads are drawn from 256 patterns with no stuff bits (111 bits each), so the
   bus carries 1e6/111 = 9,009 frames/s at rate 1. At ``--raw-rates`` > 1 the simulation runs faster
   than real time and the wall frame rate scales with it: that measures the server's headroom. The
   payload index is a sequence number mod 256: the reader counts gaps (lost frames).
2. python-can's ``socketcand`` client: an emulated node sends 8-byte frames with a 32-bit sequence
   number every 1/fps s of simulated time for ``--pycan-seconds`` of simulated time; the client's
   ``recv`` loop counts frames and gaps.
"""
from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import platform
import random
import socket
import time

from hil.bus import Frame
from hil.bus.frame import frame_bit_length

BABBLE_ID = 0x555
PERIODIC_ID = 0x123
WARMUP_S = 0.5


def zero_stuff_payloads(n: int = 256, seed: int = 1) -> list[bytes]:
    """``n`` distinct 8-byte payloads whose frame with ID 0x555 has no stuff bits (111 bits)."""
    patterns = [0x55, 0xAA, 0x5A, 0xA5, 0x69, 0x96, 0x65, 0x56, 0x6A, 0xA6, 0x59, 0x95, 0x9A, 0xA9]
    rng = random.Random(seed)
    found: dict[bytes, None] = {}
    while len(found) < n:
        data = bytes(rng.choice(patterns) for _ in range(8))
        if frame_bit_length(BABBLE_ID, False, False, 8, data) == 111:
            found[data] = None
    return list(found)


def _setup_back_to_back(world):
    payloads = zero_stuff_payloads()
    node = world.bus.attach("babbler", queue_size=4)
    state = {"i": 0}

    def refill(*_):
        while len(node.tx_queue) < 2:
            node.send(Frame(BABBLE_ID, payloads[state["i"] % len(payloads)]))
            state["i"] += 1
    node.on_transmitted.append(refill)
    refill()


def _make_periodic(fps: int):
    def setup(world):
        node = world.bus.attach("sender", queue_size=64)
        state = {"i": 0}

        def send(_t):
            node.send(Frame(PERIODIC_ID, state["i"].to_bytes(4, "big") + bytes(4)))
            state["i"] += 1
        world.scheduler.every(1_000_000_000 // fps, send)
    return setup


def _server(kind: str, duration_s: float, rate: float, fps: int, queue) -> None:
    from hil.serving import Service
    setup = _setup_back_to_back if kind == "babble" else _make_periodic(fps)
    service = Service(port=0, heartbeat=False, rate=rate, setup=setup,
                      server_options={"client_buffer_bytes": 4 << 20, "handshake_grace_s": 0.2})
    t0 = os.times()
    summary = asyncio.run(service.run(duration_s, ready=lambda: queue.put(service.server.port)))
    t1 = os.times()
    queue.put({
        "cpu_s": (t1.user - t0.user) + (t1.system - t0.system),
        "frames": summary["frames"],
        "realtime": summary["realtime"],
        "dropped_to_clients": summary["server"]["dropped_to_clients"],
    })


def _start_server(kind, duration_s, rate, fps=0):
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_server, args=(kind, duration_s, rate, fps, queue), daemon=True)
    proc.start()
    port = queue.get(timeout=30)
    return proc, queue, port


def _steady_rate(t_from, t_to, frames):
    """Frames per wall second after the warm-up (the first WARMUP_S s hold the handshake burst)."""
    if t_from is None or t_to is None or t_to <= t_from:
        return float("nan"), 0.0
    return t_to - t_from, frames / (t_to - t_from)


def raw_reader(duration_s: float, rate: float) -> dict:
    payload_index = {p.hex().upper().encode(): i for i, p in enumerate(zero_stuff_payloads())}
    proc, queue, port = _start_server("babble", duration_s + 1.0, rate)
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    buf = b""

    def element():
        nonlocal buf
        while b">" not in buf:
            buf += sock.recv(4096)
        head, _, buf = buf.partition(b">")
        return head
    assert element().strip() == b"< hi"
    sock.sendall(b"< open hil0 >")
    assert element().strip() == b"< ok"
    sock.sendall(b"< rawmode >")
    assert element().strip() == b"< ok"
    frames = gaps = lost = 0
    last = None
    first_wall = last_wall = measured_from = None
    measured_frames = 0
    sock.settimeout(5)
    tail = b""
    while True:
        try:
            chunk = sock.recv(1 << 18)
        except socket.timeout:
            break
        if not chunk:
            break
        now = time.perf_counter()
        parts = (tail + chunk).split(b">")
        tail = parts.pop()
        for part in parts:
            fields = part.split()
            if len(fields) < 4 or fields[1] != b"frame":
                continue
            index = payload_index.get(fields[4]) if len(fields) > 4 else None
            if index is None:
                continue
            if first_wall is None:
                first_wall = now
            if measured_from is None and now - first_wall >= WARMUP_S:
                measured_from, measured_frames = now, frames
            last_wall = now
            frames += 1
            if last is not None and index != (last + 1) % 256:
                gaps += 1
                lost += (index - last - 1) % 256
            last = index
    sock.close()
    server = queue.get(timeout=30)
    proc.join(10)
    wall, fps = _steady_rate(measured_from, last_wall, frames - measured_frames)
    return {"rate": rate, "frames": frames, "wall_s": wall, "fps": fps,
            "gaps": gaps, "lost_mod256": lost, "server": server}


def pycan_reader(duration_s: float, fps: int) -> dict:
    import logging

    import can
    # the stock client logs a warning for every recv that ends mid-message; that is normal here
    logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    proc, queue, port = _start_server("periodic", duration_s, 1.0, fps)
    bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=port)
    frames = gaps = lost = 0
    last = None
    first_wall = last_wall = measured_from = None
    measured_frames = 0
    idle_since = time.perf_counter()
    while True:
        msg = bus.recv(0.5)
        now = time.perf_counter()
        if msg is None:
            if not proc.is_alive() or now - idle_since > 5:
                break
            continue
        idle_since = now
        if msg.arbitration_id != PERIODIC_ID:
            continue
        seq = int.from_bytes(msg.data[:4], "big")
        if first_wall is None:
            first_wall = now
        if measured_from is None and now - first_wall >= WARMUP_S:
            measured_from, measured_frames = now, frames
        last_wall = now
        frames += 1
        if last is not None and seq != last + 1:
            gaps += 1
            lost += seq - last - 1
        last = seq
    bus.shutdown()
    server = queue.get(timeout=30)
    proc.join(10)
    wall, rate = _steady_rate(measured_from, last_wall, frames - measured_frames)
    return {"fps_target": fps, "frames": frames, "wall_s": wall, "fps": rate,
            "gaps": gaps, "lost": lost, "server": server}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--raw-seconds", type=float, default=10.0)
    parser.add_argument("--raw-rates", default="1,2")
    parser.add_argument("--pycan-seconds", type=float, default=60.0)
    parser.add_argument("--pycan-fps", type=int, default=4000)
    args = parser.parse_args()
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}")
    for rate in [float(r) for r in args.raw_rates.split(",") if r]:
        r = raw_reader(args.raw_seconds, rate)
        s = r["server"]
        rt = s["realtime"]
        print(f"raw reader, 100 % load, rate {rate:g}: {r['frames']} frames; steady {r['fps']:,.0f} frames/s "
              f"over {r['wall_s']:.2f} s wall after a {WARMUP_S:g} s warm-up; lost {r['lost_mod256']} (gaps {r['gaps']}), server drops "
              f"{s['dropped_to_clients']}; server CPU {s['cpu_s']:.1f} s; lateness p50 {rt['p50_lateness_ms']:.2f} ms "
              f"p99 {rt['p99_lateness_ms']:.2f} ms max {rt['max_lateness_ms']:.2f} ms, "
              f"{rt['late_events']}/{rt['events']} events > {rt['tolerance_ms']:g} ms")
    if args.pycan_seconds > 0:
        r = pycan_reader(args.pycan_seconds, args.pycan_fps)
        s = r["server"]
        rt = s["realtime"]
        print(f"python-can socketcand client, {args.pycan_fps} frames/s for {args.pycan_seconds:g} s simulated: "
              f"{r['frames']} frames; steady {r['fps']:,.0f} frames/s over {r['wall_s']:.2f} s wall; lost {r['lost']} "
              f"(gaps {r['gaps']}), server drops {s['dropped_to_clients']}; server CPU {s['cpu_s']:.1f} s; "
              f"lateness p99 {rt['p99_lateness_ms']:.2f} ms max {rt['max_lateness_ms']:.2f} ms")


if __name__ == "__main__":
    main()
