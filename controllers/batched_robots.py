"""The seam between evolution and the robot it evolves on: a registry of batched robots.

The driven plant (``controllers.driven``) scores controllers on a batch of robots built from a
robot file, stepped as the bench steps its robot. The batch is the bench's (its firmware, drive and
sensor kernels), and this package never imports the bench: the bench registers a factory here
(``register``), and the evaluation ships that factory with each task, so process-pool and Dask
workers build the same robots without a registry of their own.

A factory is called as ``factory(robot, n, seed, perturbation=(n, 8) array, sensor_noise=bool)``
and returns an object with the twin's face: ``start()``, ``step()``, ``select(rows)``,
``corners_n(mcu)``, ``joint_positions_deg(mcu, channel, fields)``, ``setpoints(mcu, channel,
mode, values, fields=...)``, ``spec.name`` and ``plant`` (``params``, ``state``, ``fallen``).
A factory must be picklable (a module-level function or class) for the workers.

A factory may also carry ``factory.spec(robot)``: the robot file as read (``name``,
``plant.kind``, ``traffic_ms``), from which ``controllers.driven.driven_task`` picks the task (a
factory without it batches posture robots only). The biped task (``controllers.driven_biped``)
reads further: ``position_pairs()``, ``feet()``, ``layout.period_ns``, ``spec.plant.step_us``,
``spec.traffic_ms`` and on ``plant`` ``JOINTS``, ``joint_index``, ``stand_pose_rad``,
``trunk_tilt_rad``, ``set_trunk_force_n``.
"""
from __future__ import annotations

from typing import Callable

_factory: Callable | None = None


def register(factory: Callable) -> None:
    """Make ``factory`` the batched robot the driven plant builds (the bench calls this)."""
    global _factory
    if not callable(factory):
        raise TypeError(f"batched robot factory: expected a callable, got {factory!r}")
    _factory = factory


def registered() -> Callable:
    """The registered factory; a one-line error when none is."""
    if _factory is None:
        raise ValueError("plant driven: no batched robot is registered (importing hil registers the "
                         "bench's twin)")
    return _factory
