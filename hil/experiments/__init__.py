"""Experiment procedures, one module each, that the CLI and the docs' tables call: ``hil run``'s
posture experiment, the reality gap, the reproduction tables."""
