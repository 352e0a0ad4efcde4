"""The force-sensor path of evolution's "reality gap" option: noise, quantization, input delay.

The HIL bench feeds the controller corner forces that come late (CAN latency, ~1-2 ms) and are
quantized (0.02 N) and noisy. ``EpisodeConfig(input_delay_steps=D, force_noise_n=s,
force_quantum_n=q)`` evaluates every robot through the same path inside the batched loop:

    measured(t) = q * floor((F(t) + s * n(t)) / q + 1/2)   (no rounding when q = 0)
    the controller at step t reads measured(t - D)       (the rest forces before the start)

The noise ``n`` is standard normal, drawn by a counter-based generator (splitmix64 of
``key, step, corner``, Box-Muller): each perturbation set has its key (``noise_keys``: a hash of
its 8 constants), so every individual meets the same noise on the same set (common random
numbers: the GA compares individuals, not luck), and the numbers never depend on chunking, the
executor or the engine. All defaults 0 = the plain model.

Ankle angles (controllers that read them, ``sensors="forces+ankle"``): the same path with
``EpisodeConfig.angle_noise_deg`` / ``angle_quantum_deg`` (the bus carries them in 0.05 degree
steps, DBC LeftLeg_JointState0), through the same delay line; their noise comes from the key
``key ^ ANGLE_KEY_SALT`` so it never coincides with the force noise (``measure_angle``).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from controllers import libm

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_SECOND = np.uint64(0xD1B54A32D192ED03)
_TWO_53 = 2.0 ** -53
ANGLE_KEY_SALT = 0xA5C1E0F7A3B2C1D9  # ankle-angle noise keys: key ^ salt


@numba.njit(cache=True, inline="always")
def splitmix64(x):
    z = x + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, inline="always")
def normal_draw(key, step, corner):
    """One standard normal number for (key uint64, step, corner), Box-Muller on two hashed uniforms."""
    c = key + (np.uint64(step) * np.uint64(4) + np.uint64(corner)) * np.uint64(0x9E3779B97F4A7C15)
    u1 = (splitmix64(c) >> np.uint64(11)) * 1.1102230246251565e-16
    u2 = (splitmix64(c ^ np.uint64(0xD1B54A32D192ED03)) >> np.uint64(11)) * 1.1102230246251565e-16
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


@numba.njit(cache=True, inline="always")
def measure(force, key, step, corner, noise_n, quantum_n):
    """The sensor reading of one corner force (noise, then quantization)."""
    f = force
    if noise_n > 0.0:
        f += noise_n * normal_draw(key, step, corner)
    if quantum_n > 0.0:
        f = quantum_n * math.floor(f / quantum_n + 0.5)
    return f


@numba.njit(cache=True, inline="always")
def measure_angle(angle_rad, key, step, axis, noise_rad, quantum_rad):
    """The potentiometer reading of one ankle angle (axis 0 = about x, 1 = about y)."""
    q = angle_rad
    if noise_rad > 0.0:
        q += noise_rad * normal_draw(key ^ np.uint64(0xA5C1E0F7A3B2C1D9), step, axis)
    if quantum_rad > 0.0:
        q = quantum_rad * math.floor(q / quantum_rad + 0.5)
    return q


def measure_angles_numpy(angles_rad: np.ndarray, keys: np.ndarray, step: int, noise_rad: float,
                         quantum_rad: float) -> np.ndarray:
    """``measure_angle`` for (n, 2) ankle angles (same numbers as the njit path)."""
    salted = keys ^ np.uint64(ANGLE_KEY_SALT)
    q = np.array(angles_rad, dtype=float)
    if noise_rad > 0.0:
        q = q + noise_rad * _normal_numpy(salted, step, 2)
    if quantum_rad > 0.0:
        q = quantum_rad * np.floor(q / quantum_rad + 0.5)
    return q


def _normal_numpy(keys: np.ndarray, step: int, columns: int) -> np.ndarray:
    with np.errstate(over="ignore"):
        corner = np.arange(columns, dtype=np.uint64)
        c = keys[:, None] + (np.uint64(step) * np.uint64(4) + corner)[None, :] * _GOLDEN
        u1 = (_splitmix_np(c) >> np.uint64(11)).astype(float) * _TWO_53
        u2 = (_splitmix_np(c ^ _SECOND) >> np.uint64(11)).astype(float) * _TWO_53
    return np.sqrt(-2.0 * libm.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2)


def noise_keys(perturbations: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n,) uint64 key per perturbation row: splitmix64 folded over the row's 8 float64 bit
    patterns, starting from ``seed`` x the golden-ratio constant (mod 2^64)."""
    rows = np.ascontiguousarray(perturbations, dtype=np.float64)
    bits = rows.view(np.uint64).reshape(rows.shape[0], -1)
    key = np.full(rows.shape[0], (int(seed) * int(_GOLDEN)) & ((1 << 64) - 1), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(bits.shape[1]):
            key = _splitmix_np(key ^ bits[:, j])
    return key


def _splitmix_np(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * _MIX1
        z = (z ^ (z >> np.uint64(27))) * _MIX2
        return z ^ (z >> np.uint64(31))


def measure_numpy(forces: np.ndarray, keys: np.ndarray, step: int, noise_n: float,
                  quantum_n: float) -> np.ndarray:
    """``measure`` for (n, 4) forces with (n,) keys at one step (same numbers as the njit path)."""
    f = np.array(forces, dtype=float)
    if noise_n > 0.0:
        with np.errstate(over="ignore"):
            corner = np.arange(4, dtype=np.uint64)
            c = keys[:, None] + (np.uint64(step) * np.uint64(4) + corner)[None, :] * _GOLDEN
            u1 = (_splitmix_np(c) >> np.uint64(11)).astype(float) * _TWO_53
            u2 = (_splitmix_np(c ^ _SECOND) >> np.uint64(11)).astype(float) * _TWO_53
        f = f + noise_n * (np.sqrt(-2.0 * libm.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2))
    if quantum_n > 0.0:
        f = quantum_n * np.floor(f / quantum_n + 0.5)
    return f
