"""Response metrics on sampled traces (numpy only; times in seconds, angles in degrees).

Step metrics follow the usual step-response conventions (as MATLAB's ``stepinfo``), measured
against the response's own final value y_f (mean over the last ``final_window_s`` of the record):

- rise time: first crossing of y0 + 10 % (y_f - y0) to first crossing of y0 + 90 % (y_f - y0),
  crossing instants interpolated linearly between samples;
- overshoot: max excursion beyond y_f in the step's direction, in % of |y_f - y0| (0 if none);
- settling time: from the step to the instant after which y stays within ``band`` (2 %) of
  |y_f - y0| around y_f (band-edge crossing interpolated); None if the last sample is outside.
  With ``smooth_s`` > 0 this test runs on y smoothed by a centred moving average of that width:
  a 2 % band of a 5 deg step is 0.1 deg, two LSBs of the JointState position (0.05 deg), so one
  sample of pot noise would otherwise restart the clock;
- steady-state error: setpoint - y_f (deg, signed).

The frequency response comes from least-squares sine fits at the known excitation frequency:
y(t) ~ a cos(wt) + b sin(wt) + c + d t (the d t term absorbs slow drift of the operating point).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class StepMetrics:
    rise_time_s: float | None
    overshoot_percent: float | None
    settling_time_s: float | None
    steady_state_error_deg: float
    initial_deg: float
    final_deg: float
    setpoint_deg: float
    peak_deg: float
    peak_time_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def _first_crossing(t: np.ndarray, z: np.ndarray, level: float) -> float | None:
    """Interpolated time of the first sample pair where z reaches ``level`` from below."""
    above = np.nonzero(z >= level)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    z0, z1 = z[i - 1], z[i]
    return float(t[i - 1] + (t[i] - t[i - 1]) * (level - z0) / (z1 - z0))


def moving_average(t_s: np.ndarray, y: np.ndarray, width_s: float) -> np.ndarray:
    """Centred moving average over a time window (samples within +/- width/2; ends use what exists)."""
    if width_s <= 0:
        return y.copy()
    c = np.concatenate(([0.0], np.cumsum(y)))
    lo = np.searchsorted(t_s, t_s - width_s / 2, side="left")
    hi = np.searchsorted(t_s, t_s + width_s / 2, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def step_metrics(t_s, y_deg, *, initial_deg: float, setpoint_deg: float, band: float = 0.02,
                 final_window_s: float | None = None, smooth_s: float = 0.0) -> StepMetrics:
    """Metrics of a step response. ``t_s`` are sample times relative to the step (the step at
    t = 0; samples at t < 0 are ignored), ``y_deg`` the response, ``initial_deg`` the value
    before the step. ``final_window_s`` defaults to the last 10 % of the record after the step."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y_deg, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError("step_metrics: t_s and y_deg must be 1-D and of equal length")
    keep = t >= 0.0
    t, y = t[keep], y[keep]
    if t.size < 2:
        raise ValueError("step_metrics: need at least two samples after the step")
    if np.any(np.diff(t) <= 0):
        raise ValueError("step_metrics: sample times must increase")
    window = final_window_s if final_window_s is not None else 0.1 * (t[-1] - t[0])
    tail = t >= t[-1] - window
    final = float(np.mean(y[tail]))
    span = final - initial_deg
    direction = 1.0 if (setpoint_deg - initial_deg) >= 0 else -1.0
    peak_index = int(np.argmax(direction * y))
    peak, peak_time = float(y[peak_index]), float(t[peak_index])
    sse = float(setpoint_deg - final)
    if span * direction <= 0 or abs(span) < 1e-12:
        # The joint did not move the commanded way: no rise, overshoot or settling to speak of.
        return StepMetrics(None, None, None, sse, float(initial_deg), final, float(setpoint_deg), peak, peak_time)
    z = (y - initial_deg) / span              # 0 before, 1 at the final value
    t10, t90 = _first_crossing(t, z, 0.1), _first_crossing(t, z, 0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    overshoot = max(0.0, float(np.max(z)) - 1.0) * 100.0
    if smooth_s > 0:
        z = (moving_average(t, y, smooth_s) - initial_deg) / span
    outside = np.nonzero(np.abs(z - 1.0) > band)[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == z.size - 1:
        settling = None
    else:
        i = int(outside[-1])
        e0, e1 = abs(z[i] - 1.0), abs(z[i + 1] - 1.0)
        frac = (e0 - band) / (e0 - e1) if e0 != e1 else 1.0
        settling = float(t[i] + (t[i + 1] - t[i]) * frac)
    return StepMetrics(rise, overshoot, settling, sse, float(initial_deg), final, float(setpoint_deg),
                       peak, peak_time)


@dataclass(frozen=True)
class SineFit:
    amplitude: float
    phase_deg: float        # y ~ amplitude * cos(w t + phase) + offset
    offset: float
    residual_rms: float


def fit_sine(t_s, y, frequency_hz: float, drift: bool = True) -> SineFit:
    """Least-squares fit of a sine of known frequency (plus offset and, optionally, drift)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.size < 4:
        raise ValueError("fit_sine: need at least four samples of equal-length t and y")
    w = 2.0 * math.pi * frequency_hz
    cols = [np.cos(w * t), np.sin(w * t), np.ones_like(t)]
    if drift:
        cols.append(t - t.mean())
    a_matrix = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(a_matrix, y, rcond=None)
    a, b, c = coef[0], coef[1], coef[2]
    resid = y - a_matrix @ coef
    # a cos + b sin = A cos(wt + phi) with A = hypot(a, b), phi = atan2(-b, a)
    return SineFit(float(math.hypot(a, b)), math.degrees(math.atan2(-b, a)), float(c),
                   float(np.sqrt(np.mean(resid ** 2))))


def wrap_deg(x: float) -> float:
    """Angle wrapped to (-180, 180]."""
    w = math.fmod(x + 180.0, 360.0)
    if w <= 0:
        w += 360.0
    return w - 180.0


def response_point(t_ref_s, ref, t_out_s, out, frequency_hz: float) -> dict:
    """Gain (dB, linear) and phase (deg, wrapped) of ``out`` against ``ref`` at one frequency."""
    r = fit_sine(t_ref_s, ref, frequency_hz)
    y = fit_sine(t_out_s, out, frequency_hz)
    if r.amplitude <= 0:
        raise ValueError("response_point: the reference has no component at the test frequency")
    gain = y.amplitude / r.amplitude
    return {"frequency_hz": float(frequency_hz), "gain": gain,
            "gain_db": 20.0 * math.log10(gain) if gain > 0 else -math.inf,
            "phase_deg": wrap_deg(y.phase_deg - r.phase_deg),
            "input_amplitude_deg": r.amplitude, "output_amplitude_deg": y.amplitude,
            "fit_residual_deg": y.residual_rms}


def unwrap_phases_deg(phases_deg) -> list[float]:
    """Phase continuity across a sweep (lowest frequency first), as numpy.unwrap in degrees."""
    if len(phases_deg) == 0:
        return []
    return [float(v) for v in np.degrees(np.unwrap(np.radians(np.asarray(phases_deg, dtype=float))))]


def log_frequencies(f_min_hz: float, f_max_hz: float, points: int) -> list[float]:
    if not (f_min_hz > 0 and f_max_hz >= f_min_hz):
        raise ValueError(f"need 0 < --f-min-hz <= --f-max-hz, got {f_min_hz:g} and {f_max_hz:g}")
    if points < 1:
        raise ValueError(f"--points: need at least 1, got {points}")
    if points == 1 or f_min_hz == f_max_hz:
        return [float(f_min_hz)]
    return [float(f) for f in np.geomspace(f_min_hz, f_max_hz, points)]
