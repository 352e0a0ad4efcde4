"""Joint potentiometer, ADC and the LMD18200 current-sense path, with seeded noise.

* ADC: an N-bit converter with reference V_ref; the input is clipped to [0, V_ref], an integral
  nonlinearity bow INL(v) = inl_lsb * sin(pi v / V_ref) (zero at both ends, the usual shape of a
  successive-approximation ADC's INL), Gaussian input noise in LSB rms, then floor to a code.
* Potentiometer: ratiometric wiper on the ADC reference, electrical travel (e.g. 340 deg) centred
  on `angle_at_mid_rad`, independent-linearity error as a bow of +/- `linearity_error_fraction`
  of full scale, S-shaped (a typical conductive-plastic pot: +/- 1 %).
* Current sense: SNVS091 pin 8 delivers 377 uA per A of sourcing current into a resistor to
  ground: V = 377e-6 * R_sense * I. Default R_sense = 2.0 kOhm -> 0.754 V/A into a 12-bit ADC with
  a 5.0 V reference: 1 LSB = 1.22 mV = 1.62 mA, full scale 6.63 A (covers the 6 A peak rating).
  A filter capacitor across R_sense (SNVS091 application circuits) makes the sampled value the
  mean over the PWM period, which is what `BridgeStepOutput.sense_current_a` is.

Randomness comes only from the numpy Generator passed in: same seed, same codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["AdcParams", "PotentiometerParams", "CurrentSenseParams",
           "adc_code", "adc_codes"]


@dataclass(frozen=True)
class AdcParams:
    bits: int = 12
    reference_v: float = 5.0
    noise_lsb_rms: float = 0.5
    inl_lsb: float = 1.0  # peak integral nonlinearity (bow)

    def __post_init__(self) -> None:
        if not (isinstance(self.bits, int) and 1 <= self.bits <= 24):
            raise ValueError(f"bits must be an integer in [1, 24], got {self.bits!r}")
        if not (math.isfinite(self.reference_v) and self.reference_v > 0):
            raise ValueError(f"reference_v must be positive, got {self.reference_v!r}")
        if not (self.noise_lsb_rms >= 0 and self.inl_lsb >= 0):
            raise ValueError("noise_lsb_rms and inl_lsb must be >= 0")

    @property
    def full_scale_code(self) -> int:
        return (1 << self.bits) - 1

    @property
    def lsb_v(self) -> float:
        return self.reference_v / (1 << self.bits)


def adc_code(params: AdcParams, volts: float, rng: np.random.Generator) -> int:
    """One conversion of `volts` to an integer code in [0, 2^bits - 1]."""
    v = min(max(volts, 0.0), params.reference_v)
    lsb = params.lsb_v
    x = v / lsb + params.inl_lsb * math.sin(math.pi * v / params.reference_v)
    if params.noise_lsb_rms > 0.0:
        x += params.noise_lsb_rms * rng.standard_normal()
    return int(min(max(math.floor(x), 0), params.full_scale_code))


def adc_codes(params: AdcParams, volts, rng: np.random.Generator) -> np.ndarray:
    """Vectorised `adc_code` (int64 array)."""
    v = np.clip(np.asarray(volts, dtype=float), 0.0, params.reference_v)
    x = v / params.lsb_v + params.inl_lsb * np.sin(np.pi * v / params.reference_v)
    if params.noise_lsb_rms > 0.0:
        x = x + params.noise_lsb_rms * rng.standard_normal(v.shape)
    return np.clip(np.floor(x), 0, params.full_scale_code).astype(np.int64)


@dataclass(frozen=True)
class PotentiometerParams:
    electrical_travel_rad: float = math.radians(340.0)
    angle_at_mid_rad: float = 0.0  # joint angle at the wiper's mid travel
    linearity_error_fraction: float = 0.01  # +/- 1 % independent linearity (bow)
    reference_v: float = 5.0  # ratiometric: across the ADC reference

    def __post_init__(self) -> None:
        if not (0 < self.electrical_travel_rad <= 2 * math.pi):
            raise ValueError(f"electrical_travel_rad must be in (0, 2 pi], got {self.electrical_travel_rad!r}")
        if not (0 <= self.linearity_error_fraction < 0.15):  # < 1/(2 pi): stays monotonic
            raise ValueError("linearity_error_fraction must be in [0, 0.15)")

    def wiper_fraction(self, joint_angle_rad: float) -> float:
        u = 0.5 + (joint_angle_rad - self.angle_at_mid_rad) / self.electrical_travel_rad
        u = min(max(u, 0.0), 1.0)  # the wiper stops at the track ends
        return u + self.linearity_error_fraction * math.sin(2.0 * math.pi * u)  # S-shaped, 0 at ends

    def wiper_voltage_v(self, joint_angle_rad: float) -> float:
        return self.reference_v * self.wiper_fraction(joint_angle_rad)

    def angle_from_fraction_rad(self, fraction: float) -> float:
        """Ideal inverse (what firmware does with a linear calibration)."""
        return self.angle_at_mid_rad + (fraction - 0.5) * self.electrical_travel_rad


@dataclass(frozen=True)
class CurrentSenseParams:
    sense_resistor_ohm: float = 2000.0  # 2.0 kOhm -> 0.754 V/A
    sense_gain_a_per_a: float = 377e-6  # SNVS091 typ
    adc: AdcParams = AdcParams(bits=12, reference_v=5.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sense_resistor_ohm) and self.sense_resistor_ohm > 0):
            raise ValueError(f"sense_resistor_ohm must be positive, got {self.sense_resistor_ohm!r}")

    @property
    def volts_per_amp(self) -> float:
        return self.sense_gain_a_per_a * self.sense_resistor_ohm

    @property
    def amps_per_lsb(self) -> float:
        return self.adc.lsb_v / self.volts_per_amp

    @property
    def full_scale_a(self) -> float:
        return self.adc.reference_v / self.volts_per_amp

    def sense_voltage_v(self, sense_current_a: float) -> float:
        """Voltage across R_sense for a sense-pin current (BridgeStepOutput.sense_current_a)."""
        return sense_current_a * self.sense_resistor_ohm

    def code(self, sense_current_a: float, rng: np.random.Generator) -> int:
        return adc_code(self.adc, self.sense_voltage_v(sense_current_a), rng)
