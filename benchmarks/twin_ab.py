"""The GA's driven plant before / after a change, side by side: CPU time per robot-step.

    git archive <commit> | tar -x -C /tmp/before      # the checkout before the change
    python benchmarks/twin_ab.py /tmp/before . [--n 1000] [--ticks 300] [--rounds 3]

Each checkout runs in its own process with itself first on ``sys.path``, alternating for
``--rounds`` rounds so that load drifts hit both; the best of each is printed with the ratio
after / before. One robot-step is what an evaluation does per robot and control period: hand
over a torque command (the 6.81 Nm static hold of the 10 deg posture, tau_y), step the plant,
read the next Corners reading. A checkout with ``hil.robot.twin`` runs the batched twin of
posture_leg (``Twin.setpoints`` / ``step`` / ``corners_n``); one without it runs
``hil.brain.driven_plant.DrivenPosturePlant`` (the compiled replica that the twin replaced).
``time.process_time``: the machine is shared.

    python benchmarks/twin_ab.py --parts . [--n 1000]

prints, for the twin alone, the compiled parts of its control period per robot-step: the control
ISRs, the ten current ISRs, the ten sub-steps of the actuator bank, and the whole drive period.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

CASE = r'''
import time, numpy as np
n, ticks = {n}, {ticks}
tau = np.tile([0.0, -6.81], (n, 1))
try:
    from hil.robot.twin import Twin
except ImportError:
    Twin = None
if Twin is not None:
    plant = Twin("posture_leg", n, 1)
    plant.start()
    fields = ("AnklePitch_Torque", "AnkleRoll_Torque")
    def tick():
        plant.setpoints(0, 0, "TORQUE", tau[:, ::-1], fields=fields)
        plant.step()
        plant.corners_n(0)
    kind = "twin"
else:
    from hil.brain.driven_plant import DrivenPosturePlant
    plant = DrivenPosturePlant(n=n, seed=1)
    def tick():
        plant.step(tau)
        plant.corner_forces_n
    kind = "replica"
for _ in range(20):
    tick()
t0 = time.process_time()
for _ in range(ticks):
    tick()
print(kind, (time.process_time() - t0) / (n * ticks) * 1e6)
'''


def run_case(checkout: Path, n: int, ticks: int) -> tuple[str, float]:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    out = subprocess.run([sys.executable, "-c", CASE.format(n=n, ticks=ticks)], cwd=checkout, env=env,
                         check=True, capture_output=True, text=True).stdout.split()
    return out[-2], float(out[-1])


PARTS = r'''
import time, numpy as np
from hil.robot import kernels
from hil.robot.twin import Twin
from mcu_emulator.core import control_isr_rows, current_isr_rows
from pdu_model._bank_numba import step_inplace
n = {n}
twin = Twin("posture_leg", n, 1)
twin.start()
tau = np.tile([-6.81, 0.0], (n, 1))
for _ in range(50):
    twin.setpoints(0, 0, "TORQUE", tau, fields=("AnklePitch_Torque", "AnkleRoll_Torque"))
    twin.step()
d, a = twin.drive, twin.arrays
def best(f, r=30):
    f()
    b = 1e9
    for _ in range(5):
        t = time.process_time()
        for _ in range(r):
            f()
        b = min(b, (time.process_time() - t) / r)
    return b / n * 1e6
W, WB, BF, BB, K, P = d.W, d.WB, d.BF, d.BB, d.K, d.bank.packed_params
div = d.divider
print("control_isrs", best(lambda: control_isr_rows(0, a.rows, 50_000_000, *a.kernel_args())))
print("current_isrs", div * best(lambda: current_isr_rows(0, a.rows, a.F, a.I, a.RF, a.RI)))
print("bank_substeps", div * best(lambda: step_inplace(
    W[kernels.W_DUTY], WB[0], WB[1], W[kernels.W_SUPPLY_V], W[kernels.W_Q], W[kernels.W_QD], K[kernels.K_SUB_S],
    BF[0].copy(), BF[1].copy(), BF[2].copy(), BB[0].copy(), BB[1].copy(), BF[3].copy(), BF[4].copy(),
    P, d.buf.copy(), d.bbuf.copy())))
noise = np.zeros((div, d.n))
print("drive_period", best(lambda: kernels.drive_period(0, div, K, W.copy(), d.WI.copy(), WB.copy(), BF.copy(),
      BB.copy(), P, d.buf.copy(), d.bbuf.copy(), noise, a.F.copy(), a.I.copy(), a.RF, a.RI)))
'''


def parts(checkout: Path, n: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    out = subprocess.run([sys.executable, "-c", PARTS.format(n=n)], cwd=checkout, env=env, check=True,
                         capture_output=True, text=True).stdout.split("\n")
    return {line.split()[0]: float(line.split()[1]) for line in out if line.strip()}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--parts":
        p = argparse.ArgumentParser()
        p.add_argument("--parts", type=Path)
        p.add_argument("--n", type=int, default=1000)
        a = p.parse_args()
        for name, us in parts(a.parts, a.n).items():
            print(f"{name:14s} {us:.3f} us per robot-step (n = {a.n})")
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    best = {}
    kinds = {}
    for _ in range(args.rounds):
        for side in ("before", "after"):
            kind, us = run_case(getattr(args, side), args.n, args.ticks)
            kinds[side] = kind
            best[side] = min(best.get(side, us), us)
    result = {"n": args.n, "ticks": args.ticks, "rounds": args.rounds,
              "before": {"plant": kinds["before"], "us_per_robot_step": best["before"]},
              "after": {"plant": kinds["after"], "us_per_robot_step": best["after"]},
              "ratio_after_over_before": best["after"] / best["before"],
              "python": platform.python_version(), "machine": platform.machine()}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"n = {args.n}, {args.ticks} ticks, best of {args.rounds} (CPU us per robot-step)")
        print(f"  before ({kinds['before']}): {best['before']:.3f}")
        print(f"  after  ({kinds['after']}): {best['after']:.3f}")
        print(f"  after / before: {result['ratio_after_over_before']:.2f}")


if __name__ == "__main__":
    main()
