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

prints, for the twin alone, a whole tick and the compiled parts of its control period per
robot-step: the control ISRs, the ten current ISRs, the actuator bank's ten sub-steps (and, on a
bank that does them apart, its kinematics once), the whole drive period (bank, current-sense ADC,
current ISRs), and the rest of the tick (sensors, packing, the inertia solve, the plant: the tick
less the control ISRs and the drive period). The parts run on copies of a warmed-up twin's arrays,
made before timing; the script runs on a checkout of either bank.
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
import pdu_model._bank_numba as kb
try:
    from hil.robot import kernels as fast
except ImportError:             # a tree from before the rooms
    from hil.robot import _fast as fast
from hil.robot.twin import Twin
from mcu_emulator.core import control_isr_rows, current_isr_rows
n = {n}
twin = Twin("posture_leg", n, 1)
twin.start()
tau = np.tile([-6.81, 0.0], (n, 1))
fields = ("AnklePitch_Torque", "AnkleRoll_Torque")
def tick():
    twin.setpoints(0, 0, "TORQUE", tau, fields=fields)
    twin.step()
    twin.corners_n(0)
for _ in range(50):
    tick()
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
# the parts run on copies of the twin's arrays, made once (the copies are not timed)
W, WI, WB, BF, BB, K, P = d.W.copy(), d.WI.copy(), d.WB.copy(), d.BF.copy(), d.BB.copy(), d.K, d.bank.packed_params
buf, bbuf, F, I = d.buf.copy(), d.bbuf.copy(), a.F.copy(), a.I.copy()
S = getattr(d.bank, "substep_constants", None)      # None: a bank without hoisted constants
PI = getattr(d.bank, "param_columns", None)
PS = (P,) if S is None else (P, S)
div, dt = d.divider, K[fast.K_SUB_S]
bank_in = (W[fast.W_DUTY], WB[0], WB[1], W[fast.W_SUPPLY_V])
bank_state = (BF[0], BF[1], BF[2], BB[0], BB[1], BF[3], BF[4])
if S is None:
    def bank_period():
        for _ in range(div):
            kb.step_inplace(*bank_in, W[fast.W_Q], W[fast.W_QD], dt, *bank_state, P, buf, bbuf)
else:
    def bank_period():
        kb.kinematics(W[fast.W_Q], W[fast.W_QD], P, PI, buf)
        for _ in range(div):
            kb.substep_inplace(*bank_in, dt, *bank_state, P, PI, S, buf, bbuf)
noise = np.zeros((div, d.n))
parts = {{"tick": best(tick, 10),
         "control_isrs": best(lambda: control_isr_rows(0, a.rows, 50_000_000, *a.kernel_args())),
         "current_isrs": div * best(lambda: current_isr_rows(0, a.rows, F, I, a.RF, a.RI)),
         "bank_substeps": best(bank_period),
         "drive_period": best(lambda: fast.drive_period(0, div, K, W, WI, WB, BF, BB, *PS, buf, bbuf, noise,
                                                         F, I, a.RF, a.RI))}}
parts["rest_of_tick"] = parts["tick"] - parts["control_isrs"] - parts["drive_period"]
for name, us in parts.items():
    print(name, us)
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
