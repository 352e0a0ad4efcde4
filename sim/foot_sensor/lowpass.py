"""Low-pass filtering of the noisy strain-gauge signals (paper §4: "high demands on signal conditioning
such as low pass filtering").

A Butterworth IIR filter in second-order sections (scipy.signal.butter / sosfilt), causal like the
filter an MCU would run; the state starts at the steady state of the first sample so a constant input
passes with no start-up transient.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ._validate import require_positive


@dataclass(frozen=True)
class LowPassParams:
    cutoff_hz: float = 20.0
    sample_rate_hz: float = 1000.0
    order: int = 2

    def __post_init__(self) -> None:
        require_positive("cutoff_hz", self.cutoff_hz)
        require_positive("sample_rate_hz", self.sample_rate_hz)
        if self.cutoff_hz >= self.sample_rate_hz / 2:
            raise ValueError(
                f"cutoff_hz must be below the Nyquist frequency {self.sample_rate_hz / 2:g} Hz, got {self.cutoff_hz!r}"
            )
        if not isinstance(self.order, (int, np.integer)) or not 1 <= self.order <= 8:
            raise ValueError(f"order must be an integer in 1..8, got {self.order!r}")

    @property
    def sos(self) -> np.ndarray:
        return signal.butter(int(self.order), self.cutoff_hz, btype="low", fs=self.sample_rate_hz, output="sos")


def lowpass(x, params: LowPassParams, axis: int = 0, initial=None) -> np.ndarray:
    """Causal Butterworth low-pass of ``x`` along ``axis``.

    The filter starts in the steady state of ``initial`` (broadcast to one slice of ``x`` across
    ``axis``; default: the first sample), so a constant input passes with no start-up transient.
    """
    x = np.asarray(x, dtype=float)
    if x.shape[axis] == 0:
        return x.copy()
    xm = np.moveaxis(x, axis, 0)  # (n, ...)
    x0 = xm[0] if initial is None else np.broadcast_to(np.asarray(initial, dtype=float), xm.shape[1:])
    sos = params.sos
    zi_unit = signal.sosfilt_zi(sos)  # (n_sections, 2): steady state for a unit input
    zi = zi_unit.reshape(zi_unit.shape + (1,) * x0.ndim) * x0  # (n_sections, 2, ...)
    y, _ = signal.sosfilt(sos, xm, axis=0, zi=zi)
    return np.moveaxis(y, 0, axis)


@dataclass(frozen=True, eq=False)
class LowPassState:
    """Filter memory for sample-by-sample use: ``zi`` of shape (n_sections, 2, *channel_shape)."""

    zi: np.ndarray


def lowpass_initial_state(params: LowPassParams, x0) -> LowPassState:
    """The steady state for a constant input ``x0`` (scalar or one sample of all channels)."""
    x0 = np.asarray(x0, dtype=float)
    zi_unit = signal.sosfilt_zi(params.sos)
    return LowPassState(zi=zi_unit.reshape(zi_unit.shape + (1,) * x0.ndim) * x0)


def lowpass_step(params: LowPassParams, state: LowPassState, x) -> tuple[np.ndarray, LowPassState]:
    """One sample through the filter: returns (filtered sample, new state); ``state`` is not modified."""
    x = np.asarray(x, dtype=float)
    y, zf = signal.sosfilt(params.sos, x[None], axis=0, zi=state.zi)
    return y[0], LowPassState(zi=zf)
