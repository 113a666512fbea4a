"""Best-fit 3D line by SVD (orthogonal distance).

Conventions: `point` is the centroid of the points (it lies on the fitted line);
`direction` is oriented along the order of the points (the projections onto it
increase with the row index, in the least-squares sense), so a guide traced with
increasing q1 gives a direction of increasing q1. `(u, v, direction)` is a
right-handed orthonormal basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import as_points, centred_svd, check_spread, frozen, lsq_covariance

__all__ = ["LineFit", "fit_line"]


@dataclass(frozen=True, eq=False)
class LineFit:
    """Result of `fit_line`.

    Attributes
    ----------
    point : (3,)
        Centroid of the points, on the line, mm.
    direction : (3,)
        Unit direction, oriented along the order of the points.
    u, v : (3,)
        Unit vectors perpendicular to the line, ``u × v = direction``.
    residuals : (n, 3)
        Perpendicular offset of each point from the line (point minus its foot), mm.
    rms : float
        ``sqrt(mean(|residual|²))``: RMS point-to-line distance, mm.
    cov : (4, 4)
        Covariance of (offset of the point along `u`, along `v` [mm], tilt of the
        direction about `u`, about `v` [rad]), scaled by ``s0² = Σ res² / (2n − 4)``
        (two residual components per point); NaN for n == 2.
    n_points : int
    """

    point: np.ndarray
    direction: np.ndarray
    u: np.ndarray
    v: np.ndarray
    residuals: np.ndarray
    rms: float
    cov: np.ndarray
    n_points: int

    def flipped(self) -> LineFit:
        """The same line with the direction reversed (`v` reversed too, to stay right-handed)."""
        sign = np.array([1.0, -1.0, 1.0, -1.0])
        return LineFit(
            point=self.point,
            direction=frozen(-self.direction),
            u=self.u,
            v=frozen(-self.v),
            residuals=self.residuals,
            rms=self.rms,
            cov=frozen(sign[:, None] * self.cov * sign[None, :]),
            n_points=self.n_points,
        )


def line_jacobian(t: np.ndarray) -> np.ndarray:
    """Jacobian of the line residuals at the solution.

    Residuals per point are the offset components ``(r·u, r·v)``; parameters are
    the point's offsets ``(a_u, a_v)`` and the direction's tilts ``(b_u, b_v)``
    (``d' ≈ d − b_u v + b_v u``), so ``r·u ≈ w_u − a_u − t b_v`` and
    ``r·v ≈ w_v − a_v + t b_u``.

    Parameters
    ----------
    t : (n,)
        Position of each point along the line, from the line's point, mm.

    Returns
    -------
    (2n, 4)
        Rows ``[r_0·u, …, r_{n−1}·u, r_0·v, …]`` over ``(a_u, a_v, b_u, b_v)``.
    """
    zero, one = np.zeros_like(t), np.ones_like(t)
    rows_u = np.column_stack([-one, zero, zero, -t])
    rows_v = np.column_stack([zero, -one, t, zero])
    return np.vstack([rows_u, rows_v])


def fit_line(points) -> LineFit:
    """Fit a 3D line to points by SVD, minimising the orthogonal distances.

    Parameters
    ----------
    points : (n, 3)
        n >= 2 finite points, not all coincident, mm, in traced order.

    Returns
    -------
    LineFit

    Raises
    ------
    FitError
        Fewer than 2 points, non-finite values, coincident points.
    """
    pts = as_points(points, min_points=2, feature="a line")
    centroid, centred, s, vt = centred_svd(pts)
    check_spread(pts, s, feature="a line", need_plane=False)
    direction, u = vt[0], vt[1]
    t = centred @ direction
    index = np.arange(len(pts)) - (len(pts) - 1) / 2.0
    if index @ t < 0:
        direction, t = -direction, -t
    v = np.cross(direction, u)
    res = centred - t[:, None] * direction
    flat = np.concatenate([res @ u, res @ v])
    cov = lsq_covariance(line_jacobian(t), flat)
    return LineFit(
        point=frozen(centroid),
        direction=frozen(direction),
        u=frozen(u),
        v=frozen(v),
        residuals=frozen(res),
        rms=float(np.sqrt(np.mean(np.sum(res**2, axis=1)))),
        cov=frozen(cov),
        n_points=len(pts),
    )
