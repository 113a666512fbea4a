"""Robust starts for a circle fit: circles through three points, the least-median one, and
that one refined with a soft-L1 loss, so that a gross error cannot pull the first estimate
that the shots are judged by (:mod:`calib.fit.robust`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .circle import chart_normal, circle_jacobian, circle_residuals, tangent_basis

__all__ = ["Circumcircle", "circumcircle", "least_median_circle", "robust_circle_start"]


@dataclass(frozen=True, eq=False)
class Circumcircle:
    """The circle through three points (:func:`circumcircle`): ``centre``, unit ``normal``
    (the sign of (b − a) × (c − a)), ``radius``; enough for :func:`circle_residuals`."""

    centre: np.ndarray
    normal: np.ndarray
    radius: float


def circumcircle(a, b, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circles through three points each, batched: ``(centre (…, 3), normal (…, 3), radius (…,))``.

    Closed form; collinear triples give non-finite values (the caller skips them).
    """
    a, b, c = (np.asarray(p, dtype=np.float64) for p in (a, b, c))
    u, v = b - a, c - a
    n = np.cross(u, v)
    n2 = np.sum(n**2, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = (
            np.sum(u**2, axis=-1, keepdims=True) * np.cross(v, n)
            + np.sum(v**2, axis=-1, keepdims=True) * np.cross(n, u)
        ) / (2.0 * n2)
        normal = n / np.sqrt(n2)
    return a + p, normal, np.linalg.norm(p, axis=-1)


def least_median_circle(points, subsets: int = 500, seed: int = 0) -> Circumcircle | None:
    """A robust start for a circle fit: of ``subsets`` circles through three of the points
    (drawn with a fixed seed, so reproducible), the one whose median squared distance to all
    points is least. A least-squares circle over a short arc (a joint seen turning 20°) can be
    pulled so far by one gross error that the fit diverges or the arc it sees shrinks; this one
    cannot, unless half the points are bad. None for fewer than 3 points."""
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n < 3:
        return None
    rng = np.random.default_rng(seed)
    # well-spread triples: one point from each third of the traced order
    thirds = np.array_split(np.arange(n), 3)
    idx = np.stack([rng.choice(t, subsets) for t in thirds], axis=1)
    centroid = pts.mean(axis=0)
    x = pts - centroid
    centre, normal, radius = circumcircle(x[idx[:, 0]], x[idx[:, 1]], x[idx[:, 2]])
    ok = np.isfinite(radius) & np.all(np.isfinite(centre), axis=1)
    if not ok.any():
        return None
    centre, normal, radius = centre[ok], normal[ok], radius[ok]
    y = x[None, :, :] - centre[:, None, :]  # (s, n, 3)
    z = np.einsum("snk,sk->sn", y, normal)
    rho = np.linalg.norm(y - z[..., None] * normal[:, None, :], axis=2)
    cost = np.median((rho - radius[:, None]) ** 2 + z**2, axis=1)
    k = int(np.argmin(cost))
    return Circumcircle(centre[k] + centroid, normal[k], float(radius[k]))


def robust_circle_start(points, floor: float, subsets: int = 500) -> Circumcircle | None:
    """A robust circle to judge the points by before any least-squares fit.

    :func:`least_median_circle` first (it cannot be pulled by a gross error, but three points
    on a short arc leave its ends millimetres off), then the circle refined with a soft-L1 loss
    (``f_scale`` three times the points' robust scale, at least ``floor``): every good point at
    full weight, a gross error at almost none. None when no start can be had.
    """
    pts = np.asarray(points, dtype=np.float64)
    start = least_median_circle(pts, subsets)
    if start is None:
        return None
    centroid = pts.mean(axis=0)
    x = pts - centroid
    r0 = circle_residuals(x, start.centre - centroid, start.normal, start.radius)
    f_scale = 3.0 * max(floor, 1.4826 * float(np.median(np.linalg.norm(r0, axis=1))) / np.sqrt(2.0))
    n0 = start.normal
    e1, e2 = tangent_basis(n0)

    def fun(p):
        n, _ = chart_normal(n0, e1, e2, p[3], p[4])
        return circle_residuals(x, p[:3], n, p[5]).ravel()

    def jac(p):
        n, dn = chart_normal(n0, e1, e2, p[3], p[4])
        return circle_jacobian(x, p[:3], n, dn)

    p0 = np.concatenate([start.centre - centroid, [0.0, 0.0, start.radius]])
    try:
        sol = least_squares(
            fun, p0, jac=jac, method="trf", loss="soft_l1", f_scale=f_scale, x_scale="jac", max_nfev=200
        )
    except (ValueError, np.linalg.LinAlgError):
        return start
    if not np.all(np.isfinite(sol.x)) or not sol.x[5] > 0:
        return start
    n, _ = chart_normal(n0, e1, e2, sol.x[3], sol.x[4])
    return Circumcircle(sol.x[:3] + centroid, n, float(sol.x[5]))
