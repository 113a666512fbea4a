"""Best-fit rigid transform between matched point sets (Kabsch, with the reflection guard).

Convention: ``dst ≈ R @ src + t``; residuals are ``dst − (R src + t)``. The
covariance is over (t xyz [mm], ω xyz [rad]) with ω a small rotation applied on
the left, in dst coordinates: ``R' = exp([ω]×) R``. Because t is the image of the
src origin, t and ω are strongly correlated when the points sit far from the
src origin; that is the honest covariance of this parametrisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FitError, as_points, centred_svd, check_spread, frozen, lsq_covariance

__all__ = ["RigidFit", "fit_rigid", "perturb_points"]


@dataclass(frozen=True, eq=False)
class RigidFit:
    """Result of `fit_rigid`.

    Attributes
    ----------
    R : (3, 3)
        Rotation, det +1.
    t : (3,)
        Translation, mm.
    T : (4, 4)
        Homogeneous transform ``[[R, t], [0, 1]]``, ``dst ≈ T @ src``.
    residuals : (n, 3)
        ``dst − (R src + t)``, mm.
    rms : float
        ``sqrt(mean(|residual|²))``, mm.
    cov : (6, 6)
        Covariance of (t [mm], ω [rad]), scaled by ``s0² = Σ res² / (3n − 6)``.
    n_points : int
    """

    R: np.ndarray
    t: np.ndarray
    T: np.ndarray
    residuals: np.ndarray
    rms: float
    cov: np.ndarray
    n_points: int


def skew(q: np.ndarray) -> np.ndarray:
    """Cross-product matrices, ``skew(q) @ w = q × w``; (..., 3) -> (..., 3, 3)."""
    out = np.zeros((*q.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -q[..., 2], q[..., 1]
    out[..., 1, 0], out[..., 1, 2] = q[..., 2], -q[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -q[..., 1], q[..., 0]
    return out


def kabsch(src_centred: np.ndarray, dst_centred: np.ndarray) -> np.ndarray:
    """Proper rotation minimising ``Σ |dst − R src|²`` for centred point sets.

    Parameters
    ----------
    src_centred, dst_centred : (n, 3)

    Returns
    -------
    (3, 3), det +1
    """
    u, _, vt = np.linalg.svd(src_centred.T @ dst_centred)
    # Without the guard a reflection wins whenever it fits better (mirrored data), and
    # for planar data the sign of the null singular vector is arbitrary: det could be −1.
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def fit_rigid(src, dst) -> RigidFit:
    """Best-fit rigid transform ``dst ≈ R @ src + t`` in the least-squares sense.

    Parameters
    ----------
    src, dst : (n, 3)
        Matched points, n >= 3, each set non-collinear, mm.

    Returns
    -------
    RigidFit

    Raises
    ------
    FitError
        Mismatched shapes, fewer than 3 pairs, non-finite values, coincident or
        collinear points in either set.
    """
    s_arr, d_arr = np.asarray(src), np.asarray(dst)
    if s_arr.shape != d_arr.shape:
        raise FitError(f"src and dst must have the same shape (n, 3), got {s_arr.shape} and {d_arr.shape}")
    feature = "a rigid fit"
    src = as_points(src, min_points=3, feature=feature, name="src", unit="point pairs")
    dst = as_points(dst, min_points=3, feature=feature, name="dst", unit="point pairs")
    c_src, x_src, s_src, _ = centred_svd(src)
    check_spread(src, s_src, feature=feature, name="src points")
    c_dst, x_dst, s_dst, _ = centred_svd(dst)
    check_spread(dst, s_dst, feature=feature, name="dst points")

    R = kabsch(x_src, x_dst)
    t = c_dst - R @ c_src
    res = dst - (src @ R.T + t)
    # r = dst − (I + [ω]×) R s − (t + δt)  =>  ∂r/∂δt = −I, ∂r/∂ω = [R s]×.
    n = len(src)
    jac = np.concatenate([np.broadcast_to(-np.eye(3), (n, 3, 3)), skew(src @ R.T)], axis=2)
    cov = lsq_covariance(jac.reshape(3 * n, 6), res.ravel())
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return RigidFit(
        R=frozen(R),
        t=frozen(t),
        T=frozen(T),
        residuals=frozen(res),
        rms=float(np.sqrt(np.mean(np.sum(res**2, axis=1)))),
        cov=frozen(cov),
        n_points=n,
    )


def align_many(shape, pts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kabsch of one shape onto many poses at once, ``pts[p] ≈ R[p] @ shape + t[p]``.

    Parameters
    ----------
    shape : (k, 3)
        The rigid shape (k >= 3 non-collinear points), mm.
    pts : (n, k, 3)
        The same k points in n poses, mm.

    Returns
    -------
    R : (n, 3, 3), t : (n, 3), residuals : (n, k, 3) ``pts − (R shape + t)``.
    """
    shape = np.asarray(shape, dtype=np.float64)
    pts = np.asarray(pts, dtype=np.float64)
    cs, cp = shape.mean(axis=0), pts.mean(axis=1)
    x, y = shape - cs, pts - cp[:, None, :]
    u, _, vt = np.linalg.svd(np.einsum("kj,nkl->njl", x, y))
    v = np.swapaxes(vt, 1, 2)
    d = np.sign(np.linalg.det(v @ np.swapaxes(u, 1, 2)))
    D = np.zeros((len(pts), 3, 3))
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = np.where(d == 0, 1.0, d)
    R = v @ D @ np.swapaxes(u, 1, 2)
    t = cp - np.einsum("nij,j->ni", R, cs)
    res = pts - (np.einsum("nij,kj->nki", R, shape) + t[:, None, :])
    return R, t, res


def mean_shape(pts, iterations: int = 3) -> np.ndarray:
    """The mean rigid shape ``(k, 3)`` of ``pts : (n, k, 3)``: the poses aligned onto it, averaged.

    Starts from the first pose and refines ``iterations`` times (the first pose's noise would
    bias it otherwise); the result is in the first pose's coordinates to within that noise.
    """
    pts = np.asarray(pts, dtype=np.float64)
    shape = pts[0]
    for _ in range(iterations):
        R, t, _ = align_many(shape, pts)
        shape = np.einsum("nji,nkj->nki", R, pts - t[:, None, :]).mean(axis=0)
    return shape


def perturb_points(
    t: np.ndarray, points: np.ndarray, delta: np.ndarray, directions: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Points ``(..., 3)`` (and directions) of a rigid transform whose translation is ``t : (3,)``,
    moved by a small left error ``delta : (6,)`` of it (δt mm, δω rad, as :attr:`RigidFit.cov`
    is over): ``p' = p + δt + δω × (p − t)``; directions turn by δω only.

    >>> p, d = perturb_points(np.zeros(3), np.array([[1.0, 0, 0]]), np.array([0, 0, 0, 0, 0, 0.01]), np.eye(3)[:1])
    >>> np.round(p, 3), np.round(d, 3)
    (array([[1.  , 0.01, 0.  ]]), array([[1.  , 0.01, 0.  ]]))
    """
    dt, dw = np.asarray(delta[:3], dtype=float), np.asarray(delta[3:6], dtype=float)
    moved = points + dt + np.cross(dw, points - t)
    turned = None if directions is None else directions + np.cross(dw, directions)
    return moved, turned
