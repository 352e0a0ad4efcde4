"""Cost of one actuator sub-step: scalar `actuator_step` vs the numpy `ActuatorBank`.

Run: python benchmarks/pdu_step.py [--repeat N]
Prints the machine, the cost per sub-step for 2 (posture leg) and 15 (biped) actuators with each
implementation side by side, and what that means in wall seconds per simulated second at 4 and
8 kHz sub-steps (and at 1 kHz, the duty update rate of a position-mode MCU; the exact RL step
makes the sub-step as long as the duty stays constant).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from pdu_model import ActuatorBank, ActuatorState, LeadScrewActuatorParams, actuator_step
from sim.test_stand import TestStandParams, TestStandState, stand_step

DT = 125e-6


def _params(n: int) -> list[LeadScrewActuatorParams]:
    return [LeadScrewActuatorParams() for _ in range(n)]


def _inputs(n: int, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.2, 0.8, (steps, n)), rng.random((steps, n)) < 0.5,
            np.zeros((steps, n), bool), rng.uniform(-0.3, 0.3, (steps, n)),
            rng.uniform(-1.0, 1.0, (steps, n)))


def time_scalar(n: int, steps: int) -> float:
    ps = _params(n)
    states = [ActuatorState.initial(p) for p in ps]
    duty, dr, br, th, om = (a.tolist() for a in _inputs(n, steps))
    t0 = time.perf_counter()
    for k in range(steps):
        dk, rk, bk, tk, ok = duty[k], dr[k], br[k], th[k], om[k]
        for j in range(n):
            states[j], _ = actuator_step(ps[j], states[j], dk[j], rk[j], bk[j], 25.0, tk[j], ok[j], DT)
    return (time.perf_counter() - t0) / steps


def time_bank(n: int, steps: int) -> float:
    bank = ActuatorBank(_params(n))
    state = bank.initial_state()
    duty, dr, br, th, om = _inputs(n, steps)
    t0 = time.perf_counter()
    for k in range(steps):
        state, _ = bank.step(state, duty[k], dr[k], br[k], 25.0, th[k], om[k], DT)
    return (time.perf_counter() - t0) / steps


def time_stand(steps: int) -> float:
    p = TestStandParams()
    s = TestStandState.initial(p)
    t0 = time.perf_counter()
    for k in range(steps):
        s, _ = stand_step(p, s, 0.6 if (k // 4000) % 2 else 0.3, (k // 2000) % 2 == 0, False, 25.0, DT)
    return (time.perf_counter() - t0) / steps


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    ap.add_argument("--steps", type=int, default=4000, help="sub-steps per run")
    args = ap.parse_args()
    print(f"machine: {platform.platform()} | {platform.processor() or platform.machine()} | "
          f"python {platform.python_version()} | cpus {os.cpu_count()} | numpy {np.__version__}")
    rows = []
    for n in (1, 2, 15):
        s = min(time_scalar(n, args.steps) for _ in range(args.repeat))
        b = min(time_bank(n, args.steps) for _ in range(args.repeat))
        rows.append((n, s, b))
    stand = min(time_stand(args.steps) for _ in range(args.repeat))
    print(f"\n{'actuators':>9} | {'scalar us/sub-step':>18} | {'bank us/sub-step':>16} | {'scalar/bank':>11}")
    for n, s, b in rows:
        print(f"{n:>9} | {s * 1e6:>18.1f} | {b * 1e6:>16.1f} | {s / b:>11.2f}")
    print(f"\ntest stand (1 actuator + joint) sub-step: {stand * 1e6:.1f} us")
    print("\nwall seconds per simulated second (best implementation) -> max real-time factor of the PDU part alone")
    for n, s, b in rows[1:]:
        best, name = (s, "scalar") if s < b else (b, "bank")
        for rate in (1000, 4000, 8000):
            wall = best * rate
            print(f"  {n:>2} actuators at {rate:>5} Hz ({name:>6}): {wall:6.3f} s  -> {1 / wall:6.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
