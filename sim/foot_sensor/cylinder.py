"""The paper's foot force/torque sensor (§3.2): an aluminium cylinder with three strain gauges at 120°.

Conventions (docs/foot_sensor.md): the load ``(Fz, Mx, My)`` is the ground reaction on the foot,
transmitted through the cylinder, in the force-plate convention: Fz > 0 pushes up on the foot
(compresses the cylinder), and a vertical force Fz acting at (x, y) relative to the cylinder axis gives
Mx = y * Fz, My = -x * Fz. Gauge i sits on the surface at angle theta_i from the x-axis (paper Fig. 5:
"numbering ... from the x-axis 1, 2 and 3, with 120 degrees relative angular displacement"). A gauge
reading ``delta_i`` is the *compressive* strain (bridge wired so compression reads positive); with
that convention the paper's eq. 10 has exactly the right signs.

Beam theory (Euler-Bernoulli, e.g. Gere & Goodno, Mechanics of Materials, ch. 5 and 11), stress on
the surface at (x_i, y_i) = r (cos theta_i, sin theta_i) under an eccentric vertical load:
    sigma_i = -Fz/A + (My x_i - Mx y_i) / I,      A = pi r^2,  I = pi r^4 / 4,
and delta_i = -sigma_i / E. Inverting for three gauges 120° apart (sum cos = sum sin = 0,
sum cos^2 = sum sin^2 = 3/2):
    Fz = E A   * (1/3) * sum delta_i
    Mx = E A/6 * sum  r sin(theta_i) delta_i
    My = E A/6 * sum -r cos(theta_i) delta_i
which is eq. 10 with its single "scale factor E" made explicit per row: E A for the force row and
E * 2I/(3 r^2) = E A / 6 for the torque rows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._validate import as_finite_array, require_finite, require_positive
from .bridge import BridgeChainParams, bridge_v_from_counts, counts_from_bridge_v, quarter_bridge_v

NOMINAL_GAUGE_ANGLES_DEG = (0.0, 120.0, 240.0)  # paper §3.2 and Fig. 5


@dataclass(frozen=True)
class CylinderSensorParams:
    """Geometry, material, gauge placement and electronics of one cylinder sensor.

    The defaults are an ideal sensor (gauges exactly at 0/120/240°, equal gauge factors, balanced
    bridges). ``as_built()`` returns a sensor with the kind of errors that make the analytic T of
    eq. 10 imperfect and least-squares calibration worthwhile (paper §3.2).
    """

    # "a small cylindrical body, approximately 20 mm in diameter" (paper §3.2): r = 10 mm.
    radius_m: float = 0.010
    # Aluminium alloys: E ~ 69-70 GPa (Gere & Goodno, Mechanics of Materials, App. I, 6061-T6 70 GPa).
    youngs_modulus_pa: float = 70e9
    gauge_angle_error_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Actual gauge factor of each gauge relative to the chain's nominal one.
    gauge_factor_ratio: tuple[float, float, float] = (1.0, 1.0, 1.0)
    # Residual bridge imbalance after trimming (completion-resistor tolerance), at the bridge output.
    bridge_offset_v: tuple[float, float, float] = (0.0, 0.0, 0.0)
    chain: BridgeChainParams = field(default_factory=BridgeChainParams)

    def __post_init__(self) -> None:
        require_positive("radius_m", self.radius_m)
        require_positive("youngs_modulus_pa", self.youngs_modulus_pa)
        for name in ("gauge_angle_error_deg", "gauge_factor_ratio", "bridge_offset_v"):
            value = getattr(self, name)
            if len(value) != 3:
                raise ValueError(f"{name} must have 3 entries (one per gauge), got {len(value)}")
            for v in value:
                require_finite(name, v)
        for v in self.gauge_factor_ratio:
            require_positive("gauge_factor_ratio", v)
        if not isinstance(self.chain, BridgeChainParams):
            raise ValueError(f"chain must be a BridgeChainParams, got {type(self.chain).__name__}")

    @classmethod
    def as_built(cls, **overrides) -> "CylinderSensorParams":
        """An illustrative imperfect sensor: ±2° gauge placement, ±3 % gauge factor, bridge offsets.

        Figures are assumptions of the kind a hand-glued prototype has (gauge alignment by eye, gauge
        factor tolerance of a few per cent as on gauge data sheets, 1 % resistor bridge completion).
        """
        values = dict(
            gauge_angle_error_deg=(0.0, 2.0, -1.5),
            gauge_factor_ratio=(1.0, 1.03, 0.98),
            bridge_offset_v=(0.4e-3, -0.6e-3, 0.2e-3),
        )
        values.update(overrides)
        return cls(**values)

    @property
    def area_m2(self) -> float:
        return math.pi * self.radius_m**2

    @property
    def second_moment_m4(self) -> float:
        return math.pi * self.radius_m**4 / 4.0

    @property
    def nominal_gauge_angles_rad(self) -> np.ndarray:
        return np.deg2rad(NOMINAL_GAUGE_ANGLES_DEG)

    @property
    def actual_gauge_angles_rad(self) -> np.ndarray:
        return np.deg2rad(np.add(NOMINAL_GAUGE_ANGLES_DEG, self.gauge_angle_error_deg))

    @property
    def force_row_scale_n(self) -> float:
        """E A: newtons per unit mean axial strain (eq. 10 first row's scale)."""
        return self.youngs_modulus_pa * self.area_m2

    @property
    def moment_row_scale_n_per_m(self) -> float:
        """E * 2I/(3 r^2) = E A / 6: eq. 10 torque rows' scale (multiplies r * strain -> N m)."""
        return self.youngs_modulus_pa * 2.0 * self.second_moment_m4 / (3.0 * self.radius_m**2)


def eq10_shape_matrix(radius_m: float) -> np.ndarray:
    """Eq. 10's matrix without its scale factor E."""
    r = radius_m
    return np.array(
        [
            [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
            [0.0, r * math.sin(2 * math.pi / 3), r * math.sin(4 * math.pi / 3)],
            [-r, r * math.sin(math.pi / 6), r * math.sin(math.pi / 6)],
        ]
    )


def analytic_transform_strain(params: CylinderSensorParams) -> np.ndarray:
    """T (3x3) with M = T delta for compressive strains delta (eq. 9-10, nominal geometry)."""
    scale = np.array([params.force_row_scale_n, params.moment_row_scale_n_per_m, params.moment_row_scale_n_per_m])
    return scale[:, None] * eq10_shape_matrix(params.radius_m)


def compressive_strains(loads, params: CylinderSensorParams) -> np.ndarray:
    """Compressive surface strain at each (actual) gauge position, shape (n, 3), for loads (n, 3).

    ``loads`` columns: Fz_N, Mx_Nm, My_Nm (conventions in the module docstring).
    """
    loads = as_finite_array("loads", loads, last_dim=3)
    theta = params.actual_gauge_angles_rad
    x = params.radius_m * np.cos(theta)
    y = params.radius_m * np.sin(theta)
    fz, mx, my = loads[:, 0:1], loads[:, 1:2], loads[:, 2:3]
    sigma = -fz / params.area_m2 + (my * x - mx * y) / params.second_moment_m4
    return -sigma / params.youngs_modulus_pa


def sensor_counts(loads, params: CylinderSensorParams, rng: np.random.Generator | None = None) -> np.ndarray:
    """ADC counts (n, 3) int64 of the three gauge channels for loads (n, 3): the full physical chain."""
    delta = compressive_strains(loads, params)
    gf = params.chain.gauge_factor * np.asarray(params.gauge_factor_ratio)
    v = quarter_bridge_v(delta, params.chain, gauge_factor=gf)
    return counts_from_bridge_v(v, params.chain, rng, offset_v=np.asarray(params.bridge_offset_v))


def nominal_strain_from_counts(counts, params: CylinderSensorParams) -> np.ndarray:
    """Compressive strain implied by counts through the nominal chain (no offsets, nominal GF)."""
    return bridge_v_from_counts(counts, params.chain) / params.chain.bridge_v_per_strain
