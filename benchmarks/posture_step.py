"""Posture plant step cost per robot-step: numpy batched vs numba kernel vs a pure-Python loop.

    python benchmarks/posture_step.py [--quick]

All three run the same equations in the same process, side by side; the pure-Python loop
(python_step below, one robot at a time on Python floats with math) is checked against the numpy
step before timing. Robots hold the 10-degree
posture with the static torque under small perturbations, so none falls (fallen robots are
skipped and would make a step cheaper); the script checks that.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np

from sim.posture import PostureParams, PosturePlant
from sim.posture import dynamics
from sim.posture.kernel import posture_step_inplace
from sim.posture.params import KP_DT


def python_step(state, torques_nm, perturbation, kp, t_s, fallen, forces_out):
    """The posture step one robot at a time in plain Python (same equations as the kernel)."""
    m_f, m, L, g = kp[0], kp[1], kp[2], kp[3]
    k, c, hl, hw, ix, iy, h, leg_fall, foot_fall = (float(v) for v in kp[4:13])
    m_f, m, L, g = float(m_f), float(m), float(L), float(g)
    foot_fixed = kp[13] != 0.0
    corners = ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    root2_t = math.sqrt(2.0) * t_s
    rows, tq, pert = state.tolist(), torques_nm.tolist(), perturbation.tolist()
    for i, s in enumerate(rows):
        if not fallen[i]:
            p = pert[i]
            tx = tq[i][0] + (p[0] * math.cos(p[1] * t_s) + p[2] * math.sin(p[3] * root2_t))
            ty = tq[i][1] + (p[4] * math.cos(p[5] * t_s) + p[6] * math.sin(p[7] * root2_t))
            f = [max(0.0, -k * (s[0] + y * s[1] - x * s[2]) - c * (s[5] + y * s[6] - x * s[7]))
                 for x, y in corners]
            sa, ca, sb, cb = math.sin(s[3]), math.cos(s[3]), math.sin(s[4]), math.cos(s[4])
            da, db = s[8], s[9]
            if foot_fixed:
                zdd = phidd = thdd = 0.0
            else:
                r_z = sum(f) - (m_f + m) * g + m * L * (ca * cb * (da * da + db * db) - 2.0 * sa * sb * da * db)
                r_a = tx / cb + m * g * L * sa + 2.0 * m * L * L * sb * da * db
                r_b = ty + m * g * L * ca * sb - m * L * L * sb * cb * da * da
                zdd = (r_z + (sa * r_a + ca * sb * r_b) / L) / (m_f + m * (ca * cb) ** 2)
                phidd = (sum(fi * y for fi, (x, y) in zip(f, corners)) - tx) / ix
                thdd = (-sum(fi * x for fi, (x, y) in zip(f, corners)) - ty) / iy
            g_eff = g + zdd
            add = (tx / cb + m * L * g_eff * sa + 2.0 * m * L * L * sb * da * db) / (m * L * L * cb)
            bdd = (ty + m * L * g_eff * ca * sb - m * L * L * sb * cb * da * da) / (m * L * L)
            for j, acc in zip(range(5, 10), (zdd, phidd, thdd, add, bdd)):
                s[j] += h * acc
            for j in range(5):
                s[j] += h * s[j + 5]
            ok = (abs(s[3]) <= leg_fall and abs(s[4]) <= leg_fall and abs(s[1]) <= foot_fall
                  and abs(s[2]) <= foot_fall and all(math.isfinite(v) for v in s))
            if not ok:
                fallen[i] = True
            state[i] = s
        for j, (x, y) in enumerate(corners):
            forces_out[i, j] = max(0.0, -k * (s[0] + y * s[1] - x * s[2]) - c * (s[5] + y * s[6] - x * s[7]))


def check_python_step_agrees() -> float:
    a = setup(50)
    b = tuple(x.copy() for x in a)
    for step in range(200):
        dynamics.step_numpy(a[0], a[1], a[2], a[3], step * 1e-3, a[4], a[5])
        python_step(b[0], b[1], b[2], b[3], step * 1e-3, b[4], b[5])
    worst = float(np.abs(a[0] - b[0]).max())
    if worst > 1e-9:
        raise SystemExit(f"pure-Python loop disagrees with numpy by {worst:g}")
    return worst


def setup(n: int):
    params = PostureParams(perturbation_amplitude_max_nm=0.02)
    plant = PosturePlant(params, n=n, seed=1)
    torques = dynamics.static_torques_nm(plant.leg_angles_rad, params)
    return (plant.state.copy(), torques, plant.perturbation.copy(), params.kernel_params,
            plant.fallen.copy(), np.zeros((n, 4)))


def time_per_robot_step_us(step, n: int, budget_s: float) -> tuple[float, bool]:
    """Best over repeats of up to 1000 steps (1 s simulated, from a fresh state each time, so the
    open-loop held posture does not drift far); returns (us per robot-step, any robot fell)."""
    state0, torques, pert, kp, fallen0, forces = setup(n)
    h = kp[KP_DT]
    warm = state0.copy()
    step(warm, torques, pert, kp, 0.0, fallen0.copy(), forces)  # warm-up (and numba compile)
    t0 = time.perf_counter()
    step(warm, torques, pert, kp, h, fallen0.copy(), forces)
    single = max(time.perf_counter() - t0, 1e-7)
    steps = int(min(1000, max(3, budget_s / 5 / single)))
    best, fell, spent = float("inf"), False, 0.0
    while spent < budget_s:
        state, fallen = state0.copy(), fallen0.copy()
        t0 = time.perf_counter()
        for k in range(steps):
            step(state, torques, pert, kp, k * h, fallen, forces)
        elapsed = time.perf_counter() - t0
        spent += elapsed
        best = min(best, elapsed / steps)
        fell = fell or bool(fallen.any())
    return best / n * 1e6, fell


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing budget")
    args = parser.parse_args()
    budget = 0.15 if args.quick else 0.6
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"cpu_count={os.cpu_count()}, python {platform.python_version()}, numpy {np.__version__}")
    import numba

    print(f"numba {numba.__version__}, single-threaded kernel (no prange)")
    backends = {
        "numpy": dynamics.step_numpy,
        "numba": posture_step_inplace,
        "python": python_step,
    }
    print(f"pure-Python loop vs numpy after 200 steps of 50 robots: max state difference "
          f"{check_python_step_agrees():.1e}")
    rows = []
    python_us = None
    for n in (1, 100, 1000, 10_000):
        row = {name: float("inf") for name in backends}
        row["n"] = n
        for _ in range(3):  # rounds interleave the backends: load from other processes hits all alike
            for name, step in backends.items():
                if name == "python" and n > 100:
                    continue  # per-robot loop: its cost per robot-step does not depend on n
                us, fell = time_per_robot_step_us(step, n, budget / 3 if name != "python" else budget / 6)
                if fell:
                    raise SystemExit(f"a robot fell in the {name} benchmark at n={n}: timing not comparable")
                row[name] = min(row[name], us)
        if n <= 100:
            python_us = row["python"] if python_us is None else min(python_us, row["python"])
        else:
            row["python"] = python_us
        rows.append(row)
    print()
    print("| N | numpy batched us/robot-step | numba us/robot-step | pure-Python loop us/robot-step "
          "| numba / python speed-up | numpy / python speed-up |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        py = row["python"]
        print(f"| {row['n']} | {row['numpy']:.3f} | {row['numba']:.4f} | {py:.1f}"
              f"{'' if row['n'] <= 100 else ' (n=100 figure)'} | {py / row['numba']:.0f}x "
              f"| {py / row['numpy']:.1f}x |")
    print()
    print("PosturePlant.step (input checks + the step), us per call:")
    for n in (1, 1000):
        for backend in ("numpy", "numba"):
            params = PostureParams(perturbation_amplitude_max_nm=0.02)
            plant = PosturePlant(params, n=n, seed=1, backend=backend)
            torques = dynamics.static_torques_nm(plant.leg_angles_rad, params)
            plant.step(torques)
            best = float("inf")
            for _ in range(5):
                plant.reset(seed=1)
                t0 = time.perf_counter()
                for _ in range(200):
                    plant.step(torques)
                best = min(best, (time.perf_counter() - t0) / 200)
            print(f"  n={n:5d} {backend:5s}: {best * 1e6:8.2f} us per call, {best / n * 1e6:.4f} us per robot-step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
