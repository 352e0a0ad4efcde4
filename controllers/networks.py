"""Neural posture controllers of the seed paper (§3.1), batched over many robots.

Every controller maps the four foot corner forces (a CTRNN with ankle inputs: the forces and the
two ankle angles, below) to the two ankle torques and is stepped as
``controller.reset(n)`` then ``controller.step(corner_forces_n (n, 4), dt_s) -> torques_nm (n, 2)``.
A controller holds ``m`` networks (``m`` individuals of a population, or ``m = 1`` for the Brain
runtime); ``reset(n)`` with ``n`` a multiple of ``m`` lets network ``i`` drive robots
``i*k .. i*k + k - 1`` (``k = n // m``), so one individual is tried on ``k`` perturbation sets in
one batch.

Input scaling (both nets): ``u_k = (F_k - force_offset_n[k]) / force_ref_n``. The default
(``force_offset_n = None``) is an offset of ``force_ref_n`` on every corner, ``u_k = F_k / force_ref_n
- 1`` with ``force_ref_n`` the static load of one corner, (1 kg foot + 5 kg leg) * g / 4 = 14.71 N
(paper §3.1 masses): ``u = 0`` when the weight is spread evenly, ``u = -1`` for an unloaded corner.
``hil evolve`` uses ``force_offset_n`` = the corner forces of the rest posture (26.07, 3.36, 3.36,
26.07 N at 10 degrees) and ``force_ref_n`` = 1 N (``controllers.genome.input_scaling``): the signals a
balancing controller needs are small deviations from that rest load (about 0.04 N per corner per
degree of leg pitch, seen through the vertical reaction), which the default scaling buries under a
+-0.77 offset that the input neurons' biases would have to cancel exactly (docs/reproduction.md).

Output scaling: ``tau = torque_scale_nm * y`` with ``y`` in (-1, 1) a tanh output; the default
10 Nm covers the 6.81 Nm static ankle torque of the 10 degree posture (m g L sin 10 deg).

CTRNN (eq. 7-8): ``tau_i dx_i/dt + x_i = tanh(b (sum_j w_ij x_j + I_i + theta_i))``, fully connected
including self-connections; neurons 0-3 are the input neurons (``I_i = u_i``, ``I = 0`` elsewhere),
neurons 4-5 the output neurons. ``theta_i`` is a bias (the paper's eq. 7 has none; with
``theta = 0`` it is exactly eq. 7). Integrator: exponential Euler,
``x <- x + (1 - exp(-dt/tau)) (tanh(b z) - x)`` with ``z`` frozen over the step (the scheme of
neat-python's CTRNN; exact for the leak term, stable for any dt/tau). Its accuracy needs
``dt <= DT_OVER_TAU_MAX * tau_min``; ``Ctrnn.step`` enforces that bound with a ``ValueError`` and
the genome decoding (``controllers.genome``) keeps every tau in ``[TAU_MIN_S, TAU_MAX_S]`` so an
evolved network always meets it at the 1 ms plant step.

Initial neuron outputs: 0 (``settle_s = 0``, the default), or those after ``settle_s`` of running
with u = 0 (``initial_outputs``); ``reset`` uses them, so the batched engines and the one-robot
runtime start alike.

Ankle inputs (``sensors="forces+ankle"``, beyond the paper): a CTRNN with ``ankle_weights`` set
reads six inputs, ``x = (F_0, F_1, F_2, F_3, q_x, q_y)`` (N, N, N, N, rad, rad) with ``q`` the ankle
joint angles (leg relative to foot, ``sim.posture.PosturePlant.ankle_angles_rad``: about x = roll,
about y = pitch, what the ankle potentiometers read). They are scaled as
``v_j = (q_j - ankle_offset_rad[j]) / ankle_ref_rad`` (offsets = the rest posture's ankle angles,
``ankle_ref_rad`` = 1 degree by default) and enter *every* neuron as an external input with evolved
weights: ``I_i = u_i [i < 4] + ankle_weights[i, 0] v_x + ankle_weights[i, 1] v_y``. Not through
extra input neurons: a neuron's lag (tau >= 5 ms) on the ankle angle, unmatched on the force path,
leaves a term ~ tau * dphi/dt of the fast foot roll in the leg-angle estimate and destabilises it
(measured with hand-made controllers, docs/reproduction.md). ``controller.input_names`` /
``n_inputs`` say what ``step`` takes.

A variable-size CTRNN is the same network padded to ``n_max`` neurons with a boolean ``active``
mask: inactive neurons have no connections and their output is held at 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers import libm
from controllers.options import SENSORS  # noqa: F401  (defined there, numpy-free, for the CLI)

# Static load of one corner: (1 kg foot + 5 kg leg) * 9.81 m/s^2 / 4 (paper §3.1 masses).
DEFAULT_FORCE_REF_N = 6.0 * 9.81 / 4.0
# Output scale factor (paper §3.1: "multiplied by a scale factor"): covers the 6.81 Nm static torque.
DEFAULT_TORQUE_SCALE_NM = 10.0
# Exponential Euler accuracy bound: dt may be at most a fifth of the smallest time constant.
DT_OVER_TAU_MAX = 0.2
# Neuron roles in a CTRNN (paper §3.1: four input neurons, two selected output neurons).
N_INPUTS = 4
N_OUTPUTS = 2
INPUT_NEURONS = (0, 1, 2, 3)
OUTPUT_NEURONS = (4, 5)
MIN_NEURONS = N_INPUTS + N_OUTPUTS
# Beyond the paper: the two ankle joint angles (roll about x, pitch about y) as two more inputs.
N_ANKLE_INPUTS = 2
DEFAULT_ANKLE_REF_RAD = float(np.radians(1.0))  # 1 degree of ankle angle per unit input
FORCE_INPUT_NAMES = ("corner_force_0_n", "corner_force_1_n", "corner_force_2_n", "corner_force_3_n")
ANKLE_INPUT_NAMES = ("ankle_angle_x_rad", "ankle_angle_y_rad")
# The champion file's "inputs" groups, in the order of the controller's input vector.
INPUT_GROUPS = {"forces": ("corner_forces_n",), "forces+ankle": ("corner_forces_n", "ankle_angles_rad")}


def input_offsets(force_ref_n: float, force_offset_n=None) -> np.ndarray:
    """The (4,) input offsets: ``force_offset_n``, or ``force_ref_n`` on every corner."""
    if force_offset_n is None:
        return np.full(N_INPUTS, float(force_ref_n))
    return np.asarray(force_offset_n, dtype=float)


def scale_forces(corner_forces_n: np.ndarray, force_ref_n: float, force_offset_n=None) -> np.ndarray:
    """Network inputs from the four corner forces: ``(F - offset) / force_ref_n`` (see module doc)."""
    return (corner_forces_n - input_offsets(force_ref_n, force_offset_n)) / force_ref_n


def _check_forces(corner_forces_n: np.ndarray, n: int, n_inputs: int = N_INPUTS) -> np.ndarray:
    forces = np.asarray(corner_forces_n, dtype=float)
    if forces.shape != (n, n_inputs):
        what = "corner_forces_n" if n_inputs == N_INPUTS else "inputs (4 corner forces N, 2 ankle angles rad)"
        raise ValueError(f"{what}: expected shape ({n}, {n_inputs}), got {forces.shape}")
    if not np.all(np.isfinite(forces)):
        raise ValueError("corner_forces_n: non-finite value")
    return forces


def _check_dt(dt_s: float) -> float:
    dt = float(dt_s)
    if not np.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt_s: must be a positive finite number, got {dt_s!r}")
    return dt


def _robots_per_net(n: int, m: int) -> int:
    if not isinstance(n, (int, np.integer)) or n < 1 or n % m:
        raise ValueError(f"n: must be a positive multiple of the {m} network(s), got {n!r}")
    return int(n) // m


@dataclass(frozen=True)
class FfnnParams:
    """A batch of ``m`` feed-forward nets 4 -> [hidden, tanh] -> 2 (tanh), weights per net.

    ``w_hidden`` (m, H, 4), ``b_hidden`` (m, H), ``w_out`` (m, 2, H or 4 when H = 0), ``b_out`` (m, 2).
    """

    w_hidden: np.ndarray
    b_hidden: np.ndarray
    w_out: np.ndarray
    b_out: np.ndarray
    torque_scale_nm: float = DEFAULT_TORQUE_SCALE_NM
    force_ref_n: float = DEFAULT_FORCE_REF_N
    force_offset_n: tuple | None = None

    def __post_init__(self) -> None:
        m, h = self.w_hidden.shape[0], self.w_hidden.shape[1]
        fan_in = h if h else N_INPUTS
        expected = {"w_hidden": (m, h, N_INPUTS), "b_hidden": (m, h), "w_out": (m, N_OUTPUTS, fan_in),
                    "b_out": (m, N_OUTPUTS)}
        for name, shape in expected.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: non-finite value")
        _check_scales(self.torque_scale_nm, self.force_ref_n, self.force_offset_n)

    @property
    def offsets_n(self) -> np.ndarray:
        return input_offsets(self.force_ref_n, self.force_offset_n)

    @property
    def n_nets(self) -> int:
        return self.w_hidden.shape[0]

    @property
    def n_hidden(self) -> int:
        return self.w_hidden.shape[1]


class Ffnn:
    """Batched feed-forward controller (stateless; ``reset`` only fixes the batch size)."""

    arch = "ffnn"
    sensors = "forces"
    input_names = FORCE_INPUT_NAMES
    n_inputs = N_INPUTS

    def __init__(self, params: FfnnParams) -> None:
        self.params = params
        self._k = 1

    @property
    def n_robots(self) -> int:
        return self.params.n_nets * self._k

    def reset(self, n: int | None = None) -> None:
        self._k = _robots_per_net(self.params.n_nets if n is None else n, self.params.n_nets)

    def select(self, nets: np.ndarray) -> "Ffnn":
        """A controller of the networks ``nets`` only (one robot per network)."""
        p = self.params
        out = Ffnn(FfnnParams(p.w_hidden[nets], p.b_hidden[nets], p.w_out[nets], p.b_out[nets],
                              p.torque_scale_nm, p.force_ref_n, p.force_offset_n))
        out.reset()
        return out

    def step(self, corner_forces_n: np.ndarray, dt_s: float) -> np.ndarray:
        _check_dt(dt_s)
        p = self.params
        m, k = p.n_nets, self._k
        u = scale_forces(_check_forces(corner_forces_n, m * k), p.force_ref_n,
                         p.force_offset_n).reshape(m, k, N_INPUTS)
        if p.n_hidden:
            u = libm.tanh(np.einsum("mkj,mij->mki", u, p.w_hidden) + p.b_hidden[:, None, :])
        y = libm.tanh(np.einsum("mkj,mij->mki", u, p.w_out) + p.b_out[:, None, :])
        return (p.torque_scale_nm * y).reshape(m * k, N_OUTPUTS)


@dataclass(frozen=True)
class CtrnnParams:
    """A batch of ``m`` CTRNNs of (padded) size N (eq. 7-8).

    ``weights`` (m, N, N) with ``weights[:, i, j]`` = w_ij (from neuron j to neuron i), ``biases``
    (m, N), ``taus_s`` (m, N), ``gains`` (m,) the b of eq. 8, ``active`` (m, N) bool (all True for
    a fixed-size net; the input and output neurons must be active).
    """

    weights: np.ndarray
    biases: np.ndarray
    taus_s: np.ndarray
    gains: np.ndarray
    active: np.ndarray
    torque_scale_nm: float = DEFAULT_TORQUE_SCALE_NM
    force_ref_n: float = DEFAULT_FORCE_REF_N
    force_offset_n: tuple | None = None
    settle_s: float = 0.0
    ankle_weights: np.ndarray | None = None  # None: forces only; else (m, N, 2) ankle input weights
    ankle_offset_rad: tuple | None = None    # (2,) rest ankle angles, rad (with ankle_weights)
    ankle_ref_rad: float = DEFAULT_ANKLE_REF_RAD

    def __post_init__(self) -> None:
        if (self.ankle_weights is None) != (self.ankle_offset_rad is None):
            raise ValueError("ankle_weights: give both ankle_weights and ankle_offset_rad, or neither")
        if self.ankle_offset_rad is not None:
            off = np.asarray(self.ankle_offset_rad, dtype=float)
            if off.shape != (N_ANKLE_INPUTS,) or not np.all(np.isfinite(off)):
                raise ValueError(f"ankle_offset_rad: expected 2 finite angles, got {self.ankle_offset_rad!r}")
            object.__setattr__(self, "ankle_offset_rad", tuple(float(v) for v in off))
            if not (np.isfinite(self.ankle_ref_rad) and self.ankle_ref_rad > 0.0):
                raise ValueError(f"ankle_ref_rad: must be a positive angle, got {self.ankle_ref_rad!r}")
            if self.ankle_weights.shape != self.weights.shape[:2] + (N_ANKLE_INPUTS,):
                raise ValueError(f"ankle_weights: expected shape {self.weights.shape[:2] + (N_ANKLE_INPUTS,)}, "
                                 f"got {self.ankle_weights.shape}")
            if not np.all(np.isfinite(self.ankle_weights)):
                raise ValueError("ankle_weights: non-finite value")
        if not (np.isfinite(self.settle_s) and self.settle_s >= 0.0):
            raise ValueError(f"settle_s: must be a non-negative number of seconds, got {self.settle_s!r}")
        if self.weights.ndim != 3 or self.weights.shape[1] != self.weights.shape[2]:
            raise ValueError(f"weights: expected shape (m, N, N), got {self.weights.shape}")
        m, n = self.weights.shape[:2]
        if n < MIN_NEURONS:
            raise ValueError(f"weights: a CTRNN needs at least {MIN_NEURONS} neurons, got {n}")
        expected = {"biases": (m, n), "taus_s": (m, n), "gains": (m,), "active": (m, n)}
        for name, shape in expected.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
        for name in ("weights", "biases", "taus_s", "gains"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"{name}: non-finite value")
        if np.any(self.taus_s <= 0.0):
            raise ValueError("taus_s: time constants must be positive")
        if self.active.dtype != bool:
            raise ValueError(f"active: expected a bool array, got dtype {self.active.dtype}")
        if not np.all(self.active[:, :MIN_NEURONS]):
            raise ValueError("active: the input neurons 0-3 and output neurons 4-5 must be active")
        _check_scales(self.torque_scale_nm, self.force_ref_n, self.force_offset_n)

    @property
    def offsets_n(self) -> np.ndarray:
        return input_offsets(self.force_ref_n, self.force_offset_n)

    @property
    def reads_ankle(self) -> bool:
        return self.ankle_offset_rad is not None

    @property
    def sensors(self) -> str:
        return "forces+ankle" if self.reads_ankle else "forces"

    @property
    def n_inputs(self) -> int:
        return N_INPUTS + (N_ANKLE_INPUTS if self.reads_ankle else 0)

    @property
    def masked_ankle_weights(self) -> np.ndarray:
        """Ankle input weights (m, N, 2), zero for inactive neurons."""
        return np.where(self.active[:, :, None], self.ankle_weights, 0.0)

    @property
    def n_nets(self) -> int:
        return self.weights.shape[0]

    @property
    def n_neurons_max(self) -> int:
        return self.weights.shape[1]

    @property
    def n_active(self) -> np.ndarray:
        """Active neurons per network, (m,)."""
        return self.active.sum(axis=1)

    @property
    def tau_min_s(self) -> float:
        """Smallest time constant among active neurons (the dt bound is DT_OVER_TAU_MAX times it)."""
        return float(self.taus_s[self.active].min())

    @property
    def masked_weights(self) -> np.ndarray:
        """Weights with every connection to or from an inactive neuron removed."""
        mask = self.active[:, :, None] & self.active[:, None, :]
        return np.where(mask, self.weights, 0.0)


class Ctrnn:
    """Batched CTRNN controller (eq. 7-8), exponential Euler; see the module doc for the bound."""

    arch = "ctrnn"

    @property
    def sensors(self) -> str:
        return self.params.sensors

    @property
    def n_inputs(self) -> int:
        """Columns of ``step``'s input: 4 (forces) or 6 (forces, then ankle angles x, y)."""
        return self.params.n_inputs

    @property
    def input_names(self) -> tuple:
        """Names (units in the suffix) of ``step``'s input columns, in order."""
        return FORCE_INPUT_NAMES + (ANKLE_INPUT_NAMES if self.params.reads_ankle else ())

    def __init__(self, params: CtrnnParams) -> None:
        self.params = params
        self._w = params.masked_weights
        self._active = params.active.astype(float)
        self._tau_min_s = params.tau_min_s
        self._v = None if params.ankle_weights is None else params.masked_ankle_weights
        self._k = 1
        self._alpha_dt: float | None = None
        self._alpha: np.ndarray | None = None
        self.state = np.zeros((params.n_nets, 1, params.n_neurons_max))

    @property
    def n_robots(self) -> int:
        return self.params.n_nets * self._k

    def reset(self, n: int | None = None) -> None:
        """Start ``n`` robots (default one per network) with the neuron outputs of
        ``initial_outputs`` (all 0 unless the network settles first, ``settle_s > 0``)."""
        self._k = _robots_per_net(self.params.n_nets if n is None else n, self.params.n_nets)
        x0 = initial_outputs(self.params)
        self.state = np.repeat(x0[:, None, :], self._k, axis=1)

    def select(self, nets: np.ndarray) -> "Ctrnn":
        """A controller of the networks ``nets`` only, keeping their neuron states (needs one robot
        per network); the batched evaluation uses it to let fallen robots leave the batch."""
        if self._k != 1:
            raise ValueError("nets: select needs one robot per network (reset() with n = n_nets)")
        p = self.params
        out = Ctrnn(CtrnnParams(p.weights[nets], p.biases[nets], p.taus_s[nets], p.gains[nets],
                                p.active[nets], p.torque_scale_nm, p.force_ref_n, p.force_offset_n,
                                p.settle_s, None if p.ankle_weights is None else p.ankle_weights[nets],
                                p.ankle_offset_rad, p.ankle_ref_rad))
        out.state = self.state[nets].copy()
        if self._alpha is not None:
            out._alpha, out._alpha_dt = self._alpha[nets], self._alpha_dt
        return out

    def step_fraction(self, dt_s: float) -> np.ndarray:
        """``1 - exp(-dt/tau)`` per network and neuron, (m, 1, N); checks the dt/tau bound."""
        dt = _check_dt(dt_s)
        if dt > DT_OVER_TAU_MAX * self._tau_min_s * (1.0 + 1e-12):
            raise ValueError(
                f"dt_s: {dt} s exceeds the exponential-Euler bound {DT_OVER_TAU_MAX} * tau_min "
                f"= {DT_OVER_TAU_MAX * self._tau_min_s} s")
        if self._alpha_dt != dt:
            self._alpha = (-libm.expm1(-dt / self.params.taus_s))[:, None, :] * self._active[:, None, :]
            self._alpha_dt = dt
        return self._alpha

    def step(self, inputs: np.ndarray, dt_s: float) -> np.ndarray:
        """Torques (n, 2) from ``inputs`` (n, n_inputs): the four corner forces (N), then, for a
        net reading the ankle angles, the ankle angles about x and y (rad)."""
        alpha = self.step_fraction(dt_s)
        p = self.params
        m, k = p.n_nets, self._k
        raw = _check_forces(inputs, m * k, p.n_inputs)
        u = scale_forces(raw[:, :N_INPUTS], p.force_ref_n, p.force_offset_n).reshape(m, k, N_INPUTS)
        x = self.state
        z = np.einsum("mkj,mij->mki", x, self._w) + p.biases[:, None, :]
        z[:, :, :N_INPUTS] += u
        if p.reads_ankle:
            v = ((raw[:, N_INPUTS:] - np.asarray(p.ankle_offset_rad)) / p.ankle_ref_rad).reshape(m, k, N_ANKLE_INPUTS)
            z += v[:, :, 0:1] * self._v[:, None, :, 0] + v[:, :, 1:2] * self._v[:, None, :, 1]
        x += alpha * (libm.tanh(p.gains[:, None, None] * z) - x)
        return p.torque_scale_nm * x[:, :, OUTPUT_NEURONS[0]:OUTPUT_NEURONS[-1] + 1].reshape(m * k, N_OUTPUTS)


# The settling run before an episode: fixed 1 ms exponential-Euler steps, input u = 0.
SETTLE_DT_S = 1e-3


def initial_outputs(params: CtrnnParams) -> np.ndarray:
    """Neuron outputs (m, N) at the start of an episode: 0, or, with ``settle_s > 0``, those after
    ``settle_s`` of running from 0 with every input at u = 0 (the forces equal to the input
    offsets: with ``inputs="rest"`` that is the robot held still in its rest posture before it
    is let go). The same numbers for the batched engines and the one-robot runtime."""
    m, n = params.weights.shape[:2]
    x = np.zeros((m, n))
    steps = int(round(params.settle_s / SETTLE_DT_S))
    if steps == 0:
        return x
    active = params.active.astype(float)
    alpha = -libm.expm1(-SETTLE_DT_S / params.taus_s) * active
    w = params.masked_weights
    for _ in range(steps):
        z = np.einsum("mj,mij->mi", x, w) + params.biases
        x = x + alpha * (libm.tanh(params.gains[:, None] * z) - x)
    return x


def _check_scales(torque_scale_nm: float, force_ref_n: float, force_offset_n=None) -> None:
    for name, value in (("torque_scale_nm", torque_scale_nm), ("force_ref_n", force_ref_n)):
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name}: must be a positive finite number, got {value!r}")
    if force_offset_n is not None:
        off = np.asarray(force_offset_n, dtype=float)
        if off.shape != (N_INPUTS,) or not np.all(np.isfinite(off)):
            raise ValueError(f"force_offset_n: expected {N_INPUTS} finite forces, got {force_offset_n!r}")
