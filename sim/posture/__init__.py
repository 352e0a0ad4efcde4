"""The paper's one-leg posture model (Wahde, Pettersson et al. 2002, §3.1, eq. 1-6), batched.

    from sim.posture import PostureParams, PosturePlant
    plant = PosturePlant(PostureParams(), n=1000, seed=1)   # starts at rest at 10 deg about y
    plant.step(torques_nm)            # (n, 2) ankle torques (tau_x, tau_y), Nm; advances dt_s
    plant.corner_forces_n             # (n, 4) N, corners counter-clockwise from (+x, +y)
    plant.leg_angles_rad              # (n, 2) absolute, from vertical: about x (a), about y (b)
    plant.foot_z_m, plant.fallen, plant.t_s

Conventions: x along the foot (0.3 m), y across it (0.1 m), z up. Leg direction
u = Rx(a) Ry(b) e_z = (sin b, -sin a cos b, cos a cos b): b > 0 leans the leg toward +x, a > 0
toward -y. Positive tau_y drives b up; holding b = 10 deg needs tau_y = -m g L sin 10 deg = -6.81 Nm.
Corners (x, y): 0 (+l/2, +w/2), 1 (-l/2, +w/2), 2 (-l/2, -w/2), 3 (+l/2, -w/2).

State (n, 10) float64: z, phi, theta, a, b, dz, dphi, dtheta, da, db (see sim.posture.dynamics).
For fused njit loops: sim.posture.kernel.posture_step_inplace(state, torques_nm, perturbation,
kernel_params, t_s, fallen, forces_out) with kernel_params = PostureParams().kernel_params.
The derivation: docs/posture_model.md.
"""

from sim.posture.params import PostureParams
from sim.posture.plant import PosturePlant

__all__ = ["PostureParams", "PosturePlant", "posture_step_inplace"]


def __getattr__(name):
    # The numba kernel is imported on first use, so `import sim.posture` does not pay for numba.
    if name == "posture_step_inplace":
        from sim.posture.kernel import posture_step_inplace

        return posture_step_inplace
    raise AttributeError(f"module 'sim.posture' has no attribute {name!r}")
