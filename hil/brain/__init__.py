"""The Brain: neural posture controllers, their genomes, the GA that evolves them, evaluation."""
