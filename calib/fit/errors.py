"""`FitError` and the input checks and covariance shared by every fit.

Conventions: lengths in mm, angles in radians inside functions. Points are
`(n, 3)` float arrays. Every check raises `FitError` with a message saying what
was expected, so that a bad session fails loudly at ingest instead of producing
a plausible-looking but meaningless parameter.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FitError"]

# Relative tolerances of the degeneracy checks. COINCIDENT is relative to the
# magnitude of the coordinates: at a 5 m offset the rounding of the input alone is
# ~1e-12 mm, so anything below ~1e-12 * |p| is indistinguishable from one point.
# COLLINEAR is relative to the largest spread: a ratio of 1e-9 (1 nm off a 1 m
# line) is far below any measurable feature and far above rounding (~1e-15).
COINCIDENT_RTOL = 1e-12
COLLINEAR_RTOL = 1e-9


class FitError(ValueError):
    """Degenerate or invalid input to a geometric fit."""


def as_points(points, *, min_points: int, feature: str, name: str = "points", unit: str = "points") -> np.ndarray:
    """Validate and convert a point array.

    Parameters
    ----------
    points : (n, 3) array_like
        Input points, mm.
    min_points : int
        Minimum number of points the fit needs.
    feature : str
        Feature name used in messages, e.g. ``"a circle"``.
    name : str
        Argument name used in messages.
    unit : str
        What is counted in the too-few message (``"points"``, ``"point pairs"``).

    Returns
    -------
    (n, 3) ndarray of float64
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise FitError(f"{name} must be a numeric (n, 3) array: {exc}") from exc
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise FitError(f"{name} must have shape (n, 3), got {arr.shape}")
    if arr.shape[0] < min_points:
        raise FitError(f"need at least {min_points} {unit} for {feature}, got {arr.shape[0]}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        raise FitError(f"{name} must be finite; NaN or inf in rows {bad[:10].tolist()}{' …' if bad.size > 10 else ''}")
    return arr


def centred_svd(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, centred points and their SVD.

    Centring first is what makes the fits exact at a 5 m offset: the SVD then sees
    only the spread (~100 mm), not the offset (~5000 mm) squared into it.

    Parameters
    ----------
    points : (n, 3)

    Returns
    -------
    centroid : (3,)
    centred : (n, 3)
    s : (3,)
        Singular values, descending (zero-padded when n < 3).
    vt : (3, 3)
        Rows are the right singular vectors.
    """
    centroid = points.mean(axis=0)
    centred = points - centroid
    # Zero rows leave the right singular vectors unchanged and always give a full
    # (3, 3) basis, without the (n, n) U that full_matrices=True would build.
    padded = centred if len(centred) >= 3 else np.vstack([centred, np.zeros((3 - len(centred), 3))])
    _, s, vt = np.linalg.svd(padded, full_matrices=False)
    return centroid, centred, s, vt


def check_spread(
    points: np.ndarray, s: np.ndarray, *, feature: str, name: str = "points", need_plane: bool = True
) -> None:
    """Refuse coincident (and, if `need_plane`, collinear) points.

    Parameters
    ----------
    points : (n, 3)
        The raw points (their magnitude sets the coincidence scale).
    s : (3,)
        Singular values of the centred points, descending.
    feature, name : str
        Used in messages.
    need_plane : bool
        Whether the feature needs three non-collinear points.
    """
    n = len(points)
    scale = float(np.max(np.abs(points)))
    if s[0] <= COINCIDENT_RTOL * scale * np.sqrt(n):
        raise FitError(f"all {n} {name} coincide; {feature} needs points that are spread out")
    if need_plane and s[1] <= COLLINEAR_RTOL * s[0]:
        raise FitError(f"{name} are collinear; {feature} needs at least 3 non-collinear points")


def lsq_covariance(jac: np.ndarray, residuals: np.ndarray) -> np.ndarray:
    """A-posteriori covariance ``s0² (JᵀJ)⁻¹`` of a least-squares solution.

    Parameters
    ----------
    jac : (m, p)
        Jacobian of the residuals with respect to the parameters, at the solution.
    residuals : (m,)
        Residuals at the solution.

    Returns
    -------
    (p, p) ndarray
        ``s0² (JᵀJ)⁻¹`` with ``s0² = Σ res² / (m − p)``; all NaN when m == p
        (an exact fit says nothing about the noise).
    """
    m, p = jac.shape
    # (JᵀJ)⁻¹ = V S⁻² Vᵀ from the SVD of J avoids squaring J's condition number.
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    if sv[-1] <= np.finfo(float).eps * max(m, p) * sv[0]:
        raise FitError("the fit's Jacobian is rank-deficient: the parameters are not determined by the points")
    dof = m - p
    s0_sq = float(residuals @ residuals) / dof if dof > 0 else np.nan
    w = vt / sv[:, None]
    return s0_sq * (w.T @ w)


def frozen(a: np.ndarray) -> np.ndarray:
    """Return `a` as a read-only float array (results are frozen all the way down)."""
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a
