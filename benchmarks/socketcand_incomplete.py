"""How often python-can's stock socketcand client logs "Got incomplete message" on served traffic.

    python benchmarks/socketcand_incomplete.py [--seconds 10] [--robot posture_leg] [--repeat 1]
                                                [--cases none/none,512/none,512/64]

python-can's client (``can/interfaces/socketcand/socketcand.py``) reads the TCP stream with
``recv(1024)`` and logs a warning each time a read ends inside a ``< ... >`` element: ordinary TCP
splits, harmless, but they garble ``can.viewer`` and ``cantools monitor``. For each case
``MAX_WRITE/SLOT`` in ``--cases`` (the server's ``max_write_bytes`` and ``slot_bytes``; ``none``:
the whole batch of a loop iteration in one write / elements unpadded, as before both existed), one run:
the server (``hil serve``'s ``Service`` with ``--robot``) in its own process, the client in this
one, ``recv`` for ``--seconds`` of wall time; it prints the frames received and the warnings the
client logged, side by side. The runs alternate settings, so machine load hits both alike.
"""
from __future__ import annotations

import argparse
import asyncio
import logging
import multiprocessing as mp
import os
import platform
import time

INCOMPLETE = "Got incomplete message"
CLIENT_LOGGER = "can.interfaces.socketcand.socketcand"


def _server(robot: str, duration_s: float, options: dict, queue) -> None:
    from hil.serving import Service
    service = Service(port=0, robot=robot, server_options=options)
    summary = asyncio.run(service.run(duration_s, ready=lambda: queue.put(service.server.port)))
    queue.put({"frames": summary["frames"], "dropped_to_clients": summary["server"]["dropped_to_clients"]})


class _Count(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.incomplete = 0
        self.other = 0

    def emit(self, record: logging.LogRecord) -> None:
        if INCOMPLETE in record.getMessage():
            self.incomplete += 1
        else:
            self.other += 1


def one_run(robot: str, seconds: float, max_write_bytes: int | None, slot_bytes: int | None) -> dict:
    import can
    options = {"max_write_bytes": max_write_bytes, "slot_bytes": slot_bytes}
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_server, args=(robot, seconds + 3.0, options, queue), daemon=True)
    proc.start()
    port = queue.get(timeout=60)
    counter = _Count()
    logger = logging.getLogger(CLIENT_LOGGER)
    logger.addHandler(counter)
    logger.propagate = False
    bus = can.Bus(interface="socketcand", channel="hil0", host="127.0.0.1", port=port)
    frames = 0
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            if bus.recv(0.2) is not None:
                frames += 1
    finally:
        bus.shutdown()
        logger.removeHandler(counter)
    server = queue.get(timeout=60)
    proc.join(10)
    return {"max_write_bytes": max_write_bytes, "slot_bytes": slot_bytes, "frames": frames, "incomplete": counter.incomplete,
            "other_warnings": counter.other, "server": server}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--robot", default="posture_leg")
    parser.add_argument("--cases", default="none/none,512/none,512/64",
                        help="comma-separated MAX_WRITE_BYTES/SLOT_BYTES server settings ('none': unbounded/unpadded)")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()

    def value(text):
        return None if text.strip() == "none" else int(text)
    cases = [tuple(value(v) for v in case.split("/")) for case in args.cases.split(",")]
    print(f"load {os.getloadavg()[0]:.1f} ({os.cpu_count()} CPUs, {platform.python_version()}), "
          f"{args.robot}, {args.seconds:g} s per run")
    for _ in range(args.repeat):
        for write, slot in cases:
            r = one_run(args.robot, args.seconds, write, slot)
            print(f"max_write_bytes {str(write):>4}, slot_bytes {str(slot):>4}: {r['frames']:6d} frames, "
                  f"{r['incomplete']:4d} '{INCOMPLETE}' warnings, {r['other_warnings']} other warnings, "
                  f"server dropped {r['server']['dropped_to_clients']}")


if __name__ == "__main__":
    main()
