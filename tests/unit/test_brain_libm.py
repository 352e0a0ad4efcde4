"""The reproducible path's math is the C library's, never numpy's CPU-dispatched SIMD loops: the
same bits whichever loops numpy picks on this CPU (controllers.libm)."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers import libm

ROOT = Path(__file__).resolve().parents[2]


def test_libm_ufuncs_are_the_c_library_element_for_element():
    x = np.random.default_rng(0).normal(0.0, 4.0, 5000)
    for ufunc, scalar, arg in ((libm.tanh, math.tanh, x), (libm.expm1, math.expm1, x),
                               (libm.log, math.log, np.abs(x) + 1e-6)):
        expected = np.array([scalar(v) for v in arg])
        np.testing.assert_array_equal(ufunc(arg).view(np.int64), expected.view(np.int64))
    base, exponent = np.abs(x) + 0.1, x / 4.0
    expected = np.array([math.pow(b, e) for b, e in zip(base, exponent)])
    np.testing.assert_array_equal(libm.power(base, exponent).view(np.int64), expected.view(np.int64))


def _path_digests() -> dict:
    """Digests of the reproducible path's numpy parts: genome decoding, the numpy CTRNN the driven
    plant's evolution steps, and a short fused evaluation through the sensor path."""
    import hashlib

    from controllers.champion import BUNDLED_ANKLE, BUNDLED_HIL, bundled_champion_path
    from controllers.evaluate import InlineExecutor, evaluate_population
    from controllers.fitness import EpisodeConfig
    from controllers.genome import arch_from_spec
    from sim.posture import PostureParams

    def h(*arrays):
        d = hashlib.sha256()
        for a in arrays:
            d.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
        return d.hexdigest()[:16]

    out = {}
    rng = np.random.default_rng(7)
    for name in (BUNDLED_ANKLE, BUNDLED_HIL):
        doc = json.loads(bundled_champion_path(name).read_text())
        arch = arch_from_spec(doc["arch_spec"])
        genomes = np.clip(np.array(doc["genome"]) + rng.normal(0.0, 0.3, (16, len(doc["genome"]))), -1, 1)
        p = arch.decode(genomes)
        out[f"{name} decode"] = h(p.taus_s, p.gains)
        controller = arch.controller(genomes)
        controller.reset(16)
        steps = [controller.step(np.hstack([rng.normal(14.7, 3.0, (16, 4)), rng.normal(0.0, 0.05, (16, 2))]), 1e-3)
                 for _ in range(200)]
        out[f"{name} ctrnn step"] = h(*steps)
        episode = EpisodeConfig(**dict(doc["episode"], episode_s=1.0, plant="ideal", engine="fused",
                                       input_delay_steps=2, force_noise_n=0.01, force_quantum_n=0.02))
        sets = rng.uniform(-1.0, 1.0, (2, 8)) * [0.5, 6.0, 0.5, 6.0, 0.5, 6.0, 0.5, 6.0]
        r = evaluate_population(InlineExecutor(), arch, genomes[:4], sets, episode, PostureParams())
        out[f"{name} fused"] = h(r.score, r.fall_time_s)
    return out


def test_the_path_gives_the_same_bits_with_numpy_s_simd_loops_switched_off():
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    on = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    if not on:
        pytest.skip("numpy runs its baseline loops on this CPU already: nothing to switch off")
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(on),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    code = f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); " \
           "import test_brain_libm as t; print(json.dumps(t._path_digests()))"
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout.strip().splitlines()[-1]) == _path_digests()

