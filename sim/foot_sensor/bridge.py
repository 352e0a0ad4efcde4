"""Strain-gauge signal chain: quarter bridge -> instrumentation amplifier -> ADC with noise.

One chain per gauge (the three gauges of the cylinder sensor) or per corner load cell. Pure
functions of a frozen ``BridgeChainParams``; noise comes from an injected ``numpy.random.Generator``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import require_non_negative, require_positive


@dataclass(frozen=True)
class BridgeChainParams:
    """Bridge excitation, amplifier and ADC shared by all channels of one sensor.

    Defaults are assumptions of this project (the paper gives no electronics figures, only that the
    signal is "very noisy", §4): 5 V excitation, foil gauges with gauge factor 2.0 (typical for
    constantan foil gauges), a gain-500 instrumentation amplifier, a 12-bit ADC with a 5 V reference,
    the bridge output centred at mid-scale so that compression and tension both fit.
    """

    excitation_v: float = 5.0
    gauge_factor: float = 2.0
    amplifier_gain: float = 500.0
    adc_bits: int = 12
    adc_reference_v: float = 5.0
    # Amplifier output for zero bridge voltage, as a fraction of the ADC reference (0.5 = mid-scale).
    zero_output_fraction: float = 0.5
    # Input-referred noise of bridge + amplifier (white, per sample). Assumed: 5 uV rms is ~2 ADC
    # counts at the defaults, i.e. ~2 ue per gauge -- enough to make the axial (force) channel noisy.
    input_noise_v_rms: float = 5e-6

    def __post_init__(self) -> None:
        require_positive("excitation_v", self.excitation_v)
        require_positive("gauge_factor", self.gauge_factor)
        require_positive("amplifier_gain", self.amplifier_gain)
        if not isinstance(self.adc_bits, (int, np.integer)) or not 1 <= self.adc_bits <= 32:
            raise ValueError(f"adc_bits must be an integer in 1..32, got {self.adc_bits!r}")
        require_positive("adc_reference_v", self.adc_reference_v)
        require_non_negative("zero_output_fraction", self.zero_output_fraction)
        if self.zero_output_fraction > 1:
            raise ValueError(f"zero_output_fraction must be in [0, 1], got {self.zero_output_fraction!r}")
        require_non_negative("input_noise_v_rms", self.input_noise_v_rms)

    @property
    def adc_full_scale_counts(self) -> int:
        return (1 << int(self.adc_bits)) - 1

    @property
    def counts_per_volt_at_adc(self) -> float:
        return float(1 << int(self.adc_bits)) / self.adc_reference_v

    @property
    def counts_per_bridge_volt(self) -> float:
        return self.amplifier_gain * self.counts_per_volt_at_adc

    @property
    def zero_counts(self) -> float:
        """ADC reading (before rounding) for a balanced bridge."""
        return self.zero_output_fraction * self.adc_reference_v * self.counts_per_volt_at_adc

    @property
    def bridge_v_per_strain(self) -> float:
        # Quarter bridge, linearised: V = Vex * GF * eps / 4 (e.g. Hoffmann, "An Introduction to
        # Stress Analysis and Transducer Design using Strain Gauges", HBM).
        return self.excitation_v * self.gauge_factor / 4.0

    @property
    def counts_per_strain(self) -> float:
        return self.bridge_v_per_strain * self.counts_per_bridge_volt

    @property
    def noise_counts_rms(self) -> float:
        return self.input_noise_v_rms * self.counts_per_bridge_volt


def quarter_bridge_v(strain: np.ndarray, params: BridgeChainParams, gauge_factor=None) -> np.ndarray:
    """Bridge output voltage for a strain (unitless), V = Vex * GF * eps / 4.

    ``gauge_factor`` overrides ``params.gauge_factor`` per channel (broadcast on the last axis) to
    model gauge-to-gauge spread.
    """
    gf = params.gauge_factor if gauge_factor is None else np.asarray(gauge_factor, dtype=float)
    return params.excitation_v * gf * np.asarray(strain, dtype=float) / 4.0


def counts_from_bridge_v(
    bridge_v: np.ndarray,
    params: BridgeChainParams,
    rng: np.random.Generator | None = None,
    offset_v=0.0,
) -> np.ndarray:
    """Integer ADC counts (int64) for bridge voltages: add input noise and offset, amplify, quantise, clip.

    ``rng=None`` gives the noiseless chain (still quantised). ``offset_v`` is a bridge imbalance
    (resistor tolerance), broadcast on the last axis.
    """
    v_in = np.asarray(bridge_v, dtype=float) + offset_v
    if rng is not None and params.input_noise_v_rms > 0:
        v_in = v_in + rng.normal(0.0, params.input_noise_v_rms, size=v_in.shape)
    raw = params.zero_counts + v_in * params.counts_per_bridge_volt
    return np.clip(np.rint(raw), 0, params.adc_full_scale_counts).astype(np.int64)


def bridge_v_from_counts(counts: np.ndarray, params: BridgeChainParams) -> np.ndarray:
    """The nominal inverse of ``counts_from_bridge_v`` (no offset, no noise): counts -> bridge volts."""
    return (np.asarray(counts, dtype=float) - params.zero_counts) / params.counts_per_bridge_volt
