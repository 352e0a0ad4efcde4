"""Genomes of the three controller architectures and their decoding into controller parameters.

A population is a float array ``(P, L)``. The first ``n_param_genes`` genes of a genome are real
numbers in [-1, 1] that the GA mutates and crosses; a variable-size CTRNN appends ``n_max``
structural genes (1.0 = neuron present, 0.0 = absent) that only the structural mutation changes.

Decoding (the same for every architecture that has the quantity):
- weight or bias ``= WEIGHT_MAX * g``                       (|w|, |theta| <= 8, Beer-style range)
- time constant ``= TAU_MIN_S * (TAU_MAX_S / TAU_MIN_S) ** ((g + 1) / 2)``   (log-uniform, 5 ms .. 1 s)
- gain b of eq. 8 ``= GAIN_MIN * (GAIN_MAX / GAIN_MIN) ** ((g + 1) / 2)``     (log-uniform, 0.2 .. 5)
TAU_MIN_S = 5 ms keeps dt/tau <= 0.2 (``controllers.DT_OVER_TAU_MAX``) at the plant's 1 ms step.

Input scaling is part of the architecture (``force_ref_n``, ``force_offset_n`` of
``controllers.networks``; both ``None`` = the controllers' default ``F / 14.71 N - 1``).
``inputs="rest"`` (what ``hil evolve`` uses, ``input_scaling("rest")``): offsets = the corner forces of the
rest posture of ``sim.posture.PostureParams()`` and a 1 N scale, stored as numbers in the spec.

Sensors (beyond the paper, CTRNNs only): ``sensors="forces+ankle"`` adds the two ankle joint
angles as weighted external inputs to every neuron (``controllers.networks``), scaled around the
rest posture's ankle angles (``rest_ankle_angles_rad``) by ``ankle_ref_rad`` (1 degree unless
given). The genome then has ``2 N`` more parameter genes after the gain, the ankle input weights
``WEIGHT_MAX * g`` (neuron-major: v_0x, v_0y, v_1x, ...); the spec holds ``sensors``,
``ankle_offset_rad`` and ``ankle_ref_rad``. A spec without ``sensors`` reads the forces only
(every older spec), with the genome layout it always had.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers import libm

from controllers.networks import (
    DEFAULT_ANKLE_REF_RAD, MIN_NEURONS, N_INPUTS, N_OUTPUTS, SENSORS, Ctrnn,
    CtrnnParams, Ffnn, FfnnParams)
from controllers.options import ARCH_NAMES, INPUT_MODES  # noqa: F401  (numpy-free, for the CLI)

WEIGHT_MAX = 8.0
TAU_MIN_S = 0.005
TAU_MAX_S = 1.0
GAIN_MIN = 0.2
GAIN_MAX = 5.0
# Genes of a neuron created by structural mutation start small, so adding it barely changes the net.
NEW_NEURON_GENE_SPREAD = 0.1

# hil evolve's input scale: 1 N per unit of network input around the rest load.
REST_FORCE_SCALE_N = 1.0


def rest_corner_forces_n(params=None) -> tuple:
    """Corner forces (4,) of the plant at rest in its target posture (26.07, 3.36, 3.36, 26.07 N)."""
    from sim.posture import PostureParams, dynamics
    params = PostureParams() if params is None else params
    target = np.asarray(params.target_leg_angles_rad, dtype=float)[None, :]
    state = dynamics.static_state(target, params)
    return tuple(float(v) for v in dynamics.corner_forces(state, params.kernel_params)[0])


def rest_ankle_angles_rad(params=None) -> tuple:
    """Ankle joint angles (2,) (leg minus foot, about x then y) of the plant at rest in its target
    posture: the leg's 10 degrees of pitch minus the foot's static pitch under the ankle torque."""
    from sim.posture import PostureParams, dynamics
    params = PostureParams() if params is None else params
    target = np.asarray(params.target_leg_angles_rad, dtype=float)[None, :]
    state = dynamics.static_state(target, params)
    return tuple(float(v) for v in (state[0, 3:5] - state[0, 1:3]))


def input_scaling(mode: str, force_scale_n: float | None = None) -> dict:
    """Spec entries of an input mode: ``rest`` (offsets = rest forces, scale 1 N unless given) or
    ``share`` (the controllers' default F / 14.71 N - 1)."""
    if mode == "share":
        return {} if force_scale_n is None else {"force_ref_n": float(force_scale_n)}
    if mode == "rest":
        return {"force_ref_n": float(REST_FORCE_SCALE_N if force_scale_n is None else force_scale_n),
                "force_offset_n": list(rest_corner_forces_n())}
    raise ValueError(f"inputs: expected one of {', '.join(INPUT_MODES)}, got {mode!r}")


def _scales(arch) -> dict:
    out = {}
    if arch.force_ref_n is not None:
        out["force_ref_n"] = float(arch.force_ref_n)
    if arch.force_offset_n is not None:
        out["force_offset_n"] = tuple(float(v) for v in arch.force_offset_n)
    return out


def _spec_scales(arch) -> dict:
    out = {}
    if arch.force_ref_n is not None:
        out["force_ref_n"] = float(arch.force_ref_n)
    if arch.force_offset_n is not None:
        out["force_offset_n"] = [float(v) for v in arch.force_offset_n]
    return out


def _log_range(g: np.ndarray, low: float, high: float) -> np.ndarray:
    return low * libm.power(high / low, (np.clip(g, -1.0, 1.0) + 1.0) / 2.0)


def _check_population(genomes: np.ndarray, length: int) -> np.ndarray:
    pop = np.asarray(genomes, dtype=float)
    if pop.ndim == 1:
        pop = pop[None, :]
    if pop.ndim != 2 or pop.shape[1] != length:
        raise ValueError(f"genomes: expected shape (P, {length}), got {np.shape(genomes)}")
    if not np.all(np.isfinite(pop)):
        raise ValueError("genomes: non-finite gene")
    return pop


@dataclass(frozen=True)
class FfnnArch:
    """Feed-forward net 4 -> ``n_hidden`` (0 = none) -> 2."""

    n_hidden: int = 0
    force_ref_n: float | None = None
    force_offset_n: tuple | None = None
    name = "ffnn"

    def __post_init__(self) -> None:
        if not isinstance(self.n_hidden, int) or self.n_hidden < 0:
            raise ValueError(f"n_hidden: must be a non-negative integer, got {self.n_hidden!r}")
        if self.force_offset_n is not None:
            object.__setattr__(self, "force_offset_n", tuple(float(v) for v in self.force_offset_n))

    @property
    def _fan_in(self) -> int:
        return self.n_hidden or N_INPUTS

    @property
    def n_param_genes(self) -> int:
        h = self.n_hidden
        return h * N_INPUTS + h + N_OUTPUTS * self._fan_in + N_OUTPUTS

    @property
    def genome_length(self) -> int:
        return self.n_param_genes

    def spec(self) -> dict:
        return {"arch": self.name, "n_hidden": self.n_hidden, **_spec_scales(self)}

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, (size, self.genome_length))

    def validate(self, genomes: np.ndarray) -> np.ndarray:
        pop = _check_population(genomes, self.genome_length)
        if np.any(np.abs(pop) > 1.0):
            raise ValueError("genomes: gene outside [-1, 1]")
        return pop

    def structural_mutation(self, genomes, rng, p_add, p_remove) -> np.ndarray:
        return genomes

    def decode(self, genomes: np.ndarray) -> FfnnParams:
        pop = _check_population(genomes, self.genome_length)
        m, h, f = pop.shape[0], self.n_hidden, self._fan_in
        cuts = np.cumsum([h * N_INPUTS, h, N_OUTPUTS * f])
        w_h, b_h, w_o, b_o = np.split(WEIGHT_MAX * pop, cuts, axis=1)
        return FfnnParams(w_hidden=w_h.reshape(m, h, N_INPUTS), b_hidden=b_h,
                          w_out=w_o.reshape(m, N_OUTPUTS, f), b_out=b_o, **_scales(self))

    def controller(self, genomes: np.ndarray) -> Ffnn:
        return Ffnn(self.decode(genomes))


@dataclass(frozen=True)
class CtrnnArch:
    """CTRNN of eq. 7-8; ``variable=True`` adds the neuron mask (size between 6 and ``n_neurons``)."""

    n_neurons: int = 8
    variable: bool = False
    force_ref_n: float | None = None
    force_offset_n: tuple | None = None
    settle_s: float = 0.0
    ankle_offset_rad: tuple | None = None   # set: the net also reads the two ankle angles
    ankle_ref_rad: float = DEFAULT_ANKLE_REF_RAD

    def __post_init__(self) -> None:
        if self.ankle_offset_rad is not None:
            object.__setattr__(self, "ankle_offset_rad", tuple(float(v) for v in self.ankle_offset_rad))
            if len(self.ankle_offset_rad) != 2:
                raise ValueError(f"ankle_offset_rad: expected 2 angles, got {self.ankle_offset_rad!r}")
            if not (np.isfinite(self.ankle_ref_rad) and self.ankle_ref_rad > 0):
                raise ValueError(f"ankle_ref_rad: must be a positive angle, got {self.ankle_ref_rad!r}")
        low = MIN_NEURONS
        if not isinstance(self.n_neurons, int) or self.n_neurons < low:
            raise ValueError(f"n_neurons: must be an integer >= {low}, got {self.n_neurons!r}")
        if self.force_offset_n is not None:
            object.__setattr__(self, "force_offset_n", tuple(float(v) for v in self.force_offset_n))

    @property
    def sensors(self) -> str:
        return "forces" if self.ankle_offset_rad is None else "forces+ankle"

    @property
    def min_neurons(self) -> int:
        """Input + output neurons (always present)."""
        return MIN_NEURONS

    @property
    def reads_ankle(self) -> bool:
        return self.ankle_offset_rad is not None

    @property
    def name(self) -> str:
        return "ctrnn-var" if self.variable else "ctrnn"

    @property
    def n_param_genes(self) -> int:
        n = self.n_neurons
        return n * n + 2 * n + 1 + (2 * n if self.reads_ankle else 0)

    @property
    def genome_length(self) -> int:
        return self.n_param_genes + (self.n_neurons if self.variable else 0)

    def spec(self) -> dict:
        spec = {"arch": self.name, "n_neurons": self.n_neurons, **_spec_scales(self)}
        if self.settle_s:
            spec["settle_s"] = float(self.settle_s)
        if self.ankle_offset_rad is not None:
            spec["sensors"] = self.sensors
            spec["ankle_offset_rad"] = [float(v) for v in self.ankle_offset_rad]
            spec["ankle_ref_rad"] = float(self.ankle_ref_rad)
        return spec

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        genes = rng.uniform(-1.0, 1.0, (size, self.n_param_genes))
        if not self.variable:
            return genes
        n_max = self.n_neurons
        mask = np.zeros((size, n_max))
        mask[:, :self.min_neurons] = 1.0
        n_hidden = rng.integers(0, n_max - self.min_neurons + 1, size)
        for i in range(size):
            hidden = rng.permutation(np.arange(self.min_neurons, n_max))[:n_hidden[i]]
            mask[i, hidden] = 1.0
        return np.concatenate([genes, mask], axis=1)

    def active_mask(self, genomes: np.ndarray) -> np.ndarray:
        pop = _check_population(genomes, self.genome_length)
        if not self.variable:
            return np.ones((pop.shape[0], self.n_neurons), dtype=bool)
        return pop[:, self.n_param_genes:] > 0.5

    def n_neurons_active(self, genomes: np.ndarray) -> np.ndarray:
        return self.active_mask(genomes).sum(axis=1)

    def validate(self, genomes: np.ndarray) -> np.ndarray:
        pop = _check_population(genomes, self.genome_length)
        if np.any(np.abs(pop[:, :self.n_param_genes]) > 1.0):
            raise ValueError("genomes: gene outside [-1, 1]")
        if self.variable:
            mask = pop[:, self.n_param_genes:]
            if not np.all((mask == 0.0) | (mask == 1.0)):
                raise ValueError("genomes: structural gene not 0 or 1")
            if not np.all(mask[:, :self.min_neurons] == 1.0):
                raise ValueError("genomes: an input or output neuron is switched off")
        return pop

    def structural_mutation(self, genomes: np.ndarray, rng: np.random.Generator,
                            p_add: float, p_remove: float) -> np.ndarray:
        """Per individual: with ``p_add`` switch on one absent hidden neuron (fresh small genes),
        then with ``p_remove`` switch off one present hidden neuron. Fixed-size nets: unchanged."""
        if not self.variable:
            return genomes
        pop = np.array(genomes, dtype=float)
        base, low = self.n_param_genes, self.min_neurons
        draws = rng.random((pop.shape[0], 2))
        for i in range(pop.shape[0]):
            mask = pop[i, base:]
            if draws[i, 0] < p_add:
                absent = np.flatnonzero(mask[low:] == 0.0) + low
                if absent.size:
                    j = int(absent[rng.integers(absent.size)])
                    mask[j] = 1.0
                    self._fresh_neuron(pop[i], j, rng)
            if draws[i, 1] < p_remove:
                present = np.flatnonzero(mask[low:] == 1.0) + low
                if present.size:
                    mask[int(present[rng.integers(present.size)])] = 0.0
        return pop

    def _fresh_neuron(self, genome: np.ndarray, j: int, rng: np.random.Generator) -> None:
        n = self.n_neurons
        w = genome[:n * n].reshape(n, n)  # a view: writes go into the genome
        s = NEW_NEURON_GENE_SPREAD
        w[j, :] = rng.uniform(-s, s, n)
        w[:, j] = rng.uniform(-s, s, n)
        genome[n * n + j] = rng.uniform(-s, s)           # bias
        genome[n * n + n + j] = rng.uniform(-1.0, 1.0)   # time constant
        if self.reads_ankle:                              # ankle input weights (drawn last)
            start = n * n + 2 * n + 1 + 2 * j
            genome[start:start + 2] = rng.uniform(-s, s, 2)

    def decode(self, genomes: np.ndarray) -> CtrnnParams:
        pop = _check_population(genomes, self.genome_length)
        m, n = pop.shape[0], self.n_neurons
        w = WEIGHT_MAX * pop[:, :n * n].reshape(m, n, n)
        biases = WEIGHT_MAX * pop[:, n * n:n * n + n]
        taus = _log_range(pop[:, n * n + n:n * n + 2 * n], TAU_MIN_S, TAU_MAX_S)
        gains = _log_range(pop[:, n * n + 2 * n], GAIN_MIN, GAIN_MAX)
        ankle = {}
        if self.reads_ankle:
            start = n * n + 2 * n + 1
            ankle = {"ankle_weights": WEIGHT_MAX * pop[:, start:start + 2 * n].reshape(m, n, 2),
                     "ankle_offset_rad": self.ankle_offset_rad, "ankle_ref_rad": float(self.ankle_ref_rad)}
        return CtrnnParams(weights=w, biases=biases, taus_s=taus, gains=gains,
                           active=self.active_mask(pop), settle_s=float(self.settle_s), **ankle,
                           **_scales(self))

    def controller(self, genomes: np.ndarray) -> Ctrnn:
        return Ctrnn(self.decode(genomes))


def arch_from_spec(spec: dict) -> FfnnArch | CtrnnArch:
    """The architecture named by ``spec`` (``{"arch": ..., "n_hidden"|"n_neurons": ...}``)."""
    name = spec.get("arch")
    scales = {}
    if spec.get("force_ref_n") is not None:
        scales["force_ref_n"] = float(spec["force_ref_n"])
    if spec.get("force_offset_n") is not None:
        scales["force_offset_n"] = tuple(float(v) for v in spec["force_offset_n"])
    if name == "ffnn":
        return FfnnArch(n_hidden=int(spec.get("n_hidden", 0)), **scales)
    sensors = spec.get("sensors", "forces")
    if sensors not in SENSORS:
        raise ValueError(f"sensors: expected one of {', '.join(SENSORS)}, got {sensors!r}")
    if sensors != "forces":
        if name not in ("ctrnn", "ctrnn-var"):
            raise ValueError(f"sensors: {sensors} needs a CTRNN (ctrnn or ctrnn-var), not {name}")
        scales["ankle_offset_rad"] = tuple(float(v) for v in spec["ankle_offset_rad"])
        scales["ankle_ref_rad"] = float(spec["ankle_ref_rad"])
    if name in ("ctrnn", "ctrnn-var"):
        return CtrnnArch(n_neurons=int(spec.get("n_neurons", 8)), variable=name == "ctrnn-var",
                         settle_s=float(spec.get("settle_s", 0.0)), **scales)
    raise ValueError(f"arch: unknown architecture {name!r} (expected one of {', '.join(ARCH_NAMES)})")


def make_arch(name: str, n_hidden: int = 0, n_neurons: int | None = None, inputs: str = "share",
              force_scale_n: float | None = None, settle_s: float = 0.0, sensors: str = "forces",
              ankle_scale_deg: float | None = None) -> FfnnArch | CtrnnArch:
    """Architectures of ``hil evolve``: ffnn (no hidden layer, as in the paper), ctrnn with 8
    neurons, ctrnn-var with up to 12; ``inputs``/``force_scale_n``: see ``input_scaling``.
    ``sensors="forces+ankle"`` (CTRNNs): also the ankle angles, ``ankle_scale_deg`` (default 1)
    degrees per unit input around the rest ankle angles."""
    scales = input_scaling(inputs, force_scale_n)
    if "force_offset_n" in scales:
        scales["force_offset_n"] = tuple(scales["force_offset_n"])
    if sensors not in SENSORS:
        raise ValueError(f"sensors: expected one of {', '.join(SENSORS)}, got {sensors!r}")
    if sensors == "forces+ankle":
        if name == "ffnn":
            raise ValueError("sensors: forces+ankle needs a CTRNN (--arch ctrnn or ctrnn-var), not ffnn")
        if ankle_scale_deg is not None and not (np.isfinite(ankle_scale_deg) and ankle_scale_deg > 0):
            raise ValueError(f"ankle_scale_deg: must be a positive angle, got {ankle_scale_deg!r}")
        scales["ankle_offset_rad"] = rest_ankle_angles_rad()
        scales["ankle_ref_rad"] = (DEFAULT_ANKLE_REF_RAD if ankle_scale_deg is None
                                   else float(np.radians(ankle_scale_deg)))
    elif ankle_scale_deg is not None:
        raise ValueError("ankle_scale_deg: only with sensors forces+ankle")
    if name == "ffnn":
        return FfnnArch(n_hidden=n_hidden, **scales)
    if name == "ctrnn":
        return CtrnnArch(n_neurons=8 if n_neurons is None else n_neurons, settle_s=settle_s, **scales)
    if name == "ctrnn-var":
        return CtrnnArch(n_neurons=12 if n_neurons is None else n_neurons, variable=True,
                         settle_s=settle_s, **scales)
    raise ValueError(f"arch: unknown architecture {name!r} (expected one of {', '.join(ARCH_NAMES)})")
