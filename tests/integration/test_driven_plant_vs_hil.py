"""hil.brain.driven_plant against the full HIL (firmware over the simulated CAN bus, PDUs,
actuators, ADCs, load cells, posture plant): the same torque commands, the same motion."""
import math

import numpy as np
import pytest

from hil.brain.driven_plant import DrivenPosturePlant
from sim.posture import PosturePlant

from _driven_hil import run_hil

PERT = np.array([0.3, 2.0, -0.2, 3.0, 0.4, 1.5, 0.3, 2.5])
STEPS = 1200
TOL_DEG = 0.05     # measured: 0.0005 deg over 1.2 s (independent sensor-noise draws; 0.002 without)


def _script(k, forces):
    """A third of the static hold torque plus sines: the leg sways and tips back over ~1 s."""
    t = k * 1e-3
    return 0.3 * math.sin(2 * math.pi * 2 * t), -6.81 * 0.3 + math.sin(2 * math.pi * 3 * t)


def _driven(steps, **kwargs):
    p = DrivenPosturePlant(n=1, seed=0, perturbation=PERT[None], **kwargs)
    legs, seen = np.empty((steps, 2)), np.empty((steps, 4))
    for k in range(steps):
        seen[k] = p.corner_forces_n[0]
        p.step(np.array([_script(k, p.corner_forces_n)]))
        legs[k] = p.leg_angles_rad[0]
    return legs, seen


@pytest.fixture(scope="module")
def hil():
    return run_hil(_script, PERT, STEPS)


@pytest.mark.slow
def test_leg_angles_follow_the_full_hil(hil):
    legs_hil, seen_hil, stats = hil
    assert stats.corner_frames == STEPS and stats.missing_frames == 0
    legs, seen = _driven(STEPS)
    err = np.degrees(np.abs(legs - legs_hil)).max(axis=1)
    assert err.max() < TOL_DEG
    # it is a real test: the motion is large, and the ideal plant with the same commands is far off
    assert np.degrees(np.abs(legs_hil[-1] - legs_hil[0])).max() > 10.0
    ideal = PosturePlant(n=1, perturbation=PERT)
    for k in range(STEPS):
        ideal.step(np.array([_script(k, None)]))
    assert np.degrees(np.abs(ideal.leg_angles_rad[0] - legs_hil[-1])).max() > 20 * TOL_DEG
    # the readings, from the boot frame on (the MCU samples at its boot tick): the same forces up
    # to sensor noise and 0.02 N packing
    assert seen_hil[0].min() > 1.0          # the forces at rest, not an unsampled -offset
    assert np.abs(seen[:50] - seen_hil[:50]).max() < 0.2


@pytest.mark.slow
def test_without_sensor_noise_it_still_follows(hil):
    legs_hil, _seen, _stats = hil
    legs, _ = _driven(STEPS, sensor_noise=False)
    assert np.degrees(np.abs(legs - legs_hil)).max() < TOL_DEG


def test_a_controller_that_reads_the_pots_sees_what_the_hil_brain_sees():
    """The bundled HIL champion (forces + ankle pots) in the full HIL and on the driven plant, stepped
    as ``run_episodes_driven`` steps it: the Brain skips the boot Corners frame (no JointState yet),
    so its first setpoint goes out on tick 1 and the MCU stays braked until tick 2. Measured with
    the champion bundled now: the leg angles agree to 0.0002 deg over the first 50 ms and 0.008 deg
    over 300 ms (the two runs draw their sensor noise independently). When the MCU's boot frames
    carried no sample (JointState 0 deg: the Brain's first ankle reading) they differed by
    0.012 deg within 50 ms and 0.049 deg within 300 ms."""
    from hil.brain.champion import BUNDLED_HIL, bundled_champion_path, load_controller
    from _driven_hil import _run
    steps = 300
    controller, _ = load_controller(bundled_champion_path(BUNDLED_HIL))
    legs_hil, fell, stats = _run(controller, PERT, steps, 0)
    assert fell is None and stats.waiting_for_pots == 1
    controller, _ = load_controller(bundled_champion_path(BUNDLED_HIL))
    controller.reset(1)
    plant = DrivenPosturePlant(n=1, seed=0, perturbation=PERT[None])
    legs = np.empty((steps, 2))
    for k in range(steps):
        if k == 0:
            plant.step(None)
        else:
            plant.step(controller.step(np.hstack([plant.corner_forces_n, plant.ankle_readings_rad]), 1e-3))
        legs[k] = plant.leg_angles_rad[0]
    err = np.degrees(np.abs(legs - legs_hil)).max(axis=1)
    assert err[:50].max() < 0.002
    assert err.max() < 0.03
