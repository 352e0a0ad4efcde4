"""Cost of one firmware control period (control_isr + current_isr x divider + poll_tx) for 2 and
15 channels, in position and torque mode, side by side.

    python benchmarks/firmware_tick.py [--ticks N]
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import dbc
from dbc.codec import Codec
from hil.benchlib.protocol import NMT_START, nmt_frame
from mcu_emulator import DifferentialPair, FirmwareConfig, FootSensorConfig, Firmware, Inputs

MODES = {"position": ("Position", 5.0), "torque": ("Torque", 0.5)}


def build(n_channels: int, mode: str, db):
    pairs = tuple(DifferentialPair(2 * j, 2 * j + 1, 0.5) for j in range(min(2, n_channels // 2)))
    cfg = FirmwareConfig(n_channels=n_channels, differential_pairs=pairs, foot=FootSensorConfig())
    fw = Firmware(cfg, db)
    inputs = Inputs(n_channels)
    fw.control_isr(0, inputs)
    fw.on_frame(*nmt_frame(db, NMT_START), 0)
    suffix, value = MODES[mode]
    for msg in db.messages:
        if msg.name.startswith("LeftLeg_Setpoint"):
            names = {s.name.split("_")[0] for s in msg.signals if s.name != "Mode"}
            fw.on_frame(msg.frame_id, msg.encode({"Mode": mode.upper(), **{f"{j}_{suffix}": value for j in names}}), 0)
    return fw, inputs


def run(fw, inputs, ticks: int, db) -> float:
    sync = Codec.of(db)["Sync"]
    sync_id, pack_sync = sync.frame_id, sync.packer(wrap=("Counter",))
    divider = fw.config.current_loop_divider
    period = fw.config.control_period_ns
    sub = fw.config.current_period_ns
    start = time.perf_counter()
    for k in range(1, ticks + 1):
        t = k * period
        wiggle = 2048 + (k & 7)   # a moving joint, so the stuck-pot check stays quiet
        for c in range(len(inputs.pot_counts)):
            inputs.pot_counts[c] = wiggle
            inputs.current_counts[c] = 150
        fw.on_frame(sync_id, pack_sync(k), t)
        fw.control_isr(t, inputs)
        for j in range(divider):
            fw.current_isr(t + j * sub, inputs)
        fw.poll_tx(t)
    return (time.perf_counter() - start) / ticks


def breakdown(fw, inputs, ticks: int) -> dict[str, float]:
    """Per-call cost of each entry point (operational, moving joint), best of 3."""
    period = fw.config.control_period_ns
    t = [fw.config.control_period_ns * 10_000_000]
    sync = Codec.of(dbc.load())["Sync"]
    sync_frame = sync.packer()(0)

    def control():
        t[0] += period
        for c in range(len(inputs.pot_counts)):
            inputs.pot_counts[c] = 2048 + (t[0] // period & 7)
        fw.on_frame(sync.frame_id, sync_frame, t[0])
        fw.control_isr(t[0], inputs)

    def timed(fn):
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(ticks):
                fn()
            best = min(best, (time.perf_counter() - start) / ticks)
        return best

    return {"control_isr (+SYNC rx)": timed(control), "current_isr": timed(lambda: fw.current_isr(t[0], inputs)),
            "poll_tx": timed(lambda: fw.poll_tx(t[0]))}


def numpy_current_loop_cost(n_channels: int, ticks: int) -> float:
    """The design alternative: the torque-mode PI vectorised with numpy over the channels
    (same law as mcu_emulator.pid.pi_step), per call, best of 3."""
    import numpy as np
    target, cur = np.full(n_channels, 1.0), np.zeros(n_channels)
    kp, ki, lim = np.full(n_channels, 8.0), np.full(n_channels, 4000.0), np.full(n_channels, 95.0)
    state = {"integral": np.zeros(n_channels)}

    def step():
        integral = state["integral"]
        e = target - cur
        p = kp * e
        cand = np.clip(integral + ki * e * 1e-4, -lim, lim)
        u = p + cand
        hold = ((u > lim) & (e > 0)) | ((u < -lim) & (e < 0))
        cand = np.where(hold, np.clip(integral, -lim, lim), cand)
        u = np.clip(p + cand, -lim, lim)
        state["integral"] = cand
        return (np.abs(u) * 10.23 + 0.5).astype(np.int64).tolist(), (u >= 0).tolist()

    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(ticks):
            step()
        best = min(best, (time.perf_counter() - start) / ticks)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--ticks", type=int, default=3000)
    args = parser.parse_args()
    db = dbc.load()
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}")
    print(f"{'channels':>8} {'mode':>9} {'us/tick':>9} {'x real time':>12}  (tick = 1 ms: control ISR + "
          f"10 current ISRs + SYNC rx + poll_tx)")
    base = None
    for n in (2, 15):
        for mode in MODES:
            fw, inputs = build(n, mode, db)
            assert fw.state.name == "OPERATIONAL"
            cost = min(run(fw, inputs, args.ticks, db) for _ in range(3))
            assert fw.state.name == "OPERATIONAL", (n, mode, fw.state, fw.faults)
            base = base or cost
            print(f"{n:>8} {mode:>9} {cost * 1e6:>9.1f} {1e-3 / cost:>12.0f}   ratio to 2-ch position: {cost / base:.2f}")
            parts = breakdown(fw, inputs, args.ticks)
            assert fw.state.name == "OPERATIONAL"
            print("         " + ", ".join(f"{k} {v * 1e6:.2f} us" for k, v in parts.items()))
            if mode == "torque":
                vec = numpy_current_loop_cost(n, args.ticks)
                print(f"         numpy-vectorised current PI alone: {vec * 1e6:.2f} us per call "
                      f"(plain-int current_isr / numpy: {parts['current_isr'] / vec:.2f})")


if __name__ == "__main__":
    main()
