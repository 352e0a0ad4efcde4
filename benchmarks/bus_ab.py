"""Classic-frame cost of hilsim now against an earlier revision, interleaved in one run.

    python benchmarks/bus_ab.py --base REV [--rounds 3] [--frames 20000]

The same loop as ``bus_vs_virtual.py`` (two hilsim buses on one channel, ``a.send(msg)`` then
``b.recv(1.0)`` for 20 000 mixed classic frames, seeded), run in a fresh interpreter against the
working tree and against ``REV`` (exported with ``git archive`` into a temporary directory),
alternating, ``--rounds`` times. Each child reports its best of 3 in CPU time
(``time.process_time``), which a machine shared with other jobs disturbs less than wall time;
python-can's ``virtual`` bus is timed beside as the yardstick.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tarfile
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent

CHILD = r'''
import random, sys, time, uuid
import can
rng = random.Random(0)
msgs = []
for _ in range(int(sys.argv[1])):
    ext = rng.random() < 0.2
    msgs.append(can.Message(arbitration_id=rng.randrange(0x20000000 if ext else 0x800), is_extended_id=ext,
                            data=bytes(rng.randrange(256) for _ in range(rng.randrange(9)))))
def loop(interface):
    channel = f"ab-{uuid.uuid4().hex[:8]}"
    a, b = can.Bus(interface=interface, channel=channel), can.Bus(interface=interface, channel=channel)
    t0 = time.process_time()
    for m in msgs:
        a.send(m)
        if b.recv(1.0) is None:
            raise RuntimeError("frame lost")
    dt = time.process_time() - t0
    a.shutdown(); b.shutdown()
    return dt / len(msgs) * 1e6
print(min(loop("hilsim") for _ in range(3)), min(loop("virtual") for _ in range(3)))
'''


def export(rev: str, into: pathlib.Path) -> None:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    with tempfile.TemporaryFile() as f:
        f.write(archive)
        f.seek(0)
        with tarfile.open(fileobj=f) as tar:
            tar.extractall(into, filter="data")


def measure(tree: pathlib.Path, frames: int) -> tuple[float, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CHILD, str(frames)], env=env, cwd=tree,
                         check=True, capture_output=True, text=True).stdout
    hilsim, virtual = map(float, out.split())
    return hilsim, virtual


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, help="the git revision to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--frames", type=int, default=20_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = pathlib.Path(tmp)
        export(args.base, base)
        rows = {"base": [], "now": []}
        print(f"hilsim send+recv, classic frames, µs/frame CPU time (virtual beside), base {args.base}:")
        for r in range(args.rounds):
            for name, tree in (("base", base), ("now", ROOT)):
                hilsim, virtual = measure(tree, args.frames)
                rows[name].append((hilsim, virtual))
                print(f"  round {r + 1} {name:>4}: hilsim {hilsim:6.2f}  virtual {virtual:6.2f}", flush=True)
    best = {k: min(h for h, _ in v) for k, v in rows.items()}
    print(f"best hilsim: base {best['base']:.2f}, now {best['now']:.2f} µs/frame "
          f"({100 * (best['now'] / best['base'] - 1):+.1f} %)")


if __name__ == "__main__":
    main()
