"""Foot-sensor costs, side by side in one run: the 1 kHz corner load-cell path and the Fig. 6 pipeline.

Run: python benchmarks/foot_sensor_bench.py
"""
from __future__ import annotations

import os
import platform
import timeit

import numpy as np

from sim.foot_sensor import (
    CylinderSensorParams,
    LoadCellArray,
    LoadCellParams,
    LowPassParams,
    fit_calibration,
    load_cell_counts,
    lowpass,
    make_calibration_data,
    nominal_load_cell_calibration,
    sensor_counts,
    simulate_step,
    zmp_support_check,
)


def per_call_us(fn, number: int) -> float:
    best = min(timeit.repeat(fn, number=number, repeat=5))
    return best / number * 1e6


def main() -> None:
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}, numpy {np.__version__}, cpu_count {os.cpu_count()}")
    rng = np.random.default_rng(0)
    forces = np.array([14.7, 14.7, 14.7, 14.7])
    params = LoadCellParams()
    array = LoadCellArray(params, rng)
    cal = nominal_load_cell_calibration(params)
    counts = array.counts(forces)

    t_class = per_call_us(lambda: array.counts(forces), 20000)
    t_pure = per_call_us(lambda: load_cell_counts(forces, params, rng), 20000)
    t_back = per_call_us(lambda: cal.newtons(counts), 20000)
    print("\n1 kHz corner load-cell path (one sample of 4 corners):")
    print(f"  LoadCellArray.counts           {t_class:8.2f} us/call")
    print(f"  load_cell_counts (pure fn)     {t_pure:8.2f} us/call   ratio pure/class {t_pure / t_class:5.2f}")
    print(f"  LoadCellCalibration.newtons    {t_back:8.2f} us/call")
    print(f"  budget used at 1 kHz: {(t_class + t_back) / 1000 * 100:.2f} % of one core")

    batch = np.full((1000, 4), 14.7)
    t_batch = per_call_us(lambda: array.counts(batch), 2000) / 1000
    print(f"  batched (1000 x 4) per row     {t_batch:8.3f} us/row   ratio single/batched-row {t_class / t_batch:6.1f}")

    t_zmp1 = per_call_us(lambda: zmp_support_check(forces), 5000)
    t_zmp = per_call_us(lambda: zmp_support_check(batch), 200) / 1000
    print(f"  zmp_support_check single       {t_zmp1:8.2f} us/call; batched {t_zmp:.3f} us/row")

    sensor = CylinderSensorParams.as_built()
    loads = np.array([[900.0, 1.0, 15.0]])
    t_gauge = per_call_us(lambda: sensor_counts(loads, sensor, rng), 20000)
    print("\nCylinder sensor and Fig. 6 pipeline:")
    print(f"  sensor_counts, one sample      {t_gauge:8.2f} us/call")
    cal_loads, cal_readings = make_calibration_data(sensor, rng)
    t_fit = per_call_us(lambda: fit_calibration(cal_loads, cal_readings), 500)
    print(f"  fit_calibration (46 samples)   {t_fit:8.1f} us")
    x = rng.normal(size=(1501, 3))
    t_lp = per_call_us(lambda: lowpass(x, LowPassParams()), 500)
    print(f"  lowpass 1501 x 3               {t_lp:8.1f} us")
    t_step = per_call_us(lambda: simulate_step(seed=0), 20) / 1000
    print(f"  simulate_step (1.5 s at 1 kHz) {t_step:8.2f} ms   ({1.5e3 / t_step:.0f}x real time)")


if __name__ == "__main__":
    main()
