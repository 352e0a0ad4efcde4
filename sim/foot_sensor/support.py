"""Centre of pressure and the ZMP support-polygon check from a foot's corner forces.

For a flat foot on flat ground with vertical contact forces only, the zero-moment point equals the
centre of pressure (Vukobratovic & Borovac, "Zero-moment point -- thirty five years of its life",
Int. J. Humanoid Robotics 1(1), 2004). The ZMP criterion: the gait is dynamically balanced while the
ZMP lies inside the support polygon (the convex hull of the contact points).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._validate import as_finite_array, require_non_negative, require_positive


@dataclass(frozen=True)
class FootGeometryParams:
    """Rectangular foot with one force sensor at each corner, in the foot frame (x forward, y left).

    Defaults: the posture model's foot plate, 0.3 m x 0.1 m (paper §3.1), centred on the ankle.
    Corner order matches ``sim.posture``'s ``corner_forces_n`` columns: counter-clockwise from
    (+x, +y) -- 0 front-left (+l/2, +w/2), 1 rear-left (-l/2, +w/2), 2 rear-right (-l/2, -w/2),
    3 front-right (+l/2, -w/2). The polygon code itself takes any order.
    """

    length_m: float = 0.3
    width_m: float = 0.1
    centre_x_m: float = 0.0
    centre_y_m: float = 0.0
    # Corners with less force than this count as out of contact for the support polygon.
    contact_threshold_n: float = 1e-6

    def __post_init__(self) -> None:
        require_positive("length_m", self.length_m)
        require_positive("width_m", self.width_m)
        require_non_negative("contact_threshold_n", self.contact_threshold_n)

    @property
    def corner_positions_m(self) -> np.ndarray:
        """(4, 2) corner positions, counter-clockwise from (+x, +y) as in ``sim.posture``."""
        hx, hy = self.length_m / 2, self.width_m / 2
        cx, cy = self.centre_x_m, self.centre_y_m
        return np.array([[cx + hx, cy + hy], [cx - hx, cy + hy], [cx - hx, cy - hy], [cx + hx, cy - hy]])


def centre_of_pressure(corner_forces_n, params: FootGeometryParams = FootGeometryParams()) -> tuple[np.ndarray, np.ndarray]:
    """CoP (n, 2) in metres and total vertical force (n,) from corner forces (n, 4).

    CoP = sum(F_k p_k) / sum(F_k); NaN where the total force is not positive (foot in the air).
    """
    f = as_finite_array("corner_forces_n", corner_forces_n, last_dim=4)
    total = f.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = (f @ params.corner_positions_m) / total[:, None]
    cop[total <= 0] = np.nan
    return cop, total


def foot_wrench(corner_forces_n, params: FootGeometryParams = FootGeometryParams()) -> np.ndarray:
    """(n, 3) Fz_N, Mx_Nm, My_Nm about the foot frame origin: Fz = sum F, Mx = sum y F, My = -sum x F.

    The same convention as the cylinder sensor and robot.dbc's Foot_Wrench messages.
    """
    f = as_finite_array("corner_forces_n", corner_forces_n, last_dim=4)
    p = params.corner_positions_m
    return np.stack([f.sum(axis=1), f @ p[:, 1], -(f @ p[:, 0])], axis=1)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of a few 2-D points."""
    pts = sorted(set(map(tuple, points)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _prepared_polygon(polygon_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Hull vertices and inward unit edge normals (None for a point or segment)."""
    hull = _convex_hull(np.asarray(polygon_xy, dtype=float))
    if len(hull) <= 2:
        return hull, None
    edges = np.roll(hull, -1, axis=0) - hull  # ccw edges
    normals_in = np.stack([-edges[:, 1], edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1)[:, None]
    return hull, normals_in


def _margin(pts: np.ndarray, hull: np.ndarray, normals_in: np.ndarray | None) -> np.ndarray:
    if len(hull) == 0:
        return np.full(len(pts), -np.inf)
    if len(hull) == 1:
        return -np.linalg.norm(pts - hull[0], axis=1)
    if normals_in is None:  # segment
        a, b = hull
        ab = b - a
        t = np.clip(((pts - a) @ ab) / (ab @ ab), 0.0, 1.0)
        return -np.linalg.norm(pts - (a + t[:, None] * ab), axis=1)
    return np.einsum("nkd,kd->nk", pts[:, None, :] - hull[None, :, :], normals_in).min(axis=1)


def polygon_margin_m(points_xy, polygon_xy) -> np.ndarray:
    """Signed margin of points (n, 2) to a convex polygon: min over edges of the distance to the edge line.

    Positive inside (the distance to the nearest edge), zero on the boundary, negative outside. A
    polygon of one or two points (point or segment contact) has no interior: the margin is minus the
    distance to it.
    """
    pts = as_finite_array("points_xy", points_xy, last_dim=2)
    return _margin(pts, *_prepared_polygon(polygon_xy))


@lru_cache(maxsize=256)
def _contact_polygon(params: "FootGeometryParams", mask_bits: int) -> tuple[np.ndarray, np.ndarray | None]:
    mask = (mask_bits >> np.arange(4)) & 1 == 1
    return _prepared_polygon(params.corner_positions_m[mask])


@dataclass(frozen=True, eq=False)
class SupportCheck:
    cop_m: np.ndarray  # (n, 2); NaN when the foot carries no load
    total_force_n: np.ndarray  # (n,)
    margin_m: np.ndarray  # (n,) signed distance of the ZMP to the support polygon; -inf when no contact
    contacts: np.ndarray  # (n, 4) bool, corners in contact
    stable: np.ndarray  # (n,) bool, ZMP strictly inside the support polygon by more than min_margin_m


def zmp_support_check(
    corner_forces_n,
    params: FootGeometryParams = FootGeometryParams(),
    zmp_xy_m=None,
    min_margin_m: float = 0.0,
) -> SupportCheck:
    """The ZMP criterion per row of corner forces (n, 4).

    The support polygon is the convex hull of the corners in contact (force above
    ``params.contact_threshold_n``). The ZMP defaults to the measured CoP; pass ``zmp_xy_m`` (n, 2) to
    check a computed ZMP (e.g. from the body's dynamics) against the same polygon. ``stable`` means
    margin > ``min_margin_m``: a ZMP on the edge means the foot is about to rotate about that edge.
    """
    require_non_negative("min_margin_m", min_margin_m)
    cop, total = centre_of_pressure(corner_forces_n, params)
    forces = np.atleast_2d(np.asarray(corner_forces_n, dtype=float))
    contacts = forces > params.contact_threshold_n
    zmp = cop if zmp_xy_m is None else as_finite_array("zmp_xy_m", zmp_xy_m, last_dim=2)
    if zmp.shape[0] != forces.shape[0]:
        raise ValueError(f"zmp_xy_m must have {forces.shape[0]} rows, got {zmp.shape[0]}")
    margin = np.full(forces.shape[0], -np.inf)
    # Few distinct contact patterns (16 at most): one vectorised evaluation per pattern, hulls cached.
    keys = contacts @ (1 << np.arange(4))
    valid = ~np.isnan(zmp).any(axis=1)
    for key in np.unique(keys):
        if key == 0:
            continue
        ok = (keys == key) & valid
        if ok.any():
            margin[ok] = _margin(zmp[ok], *_contact_polygon(params, int(key)))
    return SupportCheck(cop_m=cop, total_force_n=total, margin_m=margin, contacts=contacts, stable=margin > min_margin_m)
