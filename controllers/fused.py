"""Fused numba episodes: controller step + the plant's njit step in one compiled loop.

The same computation as ``controllers.evaluate.run_episodes_numpy`` (controller equations of
``controllers.networks``, plant ``sim.posture.kernel.posture_step_inplace``, fitness integrand of
``controllers.fitness``), written as loops so numba compiles it whole. Robots that fall are
compacted out of the working arrays at the end of the step in which they fall. The kernels
hard-code the neuron roles of ``controllers.networks`` (inputs 0-3, outputs 4-5). The sensor path
(delay line, noise, quantization: ``controllers.sensor``) runs in the same loop. A CTRNN that
reads the ankle angles (``sensors="forces+ankle"``) gets them from the plant state (leg minus
foot angles) as weighted inputs to every neuron, through the same delay line (``hist`` (n, D, 6)
then).
"""
from __future__ import annotations

import math

import numba
import numpy as np

from controllers import libm
from controllers.fitness import EpisodeConfig, initial_state
from controllers.networks import initial_outputs
from controllers.genome import CtrnnArch, FfnnArch
from controllers.sensor import measure, measure_angle, measure_angles_numpy, measure_numpy, noise_keys
from sim.numba_cache import flush_if_sources_changed
import controllers.sensor as _sensor
import sim.posture.kernel as _plant_kernel
import sim.posture.params as _plant_params
from sim.posture import PostureParams, dynamics
from sim.posture.kernel import posture_step_inplace
from sim.posture.params import KP_DT


@numba.njit(cache=True, inline="always")
def _tanh(z):
    """tanh from one exp: (1 - e^-2|z|) / (1 + e^-2|z|) with the sign of z. Absolute error within
    ~3e-16 of numpy's tanh (measured over N(0, 2) samples), about 2.5x cheaper than math.tanh."""
    t = math.exp(-2.0 * abs(z))
    r = (1.0 - t) / (1.0 + t)
    return r if z >= 0.0 else -r


@numba.njit(cache=True, inline="always")
def _score_and_compact(m, s, dt, ids, state, pert, forces, fallen, x, hist, keys, target_a,
                       target_b, d_ref, score, fall_time):
    """Add the fitness integrand for the robots still up, record falls, move survivors to the
    front of every working array; returns the new number of robots in the batch."""
    kept = 0
    for r in range(m):
        if fallen[r]:
            fall_time[ids[r]] = (s + 1) * dt
            continue
        da = state[r, 3] - target_a
        db = state[r, 4] - target_b
        score[ids[r]] += dt * d_ref / (d_ref + math.sqrt(da * da + db * db))
        if kept != r:
            ids[kept] = ids[r]
            for j in range(state.shape[1]):
                state[kept, j] = state[r, j]
            for j in range(pert.shape[1]):
                pert[kept, j] = pert[r, j]
            for j in range(4):
                forces[kept, j] = forces[r, j]
            for j in range(x.shape[1]):
                x[kept, j] = x[r, j]
            for d in range(hist.shape[1]):
                for j in range(hist.shape[2]):
                    hist[kept, d, j] = hist[r, d, j]
            keys[kept] = keys[r]
        kept += 1
    for r in range(kept):
        fallen[r] = False
    return kept


@numba.njit(cache=True, inline="always")
def _read_inputs(r, s, forces, hist, keys, noise_n, quantum_n, force_off, force_ref, u):
    """Network inputs ``u`` (4,) of robot r at step s through the sensor path (controllers.sensor):
    measured now, then (with a delay line ``hist`` (n, D, 4)) the reading of D steps ago."""
    delay = hist.shape[1]
    slot = s % delay if delay > 0 else 0
    for j in range(4):
        f = measure(forces[r, j], keys[r], s, j, noise_n, quantum_n)
        if delay > 0:
            old = hist[r, slot, j]
            hist[r, slot, j] = f
            f = old
        u[j] = (f - force_off[j]) / force_ref


@numba.njit(cache=True, inline="always")
def _read_ankle(r, s, state, hist, keys, noise_rad, quantum_rad, ankle_off, ankle_ref, u):
    """Ankle inputs ``u[4], u[5]`` of robot r at step s: the ankle angles (leg minus foot, about x
    then y) through the sensor path, delay line columns 4-5 of ``hist`` (n, D, 6)."""
    delay = hist.shape[1]
    slot = s % delay if delay > 0 else 0
    for j in range(2):
        q = measure_angle(state[r, 3 + j] - state[r, 1 + j], keys[r], s, j, noise_rad, quantum_rad)
        if delay > 0:
            old = hist[r, slot, 4 + j]
            hist[r, slot, 4 + j] = q
            q = old
        u[4 + j] = (q - ankle_off[j]) / ankle_ref


@numba.njit(cache=True)
def ctrnn_episodes(wt, bias, alpha, gains, torque_scale, force_ref, force_off, x_init, robots_per_net, pert,
                   state, forces, kp, steps, target_a, target_b, d_ref, score, fall_time, hist, keys,
                   noise_n, quantum_n, ankle, vw, ankle_off, ankle_ref, angle_noise_rad, angle_quantum_rad):
    """CTRNN (eq. 7-8, exponential Euler with per-neuron step fractions ``alpha``) episodes.

    ``wt`` (m, N, N) masked weights transposed, ``wt[q, j, i]`` = w_ij (so the inner loop runs
    over the receiving neurons i with unit stride: independent sums, vectorisable, each summed in
    the same order j = 0..N-1 as a plain dot product), ``bias`` (m, N),
    ``alpha`` (m, N) = 1 - exp(-dt/tau) (0 for
    inactive neurons), ``gains`` (m,); robot r is driven by network r // robots_per_net.
    ``pert``, ``state``, ``forces`` are working copies (modified). ``ankle``: the net also reads
    the ankle angles (scaled by ``ankle_off`` (2,), ``ankle_ref``) into every neuron i with the
    weights ``vw[q, i, :]`` (m, N, 2); ``hist`` then has 6 columns. Returns robot-steps simulated.
    """
    n = state.shape[0]
    nn = wt.shape[1]
    dt = kp[KP_DT]
    ids = np.arange(n)
    x = np.empty((n, nn))
    acc = np.empty(nn)
    for r in range(n):
        for i in range(nn):
            x[r, i] = x_init[r // robots_per_net, i]
    xn = np.empty(nn)
    u = np.empty(6)
    torques = np.zeros((n, 2))
    fallen = np.zeros(n, dtype=np.bool_)
    m = n
    robot_steps = 0
    for s in range(steps):
        for r in range(m):
            q = ids[r] // robots_per_net
            _read_inputs(r, s, forces, hist, keys, noise_n, quantum_n, force_off, force_ref, u)
            if ankle:
                _read_ankle(r, s, state, hist, keys, angle_noise_rad, angle_quantum_rad, ankle_off,
                            ankle_ref, u)
            for i in range(nn):
                acc[i] = 0.0
            for j in range(nn):
                xj = x[r, j]
                for i in range(nn):
                    acc[i] += xj * wt[q, j, i]
            for i in range(nn):
                z = acc[i] + bias[q, i]
                if i < 4:
                    z += u[i]
                if ankle:
                    z += u[4] * vw[q, i, 0] + u[5] * vw[q, i, 1]
                xn[i] = x[r, i] + alpha[q, i] * (_tanh(gains[q] * z) - x[r, i])
            for i in range(nn):
                x[r, i] = xn[i]
            torques[r, 0] = torque_scale * x[r, 4]
            torques[r, 1] = torque_scale * x[r, 5]
        posture_step_inplace(state[:m], torques[:m], pert[:m], kp, s * dt, fallen[:m], forces[:m])
        robot_steps += m
        m = _score_and_compact(m, s, dt, ids, state, pert, forces, fallen, x, hist, keys, target_a,
                               target_b, d_ref, score, fall_time)
        if m == 0:
            break
    return robot_steps


@numba.njit(cache=True)
def ffnn_episodes(w_hidden, b_hidden, w_out, b_out, torque_scale, force_ref, force_off, robots_per_net, pert,
                  state, forces, kp, steps, target_a, target_b, d_ref, score, fall_time, hist, keys,
                  noise_n, quantum_n):
    """Feed-forward net episodes (hidden layer skipped when ``w_hidden`` has 0 rows)."""
    n = state.shape[0]
    nh = w_hidden.shape[1]
    dt = kp[KP_DT]
    ids = np.arange(n)
    no_state = np.zeros((n, 0))
    u = np.empty(4)
    h = np.empty(max(nh, 4))
    torques = np.zeros((n, 2))
    fallen = np.zeros(n, dtype=np.bool_)
    m = n
    robot_steps = 0
    for s in range(steps):
        for r in range(m):
            q = ids[r] // robots_per_net
            _read_inputs(r, s, forces, hist, keys, noise_n, quantum_n, force_off, force_ref, u)
            if nh > 0:
                for i in range(nh):
                    acc = 0.0
                    for j in range(4):
                        acc += u[j] * w_hidden[q, i, j]
                    h[i] = _tanh(acc + b_hidden[q, i])
                fan_in = nh
            else:
                for j in range(4):
                    h[j] = u[j]
                fan_in = 4
            for o in range(2):
                acc = 0.0
                for j in range(fan_in):
                    acc += h[j] * w_out[q, o, j]
                torques[r, o] = torque_scale * _tanh(acc + b_out[q, o])
        posture_step_inplace(state[:m], torques[:m], pert[:m], kp, s * dt, fallen[:m], forces[:m])
        robot_steps += m
        m = _score_and_compact(m, s, dt, ids, state, pert, forces, fallen, no_state, hist, keys,
                               target_a, target_b, d_ref, score, fall_time)
        if m == 0:
            break
    return robot_steps


def run_episodes(arch: FfnnArch | CtrnnArch, genomes: np.ndarray, robots_per_net: int,
                 perturbations: np.ndarray, params: PostureParams,
                 episode: EpisodeConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """Fused episodes of ``genomes`` (p, L), each on ``robots_per_net`` consecutive robots with
    the perturbations (p * robots_per_net, 8). Returns ``(score, fall_time_s, robot_steps)``."""
    n = perturbations.shape[0]
    if n != genomes.shape[0] * robots_per_net:
        raise ValueError(f"perturbations: expected {genomes.shape[0] * robots_per_net} rows, got {n}")
    kp = params.kernel_params
    state = initial_state(n, params)
    forces = np.ascontiguousarray(dynamics.corner_forces(state, kp))
    pert = np.array(perturbations, dtype=float, order="C")
    score = np.zeros(n)
    fall_time = np.full(n, np.inf)
    target_a, target_b = (float(v) for v in params.target_leg_angles_rad)
    d_ref = math.radians(episode.deviation_ref_deg)
    steps = episode.steps(params)
    # sensor path: delay line filled with the (measured) rest forces, noise keys per set
    keys = noise_keys(pert)
    ankle = isinstance(arch, CtrnnArch) and arch.ankle_offset_rad is not None
    rest = forces
    if ankle:
        rest = np.concatenate([forces, state[:, 3:5] - state[:, 1:3]], axis=1)
    hist = np.repeat(rest[:, None, :], episode.input_delay_steps, axis=1).copy()
    if episode.input_delay_steps:
        hist[:, :, :4] = measure_numpy(forces, keys, 0, 0.0, episode.force_quantum_n)[:, None, :]
        if ankle:
            hist[:, :, 4:] = measure_angles_numpy(rest[:, 4:], keys, 0, 0.0, episode.angle_quantum_rad)[:, None, :]
    sensor = (hist, keys, float(episode.force_noise_n), float(episode.force_quantum_n))
    if isinstance(arch, CtrnnArch):
        p = arch.decode(genomes)
        ankle_off = np.zeros(2) if not ankle else np.array(p.ankle_offset_rad, dtype=float)
        vw = np.zeros((1, 1, 2)) if not ankle else np.ascontiguousarray(p.masked_ankle_weights)
        ctl_alpha = -libm.expm1(-params.dt_s / p.taus_s) * p.active
        _check_bound(p.tau_min_s, params.dt_s)
        robot_steps = ctrnn_episodes(
            np.ascontiguousarray(p.masked_weights.transpose(0, 2, 1)), np.ascontiguousarray(p.biases),
            np.ascontiguousarray(ctl_alpha), np.ascontiguousarray(p.gains), p.torque_scale_nm,
            p.force_ref_n, np.ascontiguousarray(p.offsets_n), np.ascontiguousarray(initial_outputs(p)),
            robots_per_net, pert, state, forces, kp, steps, target_a, target_b, d_ref,
            score, fall_time, *sensor, ankle, vw, ankle_off, float(p.ankle_ref_rad),
            float(episode.angle_noise_rad), float(episode.angle_quantum_rad))
    else:
        p = arch.decode(genomes)
        robot_steps = ffnn_episodes(
            np.ascontiguousarray(p.w_hidden), np.ascontiguousarray(p.b_hidden),
            np.ascontiguousarray(p.w_out), np.ascontiguousarray(p.b_out), p.torque_scale_nm,
            p.force_ref_n, np.ascontiguousarray(p.offsets_n), robots_per_net, pert, state, forces, kp,
            steps, target_a, target_b, d_ref, score, fall_time, *sensor)
    return score / episode.episode_s, fall_time, int(robot_steps)


def _check_bound(tau_min_s: float, dt_s: float) -> None:
    from controllers.networks import DT_OVER_TAU_MAX
    if dt_s > DT_OVER_TAU_MAX * tau_min_s * (1.0 + 1e-12):
        raise ValueError(f"dt_s: {dt_s} s exceeds the exponential-Euler bound {DT_OVER_TAU_MAX} * "
                         f"tau_min = {DT_OVER_TAU_MAX * tau_min_s} s")


# numba's cache is keyed on this file only; the plant kernel and the sensor functions compiled in
# come from other files (sim.numba_cache).
_CACHED = (ctrnn_episodes, ffnn_episodes)
_CACHE_SOURCES = (_plant_kernel, _plant_params, _sensor)
_STAMP_NAME = "hil_brain_fused.plant-sha256"
flush_if_sources_changed(_CACHED, _CACHE_SOURCES, _STAMP_NAME)
