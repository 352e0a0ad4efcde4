"""Controller files: an evolved champion as versioned JSON, and loading it back as a controller.

Schema ``hil.controller`` version 1 (every key always present)::

    schema          "hil.controller"
    schema_version  1
    arch            "ffnn" | "ctrnn" | "ctrnn-var"
    sizes           ffnn: {"n_inputs": 4, "n_hidden": H, "n_outputs": 2}
                    ctrnn: {"n_neurons": N (active), "n_neurons_max": N_max, "n_inputs": 4,
                            "n_outputs": 2, "input_neurons": [0,1,2,3], "output_neurons": [4,5],
                            "active": [bool] * N_max}
    weights         ffnn: {"hidden": H x 4, "out": 2 x (H or 4)}; ctrnn: {"w": N_max x N_max, w[i][j]
                    from neuron j to neuron i, zero to and from inactive neurons}
    parameters      ffnn: {"hidden_bias", "out_bias", "torque_scale_nm", "force_ref_n",
                           "force_offset_n", "input_scaling"}
                    ctrnn: {"bias", "tau_s", "gain", "torque_scale_nm", "force_ref_n",
                            "force_offset_n", "settle_s", "integrator", "input_scaling"}
                    network input u_k = (F_k - force_offset_n[k]) / force_ref_n (4 offsets, N;
                    a file without force_offset_n means force_offset_n = force_ref_n on all four;
                    settle_s (default 0): reset() starts the neurons where settle_s of running
                    with u = 0 from 0 leaves them, controllers.networks.initial_outputs)
    genome          the GA genome (floats), with ``arch_spec`` to decode it again
    arch_spec       {"arch": ..., "n_hidden" | "n_neurons": ...}
    seed            the GA seed
    fitness         {"train": f, "heldout": {...} | null}
    ga, episode     the GA and episode settings
    command         the exact command that made it (null when made through the Python API)
    history         (optional, in either version; files made before it have none) one row per
                    generation of the run that made it, as in its checkpoint (controllers.evolution):
                    {"generation", "best", "mean", "median", "survived_all", "robot_steps",
                    "digest"}; the loader ignores it, the regeneration check reads it
    libm_fingerprint (optional, with history) the C library's fingerprint on the host that ran it
                    (controllers.libm): hosts with the same fingerprint re-run the history to the bit

Version 2 (beyond the paper) is version 1 plus ``inputs``, the sensor groups the controller reads,
in the order of its input vector: ``["corner_forces_n"]`` or ``["corner_forces_n",
"ankle_angles_rad"]``. A controller reading the ankle angles has ``sizes.n_inputs`` 6,
``weights.ankle_in`` (N_max x 2: the weight of the scaled ankle angle about x, about y into each
neuron's external input), ``parameters.ankle_offset_rad`` (2,) and ``parameters.ankle_ref_rad``:
``step`` takes ``(F_0..F_3 in N, ankle angle about x, about y in rad)``, scales the angles as
``v_j = (q_j - ankle_offset_rad[j]) / ankle_ref_rad`` and adds ``ankle_in[i] . v`` to neuron i's
input (controllers.networks). Files are written
as version 1 when the controller reads only the forces (exactly as before version 2 existed) and
as version 2 otherwise; a version 1 file loads as forces-only.

Arch ``ekf-lqr`` (version 2, ``inputs`` ``["corner_forces_n"]``): not a network but the
extended Kalman filter + LQR of ``controllers.ekf`` on the paper's posture model; ``parameters`` are
the ``EkfLqrParams`` fields (assumed force noise, random walks, the roll-torque dither), with no
``weights``, ``genome`` or ``ga``; ``python -m controllers.ekf ... --out FILE`` writes it.

Loading reads ``weights`` and ``parameters`` (not the genome), so a hand-edited file is honoured.
The loaded controller says what it reads: ``controller.input_names``, ``controller.n_inputs``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from controllers.networks import (
    DT_OVER_TAU_MAX, INPUT_GROUPS, INPUT_NEURONS, N_INPUTS, N_OUTPUTS,
    OUTPUT_NEURONS, Ctrnn, CtrnnParams, Ffnn, FfnnParams)
from controllers.genome import FfnnArch

CONTROLLER_SCHEMA = "hil.controller"
CONTROLLER_VERSION = 2          # the newest version this program writes (and reads)
FORCES_ONLY_VERSION = 1         # written for controllers that read only the corner forces
READABLE_VERSIONS = (1, 2)
ANKLE_INPUT_SCALING = ("I_i += ankle_in[i][0] v_0 + ankle_in[i][1] v_1, v_j = (q_j - ankle_offset_rad[j]) / "
                       "ankle_ref_rad, q = ankle angles (about x, about y), rad")
INPUT_SCALING = "u_k = (F_k - force_offset_n[k]) / force_ref_n"
INTEGRATOR = f"exponential Euler, dt <= {DT_OVER_TAU_MAX} * min(tau_s)"


def champion_document(arch, genome: np.ndarray, *, seed: int, fitness: dict, ga: dict,
                      episode: dict, command: str | None, history: list | None = None) -> dict:
    """The JSON document of one genome (see the module doc for the schema)."""
    genome = np.asarray(genome, dtype=float).reshape(1, -1)
    if isinstance(arch, FfnnArch):
        p = arch.decode(genome)
        sizes = {"n_inputs": N_INPUTS, "n_hidden": arch.n_hidden, "n_outputs": N_OUTPUTS}
        weights = {"hidden": p.w_hidden[0].tolist(), "out": p.w_out[0].tolist()}
        parameters = {"hidden_bias": p.b_hidden[0].tolist(), "out_bias": p.b_out[0].tolist(),
                      "torque_scale_nm": p.torque_scale_nm, "force_ref_n": p.force_ref_n,
                      "force_offset_n": p.offsets_n.tolist(), "input_scaling": INPUT_SCALING}
    else:
        p = arch.decode(genome)
        active = p.active[0]
        sizes = {"n_neurons": int(active.sum()), "n_neurons_max": arch.n_neurons, "n_inputs": N_INPUTS,
                 "n_outputs": N_OUTPUTS, "input_neurons": list(INPUT_NEURONS),
                 "output_neurons": list(OUTPUT_NEURONS), "active": active.tolist()}
        weights = {"w": p.masked_weights[0].tolist()}
        parameters = {"bias": p.biases[0].tolist(), "tau_s": p.taus_s[0].tolist(), "gain": float(p.gains[0]),
                      "torque_scale_nm": p.torque_scale_nm, "force_ref_n": p.force_ref_n,
                      "force_offset_n": p.offsets_n.tolist(), "settle_s": p.settle_s, "integrator": INTEGRATOR,
                      "input_scaling": INPUT_SCALING}
        if p.reads_ankle:
            sizes["n_inputs"] = p.n_inputs
            weights["ankle_in"] = p.masked_ankle_weights[0].tolist()
            parameters["ankle_offset_rad"] = list(p.ankle_offset_rad)
            parameters["ankle_ref_rad"] = float(p.ankle_ref_rad)
            parameters["ankle_input_scaling"] = ANKLE_INPUT_SCALING
    sensors = getattr(arch, "sensors", "forces")
    extra = {}
    if sensors != "forces":
        extra["inputs"] = list(INPUT_GROUPS[sensors])
    version = CONTROLLER_VERSION if extra else FORCES_ONLY_VERSION
    if history is not None:
        extra["history"] = [dict(row) for row in history]
    return {
        "schema": CONTROLLER_SCHEMA,
        "schema_version": version,
        **extra,
        "arch": arch.name,
        "sizes": sizes,
        "weights": weights,
        "parameters": parameters,
        "genome": genome[0].tolist(),
        "arch_spec": arch.spec(),
        "seed": seed,
        "fitness": fitness,
        "ga": ga,
        "episode": episode,
        "command": command,
    }


def dumps_champion(doc: dict) -> str:
    return json.dumps(doc, indent=1, sort_keys=True) + "\n"


def read_controller_file(path: str | Path) -> dict:
    """The checked document of a controller file; a one-line ``ValueError`` on any problem."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"controller: no such file {path} (a controller file is what hil evolve writes, "
                         "DIR/champion.json; without --controller the bundled champion runs)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"controller: {path} is not a JSON controller file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != CONTROLLER_SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"controller: {path} has schema {got!r}, expected {CONTROLLER_SCHEMA!r}")
    if doc.get("schema_version") not in READABLE_VERSIONS:
        raise ValueError(f"controller: {path} has schema version {doc.get('schema_version')!r}, "
                         f"this program reads versions {', '.join(map(str, READABLE_VERSIONS))}")
    inputs = document_inputs(doc)
    if inputs not in [list(v) for v in INPUT_GROUPS.values()]:
        raise ValueError(f"controller: {path} reads inputs {inputs!r}, expected one of "
                         + " or ".join(repr(list(v)) for v in INPUT_GROUPS.values()))
    return doc


def document_inputs(doc: dict) -> list:
    """The sensor groups a controller document reads (version 1: the corner forces only)."""
    if doc.get("schema_version") == FORCES_ONLY_VERSION:
        return list(INPUT_GROUPS["forces"])
    return list(doc.get("inputs", INPUT_GROUPS["forces"]))


def controller_from_document(doc: dict):
    """A one-network controller (``reset(1)`` for one robot) from a checked document."""
    arch = doc.get("arch")
    if arch == "ekf-lqr":
        from controllers import ekf   # scipy's Riccati solver: loaded only for this controller
        parameters = doc.get("parameters")
        if not isinstance(parameters, dict):
            raise ValueError("controller: malformed ekf-lqr controller file: missing or bad field 'parameters'")
        try:
            return ekf.controller_from_parameters(parameters)
        except ValueError as exc:
            raise ValueError(f"controller: ekf-lqr: {exc}") from None
    try:
        w, p = doc["weights"], doc["parameters"]
        scales = {"torque_scale_nm": float(p["torque_scale_nm"]), "force_ref_n": float(p["force_ref_n"])}
        if p.get("force_offset_n") is not None:
            scales["force_offset_n"] = tuple(float(v) for v in p["force_offset_n"])
        if arch == "ffnn":
            return Ffnn(FfnnParams(
                w_hidden=np.array(w["hidden"], dtype=float).reshape(1, -1, N_INPUTS),
                b_hidden=np.array(p["hidden_bias"], dtype=float).reshape(1, -1),
                w_out=np.array(w["out"], dtype=float)[None],
                b_out=np.array(p["out_bias"], dtype=float)[None], **scales))
        ankle = {}
        if document_inputs(doc) == list(INPUT_GROUPS["forces+ankle"]):
            if arch not in ("ctrnn", "ctrnn-var"):
                raise ValueError(f"controller: the ankle inputs need a CTRNN, not {arch!r}")
            ankle = {"ankle_weights": np.array(w["ankle_in"], dtype=float)[None],
                     "ankle_offset_rad": tuple(float(v) for v in p["ankle_offset_rad"]),
                     "ankle_ref_rad": float(p["ankle_ref_rad"])}
        if arch in ("ctrnn", "ctrnn-var"):
            return Ctrnn(CtrnnParams(
                weights=np.array(w["w"], dtype=float)[None],
                biases=np.array(p["bias"], dtype=float)[None],
                taus_s=np.array(p["tau_s"], dtype=float)[None],
                gains=np.array([p["gain"]], dtype=float),
                active=np.array(doc["sizes"]["active"], dtype=bool)[None],
                settle_s=float(p.get("settle_s", 0.0)), **ankle, **scales))
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"controller: malformed {arch} controller file: missing or bad field {exc}") from None
    raise ValueError(f"controller: unknown arch {arch!r}")


def load_controller(path: str | Path) -> tuple[Ffnn | Ctrnn, dict]:
    """``(controller, document)`` from a controller file; one-line ``ValueError`` on bad files."""
    doc = read_controller_file(path)
    try:
        return controller_from_document(doc), doc
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("controller:") else f"controller: {path}: {msg}") from None


BUNDLED_CTRNN = "posture_ctrnn.json"   # the paper's setup: forces only, ideal plant (docs/reproduction.md)
# The champion ``hil run`` and ``hil brain`` use: forces + ankle pots, evolved on the driven plant
# (the HIL's firmware, lead-screw drive, CAN delay and sensors; docs/hil_wiring.md).
BUNDLED_HIL = "posture_ctrnn_hil.json"
# forces + ankle pots on the ideal plant through the HIL sensor path (docs/reproduction.md)
BUNDLED_ANKLE = "posture_ctrnn_ankle.json"
BUNDLED_CHAMPIONS = (BUNDLED_CTRNN, BUNDLED_ANKLE, BUNDLED_HIL)


def bundled_champion_path(name: str = BUNDLED_CTRNN) -> Path:
    """Path of a champion shipped as package data in ``controllers/champions/`` (made by ``hil evolve``;
    the command and seed that made it are in the file)."""
    from importlib.resources import files
    return Path(str(files("controllers") / "champions" / name))
