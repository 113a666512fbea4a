"""Elementary rotations and docs/MODEL.md's XYZ Euler convention, batched."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _elementary(angle: ArrayLike, axis: int) -> NDArray[np.float64]:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*a.shape, 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic order keeps Ry's sign right
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about x by ``angle`` (rad); ``angle : (...)`` gives ``(..., 3, 3)``."""
    return _elementary(angle, 0)


def rot_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about y by ``angle`` (rad); ``angle : (...)`` gives ``(..., 3, 3)``."""
    return _elementary(angle, 1)


def rot_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about z by ``angle`` (rad); ``angle : (...)`` gives ``(..., 3, 3)``."""
    return _elementary(angle, 2)


def euler_xyz_to_matrix(gamma: ArrayLike, beta: ArrayLike, alpha: ArrayLike) -> NDArray[np.float64]:
    """``R = Rx(γ) Ry(β) Rz(α)`` with angles in degrees (docs/MODEL.md), shape ``(..., 3, 3)``."""
    g, b, a = (np.radians(np.asarray(v, dtype=float)) for v in (gamma, beta, alpha))
    return rot_x(g) @ rot_y(b) @ rot_z(a)


def matrix_to_euler_xyz(R: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`euler_xyz_to_matrix`: ``R : (..., 3, 3)`` to ``(..., 3)`` (γ, β, α) in degrees.

    Uses β in [-90°, 90°]; R[0, 2] = sin β for ``Rx Ry Rz``.
    """
    R = np.asarray(R, dtype=float)
    beta = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    gamma = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    alpha = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.degrees(np.stack([gamma, beta, alpha], axis=-1))


def transform(R: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous ``(..., 4, 4)`` from ``R : (..., 3, 3)`` and ``t : (..., 3)``."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.zeros((*np.broadcast_shapes(R.shape[:-2], t.shape[:-1]), 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def apply(T: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """``T @ p`` for ``T : (..., 4, 4)`` and ``points : (..., 3)`` (broadcast)."""
    T = np.asarray(T, dtype=float)
    p = np.asarray(points, dtype=float)
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


def invert(T: ArrayLike) -> NDArray[np.float64]:
    """Inverse of rigid transforms ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return transform(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))
