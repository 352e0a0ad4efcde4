"""Robot plants: the paper's posture model, the strain-gauge foot sensor, the 15-DOF MuJoCo biped."""
