"""A hand-made starting point for evolving CTRNNs that read forces + ankle angles (``--init leg-p``).

Beyond the paper. From random genomes the GA finds the pitch (the ankle angle alone can hold it:
the foot's pitch stiffness 4 k l^2 = 90 Nm/rad exceeds the leg's m g L = 39 Nm/rad) but not the
roll (docs/reproduction.md): the foot's roll stiffness 4 k w^2 = 10 Nm/rad is below m g L, so the
controller must feed back the *leg* roll a = q_x + phi, ankle angle plus foot roll, and read the
foot roll from the forces. The corner forces' roll moment gives ``m = phi + (c/k) dphi/dt``
(eq. 3: every corner a spring k and a damper c), so ``phi`` is ``m`` low-passed with exactly
``tau = c / k`` (50 ms); a 35 or 70 ms filter, or a 2 ms lag on the ankle angle alone, leaves a
term ~ dphi/dt of the fast foot roll (pole ~ -600 1/s) in the estimate and the loop falls within
a second (measured with hand-made controllers). That one precise time constant is what the GA
does not find.

``leg_angle_p_genome`` writes that controller as a CTRNN genome of the architecture:
- input neurons 0-3 (the corner forces): tau = c/k, no connections: x_k = LPF(tanh(b u_k));
- output neurons 4, 5 (tau_min = 5 ms): ``tau = tau_0 - Kp (leg angle - target)`` with the leg
  angle = ankle angle (external ankle input, weight into the output neuron) + foot angle (the
  forces' moment, from the input neurons), for roll and pitch, ``tau_0`` = the static torque;
- gain b = 0.2 (the inputs stay in tanh's near-linear range), every other gene 0 (hidden neurons
  unconnected; a variable-size net starts with all neurons present).
Linearised through tanh at the operating point; a few per cent off, which the GA then tunes.
"""
from __future__ import annotations

import math

import numpy as np

from controllers import genome as G
from controllers.networks import DEFAULT_TORQUE_SCALE_NM
from sim.posture import PostureParams

DEFAULT_KP_NM_PER_RAD = 400.0   # leg-angle stiffness, > m g L = 39 Nm/rad (both axes)
DESIGN_GAIN = 0.2               # b of eq. 8


def _log_gene(value: float, low: float, high: float) -> float:
    return 2.0 * math.log(value / low) / math.log(high / low) - 1.0


def leg_angle_p_genome(arch: G.CtrnnArch, params: PostureParams | None = None,
                       kp_nm_per_rad: float = DEFAULT_KP_NM_PER_RAD) -> np.ndarray:
    """The genome (L,) of the hand-made leg-angle P controller (module doc) for ``arch``, a CTRNN
    with rest-load force inputs and ankle inputs."""
    params = PostureParams() if params is None else params
    if not isinstance(arch, G.CtrnnArch) or not arch.reads_ankle or arch.force_offset_n is None:
        raise ValueError("init: leg-p needs a CTRNN with --inputs rest and --sensors forces+ankle")
    n = arch.n_neurons
    b = DESIGN_GAIN
    s_f, s_q = float(arch.force_ref_n), float(arch.ankle_ref_rad)
    k, c = params.spring_stiffness_n_per_m, params.damper_coefficient_n_s_per_m
    hl, hw = params.foot_length_m / 2.0, params.foot_width_m / 2.0
    # foot angles from the corner-force deviations (eq. 3, static): phi = roll . dF, theta = pitch . dF
    roll = -np.array([1.0, 1.0, -1.0, -1.0]) / (4.0 * k * hw)
    pitch = np.array([1.0, -1.0, -1.0, 1.0]) / (4.0 * k * hl)
    u0 = _static_torque_nm(params)
    w = np.zeros((n, n))
    bias = np.zeros(n)
    ankle = np.zeros((n, 2))
    tau = np.full(n, G.TAU_MIN_S)
    tau[:4] = c / k
    for out, axis, coef in ((4, 0, roll), (5, 1, pitch)):
        y0 = u0[axis] / DEFAULT_TORQUE_SCALE_NM
        bias[out] = math.atanh(y0) / b
        slope = DEFAULT_TORQUE_SCALE_NM * b * (1.0 - y0 * y0)       # d tau / d z at the operating point
        ankle[out, axis] = -kp_nm_per_rad * s_q / slope             # v = dq / s_q
        w[out, :4] = -kp_nm_per_rad * coef * s_f / (b * slope)      # x_k = b dF_k / s_f (low-passed)
    genes = np.concatenate([(w / G.WEIGHT_MAX).ravel(), bias / G.WEIGHT_MAX,
                            [_log_gene(t, G.TAU_MIN_S, G.TAU_MAX_S) for t in tau],
                            [_log_gene(b, G.GAIN_MIN, G.GAIN_MAX)], (ankle / G.WEIGHT_MAX).ravel()])
    if np.any(np.abs(genes) > 1.0):
        raise ValueError(f"init: leg-p gains out of the genome's range (kp {kp_nm_per_rad} Nm/rad, "
                         f"force scale {s_f} N, ankle scale {math.degrees(s_q)} deg)")
    if arch.variable:
        genes = np.concatenate([genes, np.ones(n)])
    return genes


def _static_torque_nm(params: PostureParams) -> tuple:
    from controllers import lqr
    return tuple(float(v) for v in lqr.operating_point(params)[1])


def designed_population(arch: G.CtrnnArch, rng: np.random.Generator, size: int, sigma: float,
                        params: PostureParams | None = None) -> np.ndarray:
    """``size`` genomes: the leg-p genome, then copies with N(0, sigma) added to every parameter
    gene (clipped to [-1, 1]; structural genes unchanged)."""
    base = leg_angle_p_genome(arch, params)
    pop = np.repeat(base[None, :], size, axis=0)
    k = arch.n_param_genes
    pop[1:, :k] = np.clip(pop[1:, :k] + rng.normal(0.0, sigma, (size - 1, k)), -1.0, 1.0)
    return pop
