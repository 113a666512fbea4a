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

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from .errors import FitError, as_points, centred_svd, check_spread, frozen, lsq_covariance

__all__ = ["CircleFit", "chart_normal", "circle_jacobian", "circle_residuals", "fit_circle", "tangent_basis"]

#: the LM stops when no parameter moves by more than this (relative to the radius for the
#: centre and radius, radians for the tilts): about where the cost stops seeing a step
_LM_XTOL = 1e-9
_LM_STEPS = 200
#: the Marquardt damping first tried after a step that raised the cost, and the most
_MIN_DAMPING = 1e-4
_MAX_DAMPING = 1e12
_POLISH_STEPS = 50
_POLISH_RTOL = 1e-12
_DIAG = np.diag_indices(6)
#: ``M`` of `CircleFit.cov` but for its normal block, [e₁ e₂]
_TANGENT = np.zeros((7, 6))
_TANGENT[:3, :3] = np.eye(3)
_TANGENT[6, 5] = 1.0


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
    # on Python floats: numpy's overhead is most of the cost on 3-vectors (np.cross alone ten times)
    n = normal.tolist()
    a, s = _projected(n, hint.tolist()) if hint is not None else ([0.0, 0.0, 0.0], 0.0)
    if s < 0.5:
        axis = min(range(3), key=lambda i: abs(n[i]))  # the first of the smallest, as np.argmin
        a, s = _projected(n, [float(i == axis) for i in range(3)])
    a0, a1, a2 = a[0] / s, a[1] / s, a[2] / s
    n0, n1, n2 = n
    return np.array([a0, a1, a2]), np.array([n1 * a2 - n2 * a1, n2 * a0 - n0 * a2, n0 * a1 - n1 * a0])


def _projected(n: list[float], h: list[float]) -> tuple[list[float], float]:
    """``h − (h·n) n`` and its norm."""
    d = h[0] * n[0] + h[1] * n[1] + h[2] * n[2]
    a = [h[0] - d * n[0], h[1] - d * n[1], h[2] - d * n[2]]
    return a, math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def taubin_circle_2d(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic circle fit in 2D (Taubin, after Chernov's SVD form).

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
    n = len(xy)
    # np.add.reduce(…) / n is what .mean() computes, without its overhead
    mean = np.add.reduce(xy, axis=0) / n
    x = xy - mean
    z = np.add.reduce(x * x, axis=1)
    z_mean = np.add.reduce(z) / n
    design = np.empty((n, 3))
    np.divide(z - z_mean, 2.0 * np.sqrt(z_mean), out=design[:, 0])
    design[:, 1:] = x
    # the least right singular vector of the design, as the least eigenvector of its 3 × 3
    # scatter: half the cost of the SVD, and the squared conditioning does not matter here,
    # where the two other eigenvalues (the spread of the points) are far from it
    _, vectors, info = lapack.dsyevd(design.T @ design)  # np.linalg.eigh costs three times more
    if info != 0:
        raise FitError("points are collinear; a circle needs at least 3 non-collinear points")
    a = vectors[:, 0]
    a0 = a[0] / (2.0 * np.sqrt(z_mean))
    if abs(a0) <= 1e-300:
        raise FitError("points are collinear; a circle needs at least 3 non-collinear points")
    a3 = -z_mean * a0
    centre = mean - a[1:] / (2.0 * a0)
    radius = np.sqrt(a[1] ** 2 + a[2] ** 2 - 4.0 * a0 * a3) / (2.0 * abs(a0))
    return centre, float(radius)


def chart_normal(n0, e1, e2, a, b):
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
    return np.ascontiguousarray(_circle_terms(centred, centre, normal, 0.0, dnormal)[:, :6])


def _circle_terms(centred, centre, normal, radius, dnormal) -> np.ndarray:
    """``[circle_jacobian | circle_residuals flattened]``, (2n, 7), in one pass.

    One array, so that one product gives both JᵀJ and Jᵀr (and rᵀr).
    """
    y = centred - centre
    z = y @ normal
    w = y - z[:, None] * normal
    rho = np.sqrt(np.add.reduce(w * w, axis=1))  # np.linalg.norm(w, axis=1), without its overhead
    n = len(y)
    terms = np.empty((n, 2, 7))  # per point: radial row, axial row; (c, a, b, r) then the residual
    minus_e_rho = terms[:, 0, :3]
    if rho.min() > 0.0:
        np.divide(w, -rho[:, None], out=minus_e_rho)
    else:  # a point on the axis has no radial direction; its radial residual is flat in c
        minus_e_rho[...] = 0.0
        np.divide(w, -rho[:, None], out=minus_e_rho, where=rho[:, None] > 0)
    terms[:, 0, 3:5] = (z[:, None] * minus_e_rho) @ dnormal
    terms[:, 0, 5] = -1.0
    np.subtract(rho, radius, out=terms[:, 0, 6])
    terms[:, 1, :3] = -normal
    np.matmul(y, dnormal, out=terms[:, 1, 3:5])
    terms[:, 1, 5] = 0.0
    terms[:, 1, 6] = z
    return terms.reshape(2 * n, 7)


def point_angles(centred: np.ndarray, centre: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Angle of each point about the centre in the (e₁, e₂) plane, radians, (n,)."""
    y = centred - centre
    return np.arctan2(y @ e2, y @ e1)


def arc_span_deg(angles: np.ndarray) -> float:
    """Angular span covered by angles (radians, any order): 360° − the largest gap, degrees."""
    a = np.sort(np.mod(angles, 2.0 * np.pi))
    largest = max(float((a[1:] - a[:-1]).max(initial=0.0)), float(a[0] + 2.0 * np.pi - a[-1]))
    return math.degrees(2.0 * np.pi - largest)


def net_sweep(angles: np.ndarray) -> float:
    """Net signed angle swept from point to point (steps wrapped to (−π, π]), radians."""
    steps = angles[1:] - angles[:-1]
    return float(np.angle(np.exp(1j * steps)).sum())


@dataclass(frozen=True)
class _Iterate:
    """A point of the refinement, with its chart and what the next step needs."""

    centre: np.ndarray
    normal: np.ndarray
    radius: float
    e1: np.ndarray
    e2: np.ndarray
    gram: np.ndarray  # (7, 7) [J r]ᵀ [J r]: JᵀJ, Jᵀr and rᵀr (the cost)
    cost: float


def _iterate(centred, centre, normal, radius, hint) -> _Iterate:
    e1, e2 = tangent_basis(normal, hint)
    terms = _circle_terms(centred, centre, normal, radius, np.array([e1, e2]).T)
    gram = terms.T @ terms
    return _Iterate(centre, normal, radius, e1, e2, gram, float(gram[6, 6]))


def _step(x: _Iterate, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The (damped) Gauss–Newton step from ``x`` and where it leads: (step, centre, normal, radius)."""
    hessian = x.gram[:6, :6].copy()
    if damping:
        hessian[_DIAG] *= 1.0 + damping
    step = _solve(hessian, -x.gram[:6, 6])
    return step, *_step_target(x, step)


def _levenberg_marquardt(centred, centre, normal, radius, hint) -> tuple[_Iterate, np.ndarray | None]:
    """Levenberg–Marquardt on (c, a, b, r), each step in a chart re-centred on the current normal.

    Analytic Jacobian and 6 × 6 normal equations, damped as Marquardt's (scaled by their
    diagonal): a step that raises the cost is retried with ten times the damping, one that
    lowers it is taken and the damping relaxed, to none, so that close to the minimum the
    steps are Gauss–Newton's. Stops before a step that moves no parameter by more than
    `_LM_XTOL` (relative to the radius; radians for the tilts): the cost is flat below that
    (~sqrt(eps)) and can no longer judge a step, which is `_gauss_newton_polish`'s part.

    Returns
    -------
    The last iterate, and the step from it if that was Gauss–Newton's (undamped), else None.
    """
    x = _iterate(centred, centre, normal, radius, hint)
    damping = 0.0
    for _ in range(_LM_STEPS):
        step, centre, normal, radius = _step(x, damping)
        if _step_below(step, radius, _LM_XTOL):
            return x, None if damping else step
        new = _iterate(centred, centre, normal, radius, x.e1)
        if new.cost <= x.cost:
            x = new
            damping = 0.0 if damping <= _MIN_DAMPING else 0.1 * damping
        elif damping >= _MAX_DAMPING:
            return x, None  # no step, however short, lowers the cost
        else:
            damping = _MIN_DAMPING if damping == 0.0 else 10.0 * damping
    raise FitError(f"circle refinement did not converge in {_LM_STEPS} steps")


def _gauss_newton_polish(centred, x: _Iterate, step: np.ndarray | None = None):
    """Gauss–Newton steps from LM's answer ``x`` (``step``: the first one, if known), each in a
    chart re-centred on the current normal.

    LM stops on cost-based criteria, which cannot see parameter errors below
    ~sqrt(eps) (the cost is flat at the minimum); the steps can. Near the minimum
    GN contracts the error by ~(residual / radius) per step, so two or three steps
    reach rounding level.

    Returns
    -------
    centre (3,), normal (3,), radius, e1 (3,), e2 (3,)
    """
    start = x
    for _ in range(_POLISH_STEPS):
        step, centre, normal, radius = _step(x) if step is None else (step, *_step_target(x, step))
        if _step_below(step, radius, _POLISH_RTOL):
            break
        x, step = _iterate(centred, centre, normal, radius, x.e1), None
    # GN has no step control: on a large-residual problem it could wander off, and
    # then LM's answer (a true local minimum to ~sqrt(eps)) is the better one. (Unless
    # its only step was already below rounding.)
    if x is not start and not _cost(centred, centre, normal, radius) <= start.cost * (1.0 + 1e-9) + 1e-300:
        return start.centre, start.normal, start.radius, start.e1, start.e2
    return centre, normal, radius, *tangent_basis(normal, x.e1)


def _step_target(x: _Iterate, step: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, normal and radius a step from ``x`` leads to."""
    return x.centre + step[:3], _tilted(x.normal, x.e1, x.e2, step[3], step[4]), x.radius + float(step[5])


def _solve(hessian: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The step of the normal equations ``hessian · step = rhs`` (6,)."""
    # LAPACK's Cholesky solve directly: np.linalg.solve's wrapping costs five times the solve
    _, step, info = lapack.dposv(hessian, rhs)
    if info != 0:
        raise FitError("circle refinement did not converge: singular normal equations")
    if not math.isfinite(step.sum()):
        raise FitError("circle refinement did not converge: non-finite step")
    return step


def _tilted(normal: np.ndarray, e1: np.ndarray, e2: np.ndarray, a: float, b: float) -> np.ndarray:
    """The chart's normal at tilts (a, b): ``unit(n₀ + a e₁ + b e₂)``."""
    m = [n + a * u + b * v for n, u, v in zip(normal.tolist(), e1.tolist(), e2.tolist())]
    s = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    return np.array([m[0] / s, m[1] / s, m[2] / s])


def _step_below(step: np.ndarray, radius: float, rtol: float) -> bool:
    """Whether a step moves the centre and radius by at most ``rtol · radius`` and the tilts by ``rtol``."""
    cx, cy, cz, a, b, r = step.tolist()
    return max(abs(cx), abs(cy), abs(cz), abs(r)) <= rtol * radius and max(abs(a), abs(b)) <= rtol


def _cost(centred, centre, normal, radius) -> float:
    """Σ (radial² + axial²) of `circle_residuals`."""
    y = centred - centre
    z = y @ normal
    w = y - z[:, None] * normal
    radial = np.sqrt(np.add.reduce(w * w, axis=1))
    radial -= radius
    return float(radial @ radial + z @ z)


def fit_circle(points, min_arc_deg: float) -> CircleFit:
    """Fit a circle in 3D, minimising the orthogonal distances of the points to it.

    Algebraic start (plane by SVD, then Taubin's circle in that plane), then
    Levenberg–Marquardt on the full 3D circle (6 parameters, 2 residuals per point,
    analytic Jacobian, 6 × 6 normal equations: no general-purpose solver's overhead on so
    small a problem), then Gauss–Newton steps to converge the parameters to rounding level
    (the LM's cost-based view stops at ~1e-9 mm). All work is done on points centred at
    their centroid, so a large offset from the origin costs no accuracy.

    Parameters
    ----------
    points : (n, 3)
        n >= 3 finite, non-collinear points, mm, in traced order (the order fixes
        the sign of the normal).
    min_arc_deg : float
        Smallest acceptable angular span of the points about the fitted centre,
        degrees (0: any). Below ~20° the centre and radius are barely determined; the
        workflow's limit is its ``min_arc_deg`` setting (calib.settings), judged with the
        fit's other gates (calib.identify.circle_fits), so it gives 0 here.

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
    centre_2d, radius = taubin_circle_2d(centred @ vt[:2].T)
    centre = centre_2d[0] * u + centre_2d[1] * v
    centre, normal, radius, e1, e2 = _gauss_newton_polish(
        centred, *_levenberg_marquardt(centred, centre, normal, radius, u)
    )
    if not radius > 0.0:
        raise FitError(f"circle refinement gave a non-positive radius ({radius})")

    angles = point_angles(centred, centre, e1, e2)
    if net_sweep(angles) < 0.0:
        normal, e2, angles = -normal, -e2, -angles
    arc = arc_span_deg(angles)
    if arc < min_arc_deg:
        raise FitError(f"arc of {arc:.1f}° covered by the points is shorter than min_arc_deg = {min_arc_deg:.1f}°")

    dnormal = np.array([e1, e2]).T
    terms = _circle_terms(centred, centre, normal, radius, dnormal)
    res = terms[:, 6]
    cov6 = lsq_covariance(terms[:, :6], res)
    tangent = _TANGENT.copy()
    tangent[3:6, 3:5] = dnormal
    cov7 = tangent @ cov6 @ tangent.T
    return CircleFit(
        centre=frozen(centre + centroid),
        normal=frozen(normal),
        radius=radius,
        residuals=frozen(res.reshape(-1, 2)),
        rms=math.sqrt(float(res @ res) / len(pts)),
        cov=frozen(cov7),
        arc_deg=arc,
        n_points=len(pts),
    )
