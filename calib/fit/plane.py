"""Best-fit plane by SVD (orthogonal distance).

Conventions: `point` is the centroid of the points (it lies on the fitted plane);
`(u, v, normal)` is a right-handed orthonormal basis, `u` along the largest spread.
The normal's sign is whatever the SVD gives: signing it is the caller's business
(`PlaneFit.flipped`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import as_points, centred_svd, check_spread, frozen, lsq_covariance

__all__ = ["PlaneFit", "fit_plane"]


@dataclass(frozen=True, eq=False)
class PlaneFit:
    """Result of `fit_plane`.

    Attributes
    ----------
    point : (3,)
        Centroid of the points, on the plane, mm.
    normal : (3,)
        Unit normal.
    u, v : (3,)
        In-plane unit vectors, ``u × v = normal``; `u` along the largest spread.
    residuals : (n,)
        Signed distance of each point from the plane along `normal`, mm.
    rms : float
        ``sqrt(mean(residuals²))``, mm.
    cov : (3, 3)
        Covariance of (offset along `normal` [mm], tilt about `u` [rad], tilt about
        `v` [rad]) — right-hand-rule rotations of the normal — scaled by
        ``s0² = Σ res² / (n − 3)``; NaN for n == 3.
    n_points : int
    """

    point: np.ndarray
    normal: np.ndarray
    u: np.ndarray
    v: np.ndarray
    residuals: np.ndarray
    rms: float
    cov: np.ndarray
    n_points: int

    def flipped(self) -> PlaneFit:
        """The same plane with the normal reversed.

        `v` is reversed too, to keep ``u × v = normal``; the offset and the tilt
        about `v` change sign, so their covariance terms do.
        """
        sign = np.array([-1.0, 1.0, -1.0])
        return PlaneFit(
            point=self.point,
            normal=frozen(-self.normal),
            u=self.u,
            v=frozen(-self.v),
            residuals=frozen(-self.residuals),
            rms=self.rms,
            cov=frozen(sign[:, None] * self.cov * sign[None, :]),
            n_points=self.n_points,
        )


def plane_jacobian(centred: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Jacobian of the plane residuals at the solution.

    Residual ``r = (p − point − d n')·n'`` with ``n'`` the normal tilted by α about
    `u` (``n' ≈ n − α v``) and β about `v` (``n' ≈ n + β u``).

    Parameters
    ----------
    centred : (n, 3)
        Points minus the plane's point.
    u, v : (3,)

    Returns
    -------
    (n, 3) over (d, α, β)
    """
    return np.column_stack([-np.ones(len(centred)), -(centred @ v), centred @ u])


def fit_plane(points) -> PlaneFit:
    """Fit a plane to points by SVD, minimising the orthogonal distances.

    Parameters
    ----------
    points : (n, 3)
        n >= 3 finite, non-collinear points, mm.

    Returns
    -------
    PlaneFit

    Raises
    ------
    FitError
        Fewer than 3 points, non-finite values, coincident or collinear points.
    """
    pts = as_points(points, min_points=3, feature="a plane")
    centroid, centred, s, vt = centred_svd(pts)
    check_spread(pts, s, feature="a plane")
    u, normal = vt[0], vt[2]
    v = np.cross(normal, u)
    res = centred @ normal
    cov = lsq_covariance(plane_jacobian(centred, u, v), res)
    return PlaneFit(
        point=frozen(centroid),
        normal=frozen(normal),
        u=frozen(u),
        v=frozen(v),
        residuals=frozen(res),
        rms=float(np.sqrt(np.mean(res**2))),
        cov=frozen(cov),
        n_points=len(pts),
    )
