"""The paper's hardware validation test (§3.2, Fig. 6): one normal, slow step of a 90 kg man on the
cylinder sensor, read through the sensor model, a least-squares calibrated T and a low-pass filter.

The step (assumptions, docs/foot_sensor.md): a double-hump vertical force -- peaks of about 1.15 body
weight at 25 % and 75 % of a 0.75 s stance and a valley of 0.8 body weight at mid-stance (gait
literature's slow-walk ground reaction force, e.g. Winter, Biomechanics and Motor Control of Human Movement) -- acting at a centre of pressure that
rolls from the heel (30 mm behind the cylinder axis) to the toe (30 mm in front) along x, with a
constant small lateral offset (1 mm). So My = -x Fz is large and changes sign at mid-stance, Mx = y Fz
is near zero, as in Fig. 6. Horizontal (shear) forces are not modelled.

Optional mounting-tension artifact (paper §3.2: "The measured positive force towards the end of the
step is likely to be caused by tensions induced due to the method used for mounting the cylinder"):
the clamping preload shifts with the load and does not come back, modelled as an extra axial force
``artifact_fraction * (running peak of Fz - Fz)`` -- zero while loading, growing while unloading,
a constant positive force after the step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import require_finite, require_non_negative, require_positive
from .calibration import GRAVITY_M_PER_S2, CalibrationFit, analytic_calibration_counts, fit_calibration, make_calibration_data
from .cylinder import CylinderSensorParams, sensor_counts
from .lowpass import LowPassParams, lowpass


@dataclass(frozen=True)
class StepParams:
    body_mass_kg: float = 90.0  # paper §3.2
    stance_duration_s: float = 0.75  # slow walk (Winter, Biomechanics and Motor Control of Human Movement)
    first_peak_bw: float = 1.15
    valley_bw: float = 0.80
    second_peak_bw: float = 1.12
    first_peak_fraction: float = 0.25
    valley_fraction: float = 0.50
    second_peak_fraction: float = 0.75
    heel_x_m: float = -0.030  # CoP at touch-down, relative to the cylinder axis
    toe_x_m: float = 0.030  # CoP at toe-off
    lateral_y_m: float = 0.001
    before_s: float = 0.25  # unloaded time recorded before touch-down
    after_s: float = 0.50  # and after toe-off
    sample_rate_hz: float = 1000.0
    mounting_artifact: bool = False
    artifact_fraction: float = 0.08

    def __post_init__(self) -> None:
        for name in ("body_mass_kg", "stance_duration_s", "first_peak_bw", "valley_bw", "second_peak_bw", "sample_rate_hz"):
            require_positive(name, getattr(self, name))
        for name in ("before_s", "after_s", "artifact_fraction"):
            require_non_negative(name, getattr(self, name))
        for name in ("heel_x_m", "toe_x_m", "lateral_y_m"):
            require_finite(name, getattr(self, name))
        if not 0 < self.first_peak_fraction < self.valley_fraction < self.second_peak_fraction < 1:
            raise ValueError(
                "need 0 < first_peak_fraction < valley_fraction < second_peak_fraction < 1, got "
                f"{self.first_peak_fraction}, {self.valley_fraction}, {self.second_peak_fraction}"
            )

    @property
    def body_weight_n(self) -> float:
        return self.body_mass_kg * GRAVITY_M_PER_S2

    @property
    def n_samples(self) -> int:
        return int(round((self.before_s + self.stance_duration_s + self.after_s) * self.sample_rate_hz)) + 1


def _hermite(s: np.ndarray, knots: np.ndarray, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Piecewise cubic Hermite interpolation (C1) through knots with given slopes."""
    i = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, len(knots) - 2)
    h = knots[i + 1] - knots[i]
    u = (s - knots[i]) / h
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * values[i] + h10 * h * slopes[i] + h01 * values[i + 1] + h11 * h * slopes[i + 1]


def vertical_force_bw(stance_fraction, params: StepParams) -> np.ndarray:
    """Vertical ground reaction in body weights at stance fractions s in [0, 1] (0 outside).

    Cubic Hermite through (0, 0), (peak 1), (valley), (peak 2), (1, 0) with zero slope at the peaks
    and the valley (so they are the extrema) and a rise/fall slope of twice the mean slope, which
    keeps each segment monotone (Fritsch & Carlson, SIAM J. Numer. Anal. 17(2), 1980).
    """
    s = np.asarray(stance_fraction, dtype=float)
    p = params
    knots = np.array([0.0, p.first_peak_fraction, p.valley_fraction, p.second_peak_fraction, 1.0])
    values = np.array([0.0, p.first_peak_bw, p.valley_bw, p.second_peak_bw, 0.0])
    slopes = np.array(
        [2 * p.first_peak_bw / p.first_peak_fraction, 0.0, 0.0, 0.0, -2 * p.second_peak_bw / (1 - p.second_peak_fraction)]
    )
    f = _hermite(np.clip(s, 0.0, 1.0), knots, values, slopes)
    return np.where((s >= 0) & (s <= 1), f, 0.0)


def step_loads(params: StepParams) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (n,) and true loads (n, 3) [Fz_N, Mx_Nm, My_Nm] on the sensor, artifact included."""
    t = np.arange(params.n_samples) / params.sample_rate_hz
    s = (t - params.before_s) / params.stance_duration_s
    fz = vertical_force_bw(s, params) * params.body_weight_n
    x = params.heel_x_m + (params.toe_x_m - params.heel_x_m) * np.clip(s, 0.0, 1.0)  # linear heel-to-toe roll
    mx = params.lateral_y_m * fz
    my = -x * fz
    if params.mounting_artifact:
        fz = fz + params.artifact_fraction * (np.maximum.accumulate(fz) - fz)
    return t, np.stack([fz, mx, my], axis=1)


@dataclass(frozen=True, eq=False)
class StepResult:
    params: StepParams
    t_s: np.ndarray
    true_loads: np.ndarray  # (n, 3) Fz_N, Mx_Nm, My_Nm
    counts: np.ndarray  # (n, 3) int64 gauge channels
    raw_loads: np.ndarray  # calibrated T applied to counts
    filtered_loads: np.ndarray  # after the low-pass
    analytic_filtered_loads: np.ndarray  # eq. 10 T (nominal geometry, tared) applied, same filter
    calibration_fit: CalibrationFit

    def summary(self) -> dict:
        p = self.params
        bw = p.body_weight_n
        t0, t1 = p.before_s, p.before_s + p.stance_duration_s
        stance = (self.t_s >= t0) & (self.t_s <= t1)
        fz = self.filtered_loads[:, 0]
        s = (self.t_s - t0) / p.stance_duration_s
        first = stance & (s <= p.valley_fraction)
        second = stance & (s > p.valley_fraction)
        i1 = np.flatnonzero(first)[np.argmax(fz[first])]
        i2 = np.flatnonzero(second)[np.argmax(fz[second])]
        valley = (s > s[i1]) & (s < s[i2])
        pre = self.t_s < t0 - 0.05
        post = self.t_s > t1 + 0.1
        raw = self.raw_loads
        # Relative noise of each raw channel in the unloaded window, per unit of its peak signal.
        noise_pre = raw[pre].std(axis=0) if pre.sum() > 2 else np.full(3, np.nan)
        peak_true = np.abs(self.true_loads).max(axis=0)
        out = {
            "body_weight_n": bw,
            "peak_fz_bw": float(fz[stance].max() / bw),
            "first_peak_fz_bw": float(fz[i1] / bw),
            "first_peak_stance_fraction": float(s[i1]),
            "second_peak_fz_bw": float(fz[i2] / bw),
            "second_peak_stance_fraction": float(s[i2]),
            "valley_fz_bw": float(fz[valley].min() / bw) if valley.any() else float("nan"),
            "peak_abs_my_nm": float(np.abs(self.filtered_loads[:, 2]).max()),
            "peak_abs_mx_nm": float(np.abs(self.filtered_loads[:, 1]).max()),
            "true_peak_fz_bw": float(self.true_loads[:, 0].max() / bw),
            "true_peak_abs_my_nm": float(peak_true[2]),
            "true_peak_abs_mx_nm": float(peak_true[1]),
            "post_step_mean_fz_n": float(fz[post].mean()) if post.any() else float("nan"),
            "raw_noise_rms": {"Fz_N": float(noise_pre[0]), "Mx_Nm": float(noise_pre[1]), "My_Nm": float(noise_pre[2])},
            "raw_noise_relative_to_peak": {
                "Fz": float(noise_pre[0] / peak_true[0]),
                "My": float(noise_pre[2] / peak_true[2]),
            },
            "analytic_T_peak_fz_bw": float(self.analytic_filtered_loads[stance, 0].max() / bw),
            "analytic_T_peak_abs_my_nm": float(np.abs(self.analytic_filtered_loads[:, 2]).max()),
            "calibration": {
                "residual_rms": self.calibration_fit.to_dict()["residual_rms"],
                "condition_number": self.calibration_fit.condition_number,
                "n_samples": self.calibration_fit.n_samples,
            },
            "mounting_artifact": p.mounting_artifact,
        }
        return out


def simulate_step(
    step: StepParams = StepParams(),
    sensor: CylinderSensorParams | None = None,
    filter_params: LowPassParams | None = None,
    seed: int = 0,
) -> StepResult:
    """Fig. 6: calibrate T on synthetic dead-weight data, record one step, convert and filter.

    ``sensor`` defaults to ``CylinderSensorParams.as_built()`` (gauge placement and gain errors, so
    that calibration matters). Calibration and step noise come from two independent streams spawned
    from ``seed``: same seed, same result.
    """
    sensor = CylinderSensorParams.as_built() if sensor is None else sensor
    filter_params = LowPassParams(sample_rate_hz=step.sample_rate_hz) if filter_params is None else filter_params
    if filter_params.sample_rate_hz != step.sample_rate_hz:
        raise ValueError(
            f"filter_params.sample_rate_hz ({filter_params.sample_rate_hz}) must equal step.sample_rate_hz ({step.sample_rate_hz})"
        )
    rng_cal, rng_step = np.random.default_rng(seed).spawn(2)
    cal_loads, cal_readings = make_calibration_data(sensor, rng_cal)
    fit = fit_calibration(cal_loads, cal_readings)
    t, loads = step_loads(step)
    counts = sensor_counts(loads, sensor, rng_step)
    raw = fit.calibration.apply(counts)
    # Eq. 10 with nominal geometry, tared on the unloaded samples before touch-down (or the first one).
    unloaded = t < step.before_s - 0.05
    tare = counts[unloaded].mean(axis=0) if unloaded.any() else counts[0]
    analytic_raw = analytic_calibration_counts(sensor, tare_counts=tare).apply(counts)
    # Filters start from the mean of the first 50 ms (the sensor is unloaded before touch-down).
    head = slice(0, max(1, int(0.05 * step.sample_rate_hz)))
    return StepResult(
        params=step,
        t_s=t,
        true_loads=loads,
        counts=counts,
        raw_loads=raw,
        filtered_loads=lowpass(raw, filter_params, initial=raw[head].mean(axis=0)),
        analytic_filtered_loads=lowpass(analytic_raw, filter_params, initial=analytic_raw[head].mean(axis=0)),
        calibration_fit=fit,
    )
