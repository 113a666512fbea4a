"""Elementary rotations and docs/MODEL.md's XYZ Euler convention, batched.

The Euler convention is scipy's intrinsic ``"XYZ"`` (``R = Rx(γ) Ry(β) Rz(α)``), so
:func:`euler_xyz_to_matrix` and :func:`matrix_to_euler_xyz` are
:class:`scipy.spatial.transform.Rotation` over any batch shape. The elementary rotations and
the homogeneous transforms stay here: the kinematics call them on arbitrary batch shapes in
its inner loops, where building ``Rotation`` objects (quaternions, one batch axis) costs
several times the closed form.

>>> np.allclose(euler_xyz_to_matrix(30.0, 0.0, 0.0), rot_x(np.radians(30.0)))
True
>>> np.round(matrix_to_euler_xyz(euler_xyz_to_matrix(10.0, -20.0, 30.0)), 12)
array([ 10., -20.,  30.])
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

# scipy.spatial (0.25 s to import) is imported where it is used: the workflow's parse imports
# this module through calib.campaign and never converts an angle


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
    """``R = Rx(γ) Ry(β) Rz(α)`` with angles in degrees (docs/MODEL.md), shape ``(..., 3, 3)``.

    Written out: scipy's ``Rotation.from_euler("XYZ", …)`` gives the same to 1e-15 at twice the
    cost for one matrix, and the fits evaluate it in every residual.

    >>> np.round(euler_xyz_to_matrix(90.0, 0.0, 0.0), 12) + 0.0
    array([[ 1.,  0.,  0.],
           [ 0.,  0., -1.],
           [ 0.,  1.,  0.]])
    """
    g, b, a = np.broadcast_arrays(*(np.radians(np.asarray(v, dtype=float)) for v in (gamma, beta, alpha)))
    cg, sg, cb, sb, ca, sa = np.cos(g), np.sin(g), np.cos(b), np.sin(b), np.cos(a), np.sin(a)
    R = np.empty((*g.shape, 3, 3))
    R[..., 0, 0] = cb * ca
    R[..., 0, 1] = -cb * sa
    R[..., 0, 2] = sb
    R[..., 1, 0] = cg * sa + sg * sb * ca
    R[..., 1, 1] = cg * ca - sg * sb * sa
    R[..., 1, 2] = -sg * cb
    R[..., 2, 0] = sg * sa - cg * sb * ca
    R[..., 2, 1] = sg * ca + cg * sb * sa
    R[..., 2, 2] = cg * cb
    return R


def matrix_to_euler_xyz(R: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`euler_xyz_to_matrix`: ``R : (..., 3, 3)`` to ``(..., 3)`` (γ, β, α) in degrees,
    with β in [-90°, 90°]."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    with warnings.catch_warnings():
        # at β = ±90° only γ + α is defined: scipy sets α = 0 (and warns); the angles still
        # give back the matrix, which is all a model file needs
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        flat = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_euler("XYZ", degrees=True)
    return flat.reshape((*R.shape[:-2], 3))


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
