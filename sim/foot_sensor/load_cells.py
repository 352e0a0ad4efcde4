"""Four corner load cells for the HIL wiring: plant corner forces (n, 4) N -> integer ADC counts, and
the linear counts -> newtons calibration the MCU firmware applies.

Each corner is a full-bridge strain-gauge load cell (rated output in mV/V at rated capacity, as on
load-cell data sheets), an instrumentation amplifier and an ADC, sharing ``BridgeChainParams`` with
the cylinder sensor. Cheap enough for 1 kHz: a handful of numpy operations per call, or plain
floats for one foot (``LoadCellArray.sample``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._validate import as_finite_array, require_finite, require_positive
from .bridge import BridgeChainParams, counts_from_bridge_v

N_CORNERS = 4


def _default_load_cell_chain() -> BridgeChainParams:
    # Assumed electronics: gain 400, zero at 5 % of the ADC range so small tension/offsets stay
    # visible, 1 uV rms input noise (a load-cell amplifier with a few Hz..kHz bandwidth).
    return BridgeChainParams(amplifier_gain=400.0, zero_output_fraction=0.05, input_noise_v_rms=1e-6)


@dataclass(frozen=True)
class LoadCellParams:
    """Four identical corner load cells (defaults: 200 N capacity, 2 mV/V, 5 V excitation, 12-bit ADC).

    200 N covers the posture model (14.7 N static per corner, paper §3.1 masses) with room for the
    dynamics; 2 mV/V is a common rated output of bending-beam load cells. At the defaults:
    16.4 counts/N, 0.061 N per count, about 237 N before the ADC clips.
    """

    rated_capacity_n: float = 200.0
    rated_output_v_per_v: float = 2e-3
    chain: BridgeChainParams = field(default_factory=_default_load_cell_chain)
    # Per-corner deviations of the built cells from the nominal (used by the plant side only; the
    # nominal calibration ignores them, a fitted one absorbs them).
    sensitivity_ratio: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    zero_offset_v: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        require_positive("rated_capacity_n", self.rated_capacity_n)
        require_positive("rated_output_v_per_v", self.rated_output_v_per_v)
        for name in ("sensitivity_ratio", "zero_offset_v"):
            values = getattr(self, name)
            if len(values) != N_CORNERS:
                raise ValueError(f"{name} must have {N_CORNERS} entries (one per corner), got {len(values)}")
            for v in values:
                require_finite(name, v)
        for v in self.sensitivity_ratio:
            require_positive("sensitivity_ratio", v)

    @property
    def bridge_v_per_newton(self) -> float:
        return self.chain.excitation_v * self.rated_output_v_per_v / self.rated_capacity_n

    @property
    def counts_per_newton(self) -> float:
        return self.bridge_v_per_newton * self.chain.counts_per_bridge_volt

    @property
    def offset_counts(self) -> float:
        return self.chain.zero_counts


def load_cell_counts(corner_forces_n, params: LoadCellParams, rng: np.random.Generator | None = None) -> np.ndarray:
    """Integer ADC counts (n, 4) int64 for corner forces (n, 4) in newtons (noise from ``rng``)."""
    f = as_finite_array("corner_forces_n", corner_forces_n, last_dim=N_CORNERS)
    v = f * (params.bridge_v_per_newton * np.asarray(params.sensitivity_ratio))
    return counts_from_bridge_v(v, params.chain, rng, offset_v=np.asarray(params.zero_offset_v))


class LoadCellArray:
    """The four corner channels with their own noise stream: ``counts(forces)`` once per ADC sample."""

    def __init__(self, params: LoadCellParams = LoadCellParams(), rng: np.random.Generator | None = None) -> None:
        if not isinstance(params, LoadCellParams):
            raise ValueError(f"params must be a LoadCellParams, got {type(params).__name__}")
        self.params = params
        self._rng = rng
        # Per-call constants (the hot path runs at 1 kHz).
        chain = params.chain
        self._v_per_n = params.bridge_v_per_newton * np.asarray(params.sensitivity_ratio)
        self._offset_v = np.asarray(params.zero_offset_v, dtype=float)
        self._zero = chain.zero_counts
        self._gain = chain.counts_per_bridge_volt
        self._noise = chain.input_noise_v_rms
        self._full = chain.adc_full_scale_counts
        self._v_per_n_list = np.broadcast_to(self._v_per_n, (N_CORNERS,)).tolist()
        self._offset_v_list = np.broadcast_to(self._offset_v, (N_CORNERS,)).tolist()

    def counts(self, corner_forces_n) -> np.ndarray:
        f = np.asarray(corner_forces_n, dtype=float)
        if f.shape[-1] != N_CORNERS or f.ndim not in (1, 2):
            raise ValueError(f"corner_forces_n must have shape (4,) or (n, 4), got {f.shape}")
        if not np.isfinite(f).all():
            raise ValueError("corner_forces_n must be finite (found NaN or inf)")
        v = f * self._v_per_n + self._offset_v
        if self._rng is not None and self._noise > 0:
            v = v + self._rng.normal(0.0, self._noise, size=v.shape)
        return np.clip(np.rint(self._zero + v * self._gain), 0, self._full).astype(np.int64)

    def sample(self, corner_forces_n) -> list[int]:
        """``counts`` of one foot's four forces as a list, for the 1 kHz hot path: the same numbers
        and noise draws, in plain floats (four channels cost less than numpy's per-call overhead)."""
        a = np.asarray(corner_forces_n, dtype=float)
        f = a.tolist()
        if a.shape != (N_CORNERS,) or not all(map(math.isfinite, f)):
            raise ValueError(f"corner_forces_n must be {N_CORNERS} finite forces, got {corner_forces_n!r}")
        v = [x * k + o for x, k, o in zip(f, self._v_per_n_list, self._offset_v_list)]
        if self._rng is not None and self._noise > 0:
            v = [x + e for x, e in zip(v, self._rng.normal(0.0, self._noise, size=N_CORNERS).tolist())]
        zero, gain, full = self._zero, self._gain, self._full
        return [round(min(max(zero + x * gain, 0.0), full)) for x in v]   # half to even, as np.rint


@dataclass(frozen=True)
class LoadCellCalibration:
    """Linear counts -> newtons per corner: F = (counts - offset_counts) / counts_per_newton."""

    counts_per_newton: tuple[float, float, float, float]
    offset_counts: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        for name in ("counts_per_newton", "offset_counts"):
            values = getattr(self, name)
            if len(values) != N_CORNERS:
                raise ValueError(f"{name} must have {N_CORNERS} entries, got {len(values)}")
            for v in values:
                require_finite(name, v)
        for v in self.counts_per_newton:
            if v == 0:
                raise ValueError("counts_per_newton must be non-zero")

    def newtons(self, counts) -> np.ndarray:
        c = np.asarray(counts, dtype=float)
        return (c - np.asarray(self.offset_counts)) / np.asarray(self.counts_per_newton)


def nominal_load_cell_calibration(params: LoadCellParams = LoadCellParams()) -> LoadCellCalibration:
    """The data-sheet calibration (rated output, gain, ADC reference), as firmware would ship it."""
    return LoadCellCalibration(
        counts_per_newton=(params.counts_per_newton,) * N_CORNERS, offset_counts=(params.offset_counts,) * N_CORNERS
    )


def fit_load_cell_calibration(corner_forces_n, counts) -> LoadCellCalibration:
    """Per-corner least-squares line counts = offset + k * F from known loads (n, 4) and readings (n, 4)."""
    f = as_finite_array("corner_forces_n", corner_forces_n, last_dim=N_CORNERS)
    c = as_finite_array("counts", counts, last_dim=N_CORNERS)
    if f.shape[0] != c.shape[0]:
        raise ValueError(f"corner_forces_n and counts must have the same rows, got {f.shape[0]} and {c.shape[0]}")
    k, off = [], []
    for j in range(N_CORNERS):
        if np.ptp(f[:, j]) == 0:
            raise ValueError(f"degenerate load-cell calibration: corner {j} saw only one load value; need two or more")
        slope, intercept = np.polyfit(f[:, j], c[:, j], 1)
        k.append(float(slope))
        off.append(float(intercept))
    return LoadCellCalibration(counts_per_newton=tuple(k), offset_counts=tuple(off))
