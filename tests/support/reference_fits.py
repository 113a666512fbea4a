"""Reference data for the fits by the null-space method.

Take points exactly on a feature, build the fit's residual Jacobian J (m × p) at
the true parameters, draw a random residual vector, keep only its component in
the null space of Jᵀ (orthogonal to J's columns), and move each point along its
residual directions by it. Then Jᵀ r = 0 at the true parameters — the normal
equations hold — so the true parameters are exactly the least-squares solution
and the injected vector is exactly the fit's residual vector.

The Jacobians here are written from the geometry at the true parameters,
independently of the ones in calib.fit, on purpose. Only the column space of J
matters, so any parametrisation of the same feature gives the same data.

For the circle the radial and axial directions of a moved point change the
Jacobian at the data (∂z/∂tilt ∝ ρ, ∂ρ/∂tilt ∝ z), but the two changes cancel in
the gradient Σ rᵢ ∂rᵢ/∂θ (−ε ζ + ζ ε), so the method stays exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random rotation (3, 3), det +1 (normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    return quaternion_matrix(q / np.linalg.norm(q))


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def null_space_residuals(jac: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """Random residuals (m,) of scale `sigma`, orthogonal to the columns of `jac` (m, p)."""
    q, _ = np.linalg.qr(jac)
    r = rng.normal(scale=sigma, size=jac.shape[0])
    r = r - q @ (q.T @ r)
    # Twice: one pass leaves ~eps·|r| in the column space, enough to bias a 1e-8 rad check
    # on poorly conditioned short arcs.
    return r - q @ (q.T @ r)


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors, radians, accurate near 0."""
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


@dataclass(frozen=True)
class PlaneRef:
    points: np.ndarray  # (n, 3)
    point: np.ndarray  # (3,) centroid, on the plane
    normal: np.ndarray  # (3,)
    residuals: np.ndarray  # (n,) signed along normal


def plane_reference(
    rng, *, n: int, half_size=(200.0, 100.0), sigma: float = 0.05, rotation=None, offset=(0.0, 0.0, 0.0)
) -> PlaneRef:
    """Noisy plane points whose least-squares plane is z = 0 of the rotated, offset frame."""
    R = np.eye(3) if rotation is None else rotation
    offset = np.asarray(offset, float)
    local = np.column_stack([rng.uniform(-1, 1, (n, 2)) * half_size, np.zeros(n)])
    exact = local @ R.T + offset
    normal, u, v = R[:, 2], R[:, 0], R[:, 1]
    y = exact - offset
    # residual (p − q)·n' − d with n' tilted about u (n − α v) and v (n + β u)
    jac = np.column_stack([-np.ones(n), -(y @ v), y @ u])
    res = null_space_residuals(jac, rng, sigma)
    return PlaneRef(points=exact + res[:, None] * normal, point=exact.mean(axis=0), normal=normal, residuals=res)


@dataclass(frozen=True)
class LineRef:
    points: np.ndarray  # (n, 3), in order of increasing position along direction
    point: np.ndarray  # (3,) centroid, on the line
    direction: np.ndarray  # (3,)
    residuals: np.ndarray  # (n, 3) perpendicular offsets


def line_reference(
    rng, *, n: int, length: float = 500.0, sigma: float = 0.05, rotation=None, offset=(0.0, 0.0, 0.0)
) -> LineRef:
    """Noisy line points whose least-squares line is the z axis of the rotated, offset frame."""
    R = np.eye(3) if rotation is None else rotation
    offset = np.asarray(offset, float)
    t = np.sort(rng.uniform(-length / 2, length / 2, n))
    e1, e2, d = R[:, 0], R[:, 1], R[:, 2]
    exact = offset + t[:, None] * d
    zero, one = np.zeros(n), np.ones(n)
    # offsets (a1, a2) along e1, e2; tilts b1 about e1 (d − b1 e2), b2 about e2 (d + b2 e1)
    jac = np.vstack([np.column_stack([-one, zero, zero, -t]), np.column_stack([zero, -one, t, zero])])
    res = null_space_residuals(jac, rng, sigma)
    offsets = res[:n, None] * e1 + res[n:, None] * e2
    return LineRef(points=exact + offsets, point=exact.mean(axis=0), direction=d, residuals=offsets)


@dataclass(frozen=True)
class CircleRef:
    points: np.ndarray  # (n, 3), traced counter-clockwise about normal
    centre: np.ndarray  # (3,)
    normal: np.ndarray  # (3,)
    radius: float
    residuals: np.ndarray  # (n, 2) (radial, axial)
    arc_deg: float  # span of the points about the centre


def circle_angles(n: int, arc_deg: float, start_deg: float = 0.0) -> np.ndarray:
    """n increasing angles (radians) spanning arc_deg; a full circle leaves one step open."""
    if arc_deg >= 360.0:
        return np.radians(start_deg + np.arange(n) * 360.0 / n)
    return np.radians(start_deg + np.linspace(0.0, arc_deg, n))


def circle_reference(
    rng,
    *,
    n: int,
    radius: float,
    arc_deg: float,
    sigma: float = 0.05,
    rotation=None,
    offset=(0.0, 0.0, 0.0),
    start_deg: float = 0.0,
) -> CircleRef:
    """Noisy arc whose least-squares circle is (offset, R e_z, radius)."""
    R = np.eye(3) if rotation is None else rotation
    offset = np.asarray(offset, float)
    th = circle_angles(n, arc_deg, start_deg)
    e1, e2, normal = R[:, 0], R[:, 1], R[:, 2]
    e_rho = np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2
    exact = offset + radius * e_rho
    jac = np.zeros((n, 2, 6))
    jac[:, 0, :3] = -e_rho  # radial: ∂/∂c
    jac[:, 0, 5] = -1.0  # radial: ∂/∂r
    jac[:, 1, :3] = -normal  # axial: ∂/∂c
    jac[:, 1, 3] = radius * (e_rho @ e1)  # axial: ∂/∂(tilt toward e1) = y·e1
    jac[:, 1, 4] = radius * (e_rho @ e2)
    res = null_space_residuals(jac.reshape(2 * n, 6), rng, sigma).reshape(n, 2)
    points = exact + res[:, :1] * e_rho + res[:, 1:] * normal
    # the span is 360° minus the largest gap: the closing gap, or a step if that is larger
    span = 360.0 - (360.0 / n if arc_deg >= 360.0 else max(arc_deg / (n - 1), 360.0 - arc_deg))
    return CircleRef(points=points, centre=offset, normal=normal, radius=float(radius), residuals=res, arc_deg=span)


@dataclass(frozen=True)
class RigidRef:
    src: np.ndarray  # (n, 3)
    dst: np.ndarray  # (n, 3)
    R: np.ndarray  # (3, 3)
    t: np.ndarray  # (3,)
    residuals: np.ndarray  # (n, 3) dst − (R src + t)


def rigid_reference(
    rng,
    *,
    n: int,
    sigma: float = 0.05,
    rotation=None,
    translation=(0.0, 0.0, 0.0),
    spread: float = 300.0,
    src_offset=(0.0, 0.0, 0.0),
) -> RigidRef:
    """Noisy matched sets whose least-squares rigid transform is (rotation, translation)."""
    R = random_rotation(rng) if rotation is None else rotation
    t = np.asarray(translation, float)
    src = np.asarray(src_offset, float) + rng.uniform(-spread, spread, (n, 3))
    q = src @ R.T
    jac = np.zeros((n, 3, 6))
    jac[:, :, :3] = -np.eye(3)
    # r = dst − (q + ω × q) − t: ∂r/∂ω = [q]×, i.e. (q × ω) per row
    jac[:, 0, 4], jac[:, 0, 5] = -q[:, 2], q[:, 1]
    jac[:, 1, 3], jac[:, 1, 5] = q[:, 2], -q[:, 0]
    jac[:, 2, 3], jac[:, 2, 4] = -q[:, 1], q[:, 0]
    res = null_space_residuals(jac.reshape(3 * n, 6), rng, sigma).reshape(n, 3)
    return RigidRef(src=src, dst=q + t + res, R=R, t=t, residuals=res)
