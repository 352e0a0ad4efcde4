"""The bench: clock and scheduler, the timed CAN bus and its python-can faces, robot wiring,
the Brain, evolution and the ``hil`` command. The only package that imports python-can."""
