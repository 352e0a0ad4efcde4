"""The bench: clock and scheduler, the timed CAN bus and its python-can faces, robot wiring, the
Brain's python-can runtime, the experiments and the ``hil`` command. The only package that imports
python-can. The controllers and their evolution are the ``controllers`` package, which never
imports this one: importing ``hil`` registers the bench's batched twin there."""

from controllers import batched_robots as _batched_robots


def batched_twin(robot, n: int, seed: int, **kwargs):
    """The bench's batched twin of ``robot`` (``hil.robot.twin.Twin``): the robots the driven plant
    scores controllers on. Registered with ``controllers.batched_robots`` when ``hil`` is imported;
    the twin's kernels load when the first batch is built, not at ``import hil``."""
    from hil.robot.twin import Twin
    return Twin(robot, n, seed, **kwargs)


def _robot_spec(robot):
    """The robot file ``robot`` (a name or path) as ``hil.robot.spec.load_robot_spec`` reads it: what
    the driven plant's task choice (``controllers.driven.driven_task``) looks at."""
    from hil.robot.spec import load_robot_spec
    return load_robot_spec(robot)


batched_twin.spec = _robot_spec
_batched_robots.register(batched_twin)
