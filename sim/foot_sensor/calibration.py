"""Calibration of the transform T (paper eq. 9) from readings to (Fz, Mx, My).

The paper (§3.2): eq. 10 "relies on idealized behavior of the sensor. In order to arrive at a more
reliable result, it is better to calculate a least square approximation of T based on calibration
data". We fit the affine model  M = T s + b  (an offset column, as in iCub's in-situ force/torque
sensor calibration) by linear least squares and refuse data that cannot determine T.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from ._validate import as_finite_array, require_positive
from .cylinder import CylinderSensorParams, analytic_transform_strain, sensor_counts

CSV_COLUMNS = ("Fz_N", "Mx_Nm", "My_Nm", "s1", "s2", "s3")
MIN_SAMPLES = 5  # 4 unknowns per output row (3 gains + offset) plus one to leave a residual
GRAVITY_M_PER_S2 = 9.80665  # standard gravity (CGPM 1901)


@dataclass(frozen=True, eq=False)
class Calibration:
    """Affine map from three readings to the load: ``loads = readings @ matrix.T + offset``."""

    matrix: np.ndarray  # (3, 3): rows Fz_N, Mx_Nm, My_Nm per reading unit
    offset: np.ndarray  # (3,)

    def apply(self, readings) -> np.ndarray:
        r = as_finite_array("readings", readings, last_dim=3)
        return r @ self.matrix.T + self.offset

    def to_dict(self) -> dict:
        return {"T": self.matrix.tolist(), "offset": self.offset.tolist()}


@dataclass(frozen=True, eq=False)
class CalibrationFit:
    """A least-squares calibration with its diagnostics."""

    calibration: Calibration
    residual_rms: np.ndarray  # (3,): Fz_N, Mx_Nm, My_Nm
    max_abs_residual: np.ndarray  # (3,)
    condition_number: float  # of the column-equilibrated design matrix [s1 s2 s3 1]
    loads_condition_number: float  # of the centred, column-equilibrated loads
    rank: int
    n_samples: int

    def to_dict(self) -> dict:
        d = self.calibration.to_dict()
        d.update(
            residual_rms={"Fz_N": self.residual_rms[0], "Mx_Nm": self.residual_rms[1], "My_Nm": self.residual_rms[2]},
            max_abs_residual={
                "Fz_N": self.max_abs_residual[0],
                "Mx_Nm": self.max_abs_residual[1],
                "My_Nm": self.max_abs_residual[2],
            },
            condition_number=self.condition_number,
            loads_condition_number=self.loads_condition_number,
            rank=self.rank,
            n_samples=self.n_samples,
        )
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def _equilibrated_singular_values(matrix: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(matrix, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    return np.linalg.svd(matrix / safe, compute_uv=False)  # a zero column gives a zero singular value


def _rank_and_condition(singular_values: np.ndarray, n_rows: int) -> tuple[int, float]:
    s = singular_values
    if s.size == 0 or s[0] == 0:
        return 0, math.inf
    tol = s[0] * max(n_rows, s.size) * np.finfo(float).eps
    rank = int(np.sum(s > tol))
    cond = math.inf if s[-1] <= tol else float(s[0] / s[-1])
    return rank, cond


def fit_calibration(
    loads,
    readings,
    *,
    max_condition: float = 1e8,
    max_loads_condition: float = 1e4,
) -> CalibrationFit:
    """Least-squares affine T from calibration data.

    ``loads`` (n, 3): applied Fz_N, Mx_Nm, My_Nm; ``readings`` (n, 3): the three channels (counts or
    strains). Raises a one-line ValueError when the data cannot determine T: fewer than 5 samples,
    readings without full rank or badly conditioned, or loads that do not vary Fz, Mx and My
    independently (their centred matrix is rank deficient or its condition number above the limit).
    """
    loads = as_finite_array("loads", loads, last_dim=3)
    readings = as_finite_array("readings", readings, last_dim=3)
    require_positive("max_condition", max_condition)
    require_positive("max_loads_condition", max_loads_condition)
    n = loads.shape[0]
    if readings.shape[0] != n:
        raise ValueError(f"loads and readings must have the same number of rows, got {n} and {readings.shape[0]}")
    if n < MIN_SAMPLES:
        raise ValueError(
            f"too few calibration samples: got {n}, need at least {MIN_SAMPLES} "
            "(3 gains + 1 offset per output, plus one for a residual)"
        )
    centred = loads - loads.mean(axis=0)
    load_rank, load_cond = _rank_and_condition(_equilibrated_singular_values(centred), n)
    if load_rank < 3 or load_cond > max_loads_condition:
        raise ValueError(
            f"degenerate calibration data: the applied loads span rank {load_rank} of 3 "
            f"(condition number {load_cond:.3g}, limit {max_loads_condition:.3g}); vary Fz, Mx and My independently"
        )
    design = np.hstack([readings, np.ones((n, 1))])
    rank, cond = _rank_and_condition(_equilibrated_singular_values(design), n)
    if rank < 4 or cond > max_condition:
        raise ValueError(
            f"degenerate calibration data: readings matrix [s1 s2 s3 1] has rank {rank} of 4 "
            f"(condition number {cond:.3g}, limit {max_condition:.3g})"
        )
    # Solve on the equilibrated columns for accuracy, then undo the scaling.
    norms = np.linalg.norm(design, axis=0)
    coef_scaled, *_ = np.linalg.lstsq(design / norms, loads, rcond=None)
    coef = coef_scaled / norms[:, None]  # (4, 3)
    calibration = Calibration(matrix=coef[:3].T.copy(), offset=coef[3].copy())
    residual = loads - design @ coef
    return CalibrationFit(
        calibration=calibration,
        residual_rms=np.sqrt(np.mean(residual**2, axis=0)),
        max_abs_residual=np.max(np.abs(residual), axis=0),
        condition_number=cond,
        loads_condition_number=load_cond,
        rank=rank,
        n_samples=n,
    )


def analytic_calibration_counts(params: CylinderSensorParams, tare_counts=None) -> Calibration:
    """Eq. 10's T referred to ADC counts through the nominal chain (ignores the sensor's build errors).

    ``tare_counts`` (3,): readings with no load; the offset then zeroes them (taring, as one does
    before a measurement). Without it the offset assumes perfectly balanced bridges.
    """
    t_strain = analytic_transform_strain(params)
    matrix = t_strain / params.chain.counts_per_strain
    zero = np.full(3, params.chain.zero_counts) if tare_counts is None else as_finite_array("tare_counts", tare_counts, last_dim=3)[0]
    return Calibration(matrix=matrix, offset=-matrix @ zero)


def dead_weight_loads(
    masses_kg=(0.0, 10.0, 25.0, 50.0, 75.0, 100.0),
    positions_m=(-0.03, 0.0, 0.03),
) -> np.ndarray:
    """Calibration loads from dead weights set on a plate at grid points (x, y) over the cylinder.

    A mass m at (x, y) gives Fz = m g, Mx = y m g, My = -x m g (force-plate convention). Returns
    (n, 3) without duplicate zero-load rows.
    """
    rows = []
    for m in masses_kg:
        for x in positions_m:
            for y in positions_m:
                w = float(m) * GRAVITY_M_PER_S2
                rows.append((w, y * w, -x * w))
    return np.unique(np.array(rows), axis=0)


def make_calibration_data(
    params: CylinderSensorParams,
    rng: np.random.Generator,
    loads=None,
    samples_averaged: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """Synthetic calibration: each static load read ``samples_averaged`` times, counts averaged.

    Returns (loads (n, 3), mean counts (n, 3) as floats).
    """
    if not isinstance(samples_averaged, (int, np.integer)) or samples_averaged < 1:
        raise ValueError(f"samples_averaged must be a positive integer, got {samples_averaged!r}")
    loads = dead_weight_loads() if loads is None else as_finite_array("loads", loads, last_dim=3)
    repeated = np.repeat(loads, samples_averaged, axis=0)
    counts = sensor_counts(repeated, params, rng).astype(float)
    readings = counts.reshape(loads.shape[0], samples_averaged, 3).mean(axis=1)
    return loads, readings


def write_calibration_csv(path, loads, readings) -> None:
    """Write calibration data with the header ``Fz_N,Mx_Nm,My_Nm,s1,s2,s3``."""
    loads = as_finite_array("loads", loads, last_dim=3)
    readings = as_finite_array("readings", readings, last_dim=3)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for load, reading in zip(loads, readings):
            w.writerow([f"{v + 0.0:.6g}" for v in load] + [f"{v:.6f}" for v in reading])  # + 0.0: no "-0"


def read_calibration_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Read calibration data (header ``Fz_N,Mx_Nm,My_Nm,s1,s2,s3`` in any column order; '#' lines skipped).

    Raises a one-line ValueError naming the file and line for missing columns or bad numbers.
    """
    with open(path, newline="") as f:
        lines = [(i, line) for i, line in enumerate(f, start=1) if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: empty calibration file (expected header {','.join(CSV_COLUMNS)})")
    rows = list(csv.reader([line for _, line in lines]))
    header = [h.strip() for h in rows[0]]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)} (expected header {','.join(CSV_COLUMNS)})")
    index = [header.index(c) for c in CSV_COLUMNS]
    data = []
    for (line_no, _), row in zip(lines[1:], rows[1:]):
        try:
            values = [float(row[k]) for k in index]
        except (IndexError, ValueError):
            raise ValueError(f"{path}: line {line_no}: expected {len(header)} numeric fields, got {row!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{path}: line {line_no}: non-finite value in {row!r}")
        data.append(values)
    if not data:
        raise ValueError(f"{path}: no data rows after the header")
    arr = np.array(data)
    return arr[:, :3], arr[:, 3:]
