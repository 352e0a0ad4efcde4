"""Array math for the reproducible path, evaluated by the C library instead of numpy's SIMD loops.

numpy picks the loop of a ufunc by the CPU it runs on (``numpy/_core/src/umath/*.dispatch.*``):
float64 ``tanh`` has AVX2/FMA3 and AVX-512 loops, ``power`` and ``expm1`` AVX-512 SVML loops,
``exp``/``log`` AVX-512F loops; elsewhere it calls the C library. Those loops are accurate but not
bit-identical to one another, so an evolution run that uses them parts between an AVX-512 host and
an AVX2 host (one ULP in a time constant, a changed fall a few hundred steps later, another GA
lineage). The functions here are numba ufuncs whose every element is one call of the C library's
function, the same ``math.*`` the compiled kernels (``controllers.fused``, the plants) call, so the
numbers depend on the C library only, not on which SIMD unit the CPU has. Elementwise ``+ - * /``,
``sqrt``, ``floor`` and numpy's float64 ``sin``/``cos`` (which numpy hands to the C library on
x86) are the same on every IEEE host already.
"""
from __future__ import annotations

import hashlib
import math

import numba
import numpy as np


@numba.vectorize(["float64(float64)"], cache=True)
def tanh(x):
    return math.tanh(x)


@numba.vectorize(["float64(float64)"], cache=True)
def expm1(x):
    return math.expm1(x)


@numba.vectorize(["float64(float64)"], cache=True)
def log(x):
    return math.log(x)


@numba.vectorize(["float64(float64, float64)"], cache=True)
def power(x, y):
    return math.pow(x, y)


@numba.njit(cache=True)
def _libm_table(x, y):
    out = np.empty((10, x.size))
    for i in range(x.size):
        out[0, i] = math.exp(x[i])
        out[1, i] = math.log(y[i])
        out[2, i] = math.sin(x[i])
        out[3, i] = math.cos(x[i])
        out[4, i] = math.tan(x[i])
        out[5, i] = math.tanh(x[i])
        out[6, i] = math.expm1(x[i])
        out[7, i] = math.log1p(y[i])
        out[8, i] = math.atan2(x[i], y[i])
        out[9, i] = math.pow(y[i], x[i])
    return out


def libm_fingerprint(n: int = 4096) -> str:
    """16 hex digits of SHA-256 over the C library's exp, log, sin, cos, tan, tanh, expm1, log1p,
    atan2 and pow at ``n`` fixed points, called as the compiled kernels call them. Two hosts with
    the same fingerprint compute the reproducible path to the same bits; the C library itself
    picks its code by CPU (glibc: FMA code on x86-64 CPUs with AVX2 and FMA, SSE2 code on older
    ones, which differ in the last bit now and then)."""
    rng = np.random.default_rng(20261216)         # uniform doubles: integer arithmetic only
    x = rng.random(n) * 40.0 - 20.0
    y = rng.random(n) * 100.0 + 1e-3
    return hashlib.sha256(_libm_table(x, y).astype("<f8").tobytes()).hexdigest()[:16]
