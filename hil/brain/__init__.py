"""The Brain's python-can runtime: the posture controller (``controllers``) on any CAN bus."""
