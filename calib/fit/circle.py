"""Best-fit 3D circle: algebraic start, then orthogonal-distance Levenberg–Marquardt.

Model: a circle is (centre c (3,), unit normal n (3,), radius r). For a point p,
with ``y = p − c``, ``z = y·n`` and ``w = y − z n``, the two residuals are
``(|w| − r, z)``: the in-plane radial distance from the circle and the
out-of-plane distance. Their squares sum to the squared distance of p from the
circle, so the fit is the orthogonal-distance (geometric) fit.

The normal has two free parameters: tilts (a, b) in a chart about the current
estimate n₀ with tangent basis (e₁, e₂), ``n(a, b) = unit(n₀ + a e₁ + b e₂)``;
a and b are tangents of tilt angles (toward e₁, e₂), equal to the angles to first
order, which is all the covariance sees. Six parameters: (c, a, b, r).

Sign of the normal: right-handed with the order of the points, i.e. the net
signed angle swept from point to point about n is positive. A path traced out and
back (net sweep ~0) has an ill-defined sign.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .errors import FitError, as_points, centred_svd, check_spread, frozen, lsq_covariance

__all__ = ["CircleFit", "Circumcircle", "circumcircle", "fit_circle", "least_median_circle", "robust_circle_start"]

_LM_TOL = 1e-12
_POLISH_STEPS = 50
_POLISH_RTOL = 1e-12


@dataclass(frozen=True, eq=False)
class CircleFit:
    """Result of `fit_circle`.

    Attributes
    ----------
    centre : (3,)
        Centre, mm.
    normal : (3,)
        Unit normal, right-handed with the order of the points.
    radius : float
        mm.
    residuals : (n, 2)
        Per point (in-plane radial distance − radius, out-of-plane distance along
        `normal`), mm.
    rms : float
        ``sqrt(mean(radial² + axial²))``: RMS point-to-circle distance, mm.
    cov : (7, 7)
        Covariance over (centre xyz [mm], normal xyz [1], radius [mm]):
        ``M C₆ Mᵀ`` with ``C₆ = s0² (JᵀJ)⁻¹`` over (centre, tilt a, tilt b, radius),
        ``s0² = Σ res² / (2n − 6)`` and ``M = diag(I₃, [e₁ e₂], 1)`` the tangent-space
        Jacobian of the normal, so the normal block is rank 2. NaN for n == 3.
    arc_deg : float
        Angular span covered by the points about the centre, degrees
        (360 − the largest gap between the sorted point angles).
    n_points : int
    """

    centre: np.ndarray
    normal: np.ndarray
    radius: float
    residuals: np.ndarray
    rms: float
    cov: np.ndarray
    arc_deg: float
    n_points: int


def tangent_basis(normal: np.ndarray, hint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (e₁, e₂) with ``e₁ × e₂ = normal``.

    Parameters
    ----------
    normal : (3,)
        Unit vector.
    hint : (3,), optional
        Preferred direction of e₁ (projected onto the tangent plane); keeps the
        chart continuous across re-centring.
    """
    if hint is None or np.linalg.norm(hint - (hint @ normal) * normal) < 0.5:
        hint = np.eye(3)[np.argmin(np.abs(normal))]
    e1 = hint - (hint @ normal) * normal
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def taubin_circle_2d(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic circle fit in 2D (Taubin, SVD form after Chernov).

    Taubin's normalisation makes it nearly unbiased on short arcs, where Kåsa's
    fit shrinks the radius.

    Parameters
    ----------
    xy : (n, 2)
        n >= 3 non-collinear points.

    Returns
    -------
    centre : (2,)
    radius : float
    """
    mean = xy.mean(axis=0)
    x = xy - mean
    z = np.sum(x**2, axis=1)
    z_mean = z.mean()
    z0 = (z - z_mean) / (2.0 * np.sqrt(z_mean))
    _, _, vt = np.linalg.svd(np.column_stack([z0, x]), full_matrices=False)
    a = vt[-1]
    a0 = a[0] / (2.0 * np.sqrt(z_mean))
    if abs(a0) <= 1e-300:
        raise FitError("points are collinear; a circle needs at least 3 non-collinear points")
    a3 = -z_mean * a0
    centre = mean - a[1:] / (2.0 * a0)
    radius = np.sqrt(a[1] ** 2 + a[2] ** 2 - 4.0 * a0 * a3) / (2.0 * abs(a0))
    return centre, float(radius)


def _chart_normal(n0, e1, e2, a, b):
    """Normal and its derivatives (3,), (3, 2) in the chart about n0."""
    m = n0 + a * e1 + b * e2
    s = np.linalg.norm(m)
    n = m / s
    dn = np.column_stack([e1 - n * (n @ e1), e2 - n * (n @ e2)]) / s
    return n, dn


def circle_residuals(centred: np.ndarray, centre: np.ndarray, normal: np.ndarray, radius: float) -> np.ndarray:
    """Residuals of points from a circle.

    Parameters
    ----------
    centred : (n, 3)
    centre, normal : (3,)
    radius : float

    Returns
    -------
    (n, 2)
        (radial distance − radius, out-of-plane distance).
    """
    y = centred - centre
    z = y @ normal
    rho = np.linalg.norm(y - z[:, None] * normal, axis=1)
    return np.column_stack([rho - radius, z])


def circle_jacobian(centred: np.ndarray, centre: np.ndarray, normal: np.ndarray, dnormal: np.ndarray) -> np.ndarray:
    """Jacobian of `circle_residuals` (flattened per point) over (c, a, b, r).

    ``∂ρ/∂c = −e_ρ``, ``∂ρ/∂n = −z e_ρ``, ``∂z/∂c = −n``, ``∂z/∂n = y``, each
    normal derivative taken through `dnormal` (tangent vectors, so the parts along
    n drop out).

    Parameters
    ----------
    centred : (n, 3)
    centre, normal : (3,)
    dnormal : (3, 2)
        Derivative of the normal with respect to the two tilts.

    Returns
    -------
    (2n, 6)
        Rows ``[radial_0, axial_0, radial_1, …]``.
    """
    y = centred - centre
    z = y @ normal
    w = y - z[:, None] * normal
    rho = np.linalg.norm(w, axis=1)
    # A point on the axis has no radial direction; its radial residual is flat in c.
    e_rho = np.divide(w, rho[:, None], out=np.zeros_like(w), where=rho[:, None] > 0)
    n = len(y)
    jac = np.empty((n, 2, 6))
    jac[:, 0, :3] = -e_rho
    jac[:, 0, 3:5] = -(z[:, None] * e_rho) @ dnormal
    jac[:, 0, 5] = -1.0
    jac[:, 1, :3] = -normal
    jac[:, 1, 3:5] = y @ dnormal
    jac[:, 1, 5] = 0.0
    return jac.reshape(2 * n, 6)


def point_angles(centred: np.ndarray, centre: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Angle of each point about the centre in the (e₁, e₂) plane, radians, (n,)."""
    y = centred - centre
    return np.arctan2(y @ e2, y @ e1)


def arc_span_deg(angles: np.ndarray) -> float:
    """Angular span covered by angles (radians, any order): 360° − the largest gap, degrees."""
    a = np.sort(np.mod(angles, 2.0 * np.pi))
    gaps = np.append(np.diff(a), a[0] + 2.0 * np.pi - a[-1])
    return float(np.degrees(2.0 * np.pi - gaps.max()))


def net_sweep(angles: np.ndarray) -> float:
    """Net signed angle swept from point to point (steps wrapped to (−π, π]), radians."""
    steps = np.diff(angles)
    return float(np.sum(np.angle(np.exp(1j * steps))))


def _levenberg_marquardt(centred, centre, normal, radius, e1, e2):
    """LM on (c, a, b, r) in the chart about `normal`; returns (centre, normal, radius)."""

    def fun(x):
        n, _ = _chart_normal(normal, e1, e2, x[3], x[4])
        return circle_residuals(centred, x[:3], n, x[5]).ravel()

    def jac(x):
        n, dn = _chart_normal(normal, e1, e2, x[3], x[4])
        return circle_jacobian(centred, x[:3], n, dn)

    x0 = np.concatenate([centre, [0.0, 0.0, radius]])
    sol = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", ftol=_LM_TOL, xtol=_LM_TOL, gtol=_LM_TOL)
    if sol.status <= 0 or not np.all(np.isfinite(sol.x)):
        raise FitError(f"circle refinement did not converge: {sol.message}")
    n, _ = _chart_normal(normal, e1, e2, sol.x[3], sol.x[4])
    return sol.x[:3], n, float(sol.x[5])


def _gauss_newton_polish(centred, centre, normal, radius, e1):
    """Gauss–Newton steps, each in a chart re-centred on the current normal.

    LM stops on cost-based criteria, which cannot see parameter errors below
    ~sqrt(eps) (the cost is flat at the minimum); the steps can. Near the minimum
    GN contracts the error by ~(residual / radius) per step, so two or three steps
    reach rounding level.
    """
    start = (centre, normal, radius, e1)
    cost0 = _cost(centred, centre, normal, radius)
    for _ in range(_POLISH_STEPS):
        e1, e2 = tangent_basis(normal, e1)
        dn = np.column_stack([e1, e2])
        res = circle_residuals(centred, centre, normal, radius).ravel()
        step = np.linalg.lstsq(circle_jacobian(centred, centre, normal, dn), -res, rcond=None)[0]
        centre = centre + step[:3]
        normal, _ = _chart_normal(normal, e1, e2, step[3], step[4])
        radius = radius + float(step[5])
        if (
            max(np.abs(step[:3]).max(), abs(step[5])) <= _POLISH_RTOL * radius
            and np.abs(step[3:5]).max() <= _POLISH_RTOL
        ):
            break
    # GN has no step control: on a large-residual problem it could wander off, and
    # then LM's answer (a true local minimum to ~sqrt(eps)) is the better one.
    if not _cost(centred, centre, normal, radius) <= cost0 * (1.0 + 1e-9) + 1e-300:
        centre, normal, radius, e1 = start
    return centre, normal, radius, *tangent_basis(normal, e1)


def _cost(centred, centre, normal, radius) -> float:
    return float(np.sum(circle_residuals(centred, centre, normal, radius) ** 2))


def fit_circle(points, min_arc_deg: float = 20.0) -> CircleFit:
    """Fit a circle in 3D, minimising the orthogonal distances of the points to it.

    Algebraic start (plane by SVD, then Taubin's circle in that plane), then
    Levenberg–Marquardt on the full 3D circle (6 parameters, 2 residuals per point,
    analytic Jacobian), then Gauss–Newton steps to converge the parameters to
    rounding level (LM's cost-based stopping leaves ~1e-9 mm). All work is done on points
    centred at their centroid, so a large offset from the origin costs no accuracy.

    Parameters
    ----------
    points : (n, 3)
        n >= 3 finite, non-collinear points, mm, in traced order (the order fixes
        the sign of the normal).
    min_arc_deg : float
        Smallest acceptable angular span of the points about the fitted centre,
        degrees. Below ~20° the centre and radius are barely determined.

    Returns
    -------
    CircleFit

    Raises
    ------
    FitError
        Fewer than 3 points, non-finite values, coincident or collinear points, an
        arc shorter than `min_arc_deg`, or a refinement that does not converge.
    """
    if not (np.isfinite(min_arc_deg) and 0.0 <= min_arc_deg < 360.0):
        raise FitError(f"min_arc_deg must be in [0, 360), got {min_arc_deg}")
    pts = as_points(points, min_points=3, feature="a circle")
    centroid, centred, s, vt = centred_svd(pts)
    check_spread(pts, s, feature="a circle")

    u, v, normal = vt[0], vt[1], vt[2]
    centre_2d, radius = taubin_circle_2d(np.column_stack([centred @ u, centred @ v]))
    centre = centre_2d[0] * u + centre_2d[1] * v
    centre, normal, radius = _levenberg_marquardt(centred, centre, normal, radius, u, v)
    centre, normal, radius, e1, e2 = _gauss_newton_polish(centred, centre, normal, radius, u)
    if not radius > 0.0:
        raise FitError(f"circle refinement gave a non-positive radius ({radius})")

    angles = point_angles(centred, centre, e1, e2)
    if net_sweep(angles) < 0.0:
        normal, e2, angles = -normal, -e2, -angles
    arc = arc_span_deg(angles)
    if arc < min_arc_deg:
        raise FitError(f"arc of {arc:.1f}° covered by the points is shorter than min_arc_deg = {min_arc_deg:.1f}°")

    res = circle_residuals(centred, centre, normal, radius)
    jac = circle_jacobian(centred, centre, normal, np.column_stack([e1, e2]))
    cov6 = lsq_covariance(jac, res.ravel())
    tangent = np.zeros((7, 6))
    tangent[:3, :3] = np.eye(3)
    tangent[3:6, 3:5] = np.column_stack([e1, e2])
    tangent[6, 5] = 1.0
    cov7 = tangent @ cov6 @ tangent.T
    return CircleFit(
        centre=frozen(centre + centroid),
        normal=frozen(normal),
        radius=radius,
        residuals=frozen(res),
        rms=float(np.sqrt(np.mean(np.sum(res**2, axis=1)))),
        cov=frozen(cov7),
        arc_deg=arc,
        n_points=len(pts),
    )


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
        n, _ = _chart_normal(n0, e1, e2, p[3], p[4])
        return circle_residuals(x, p[:3], n, p[5]).ravel()

    def jac(p):
        n, dn = _chart_normal(n0, e1, e2, p[3], p[4])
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
    n, _ = _chart_normal(n0, e1, e2, sol.x[3], sol.x[4])
    return Circumcircle(sol.x[:3] + centroid, n, float(sol.x[5]))
