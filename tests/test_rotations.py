"""Elementary rotations, MODEL.md's XYZ Euler convention and rigid transforms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from calib.rotations import apply, euler_xyz_to_matrix, invert, matrix_to_euler_xyz, rot_x, rot_y, rot_z, transform

ROT = {"x": rot_x, "y": rot_y, "z": rot_z}


def _wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("axis", "xyz")
def test_elementary_matches_scipy(axis: str) -> None:
    angles = np.random.default_rng(1).uniform(-2 * np.pi, 2 * np.pi, 50)
    angles = np.concatenate([angles, [0.0, np.pi / 2, -np.pi / 2, np.pi]])
    R = ROT[axis](angles)
    assert R.shape == (len(angles), 3, 3)
    np.testing.assert_allclose(R, Rotation.from_euler(axis, angles[:, None]).as_matrix(), atol=1e-15)
    for a, Ra in zip(angles, R):  # scalar input gives one (3, 3)
        np.testing.assert_array_equal(ROT[axis](a), Ra)
    assert ROT[axis](0.3).shape == (3, 3)
    assert ROT[axis](np.zeros((4, 5))).shape == (4, 5, 3, 3)


def test_elementary_signs() -> None:
    # +90° about x takes y to z, about y takes z to x, about z takes x to y (right hand)
    e = np.eye(3)
    np.testing.assert_allclose(rot_x(np.pi / 2) @ e[1], e[2], atol=1e-15)
    np.testing.assert_allclose(rot_y(np.pi / 2) @ e[2], e[0], atol=1e-15)
    np.testing.assert_allclose(rot_z(np.pi / 2) @ e[0], e[1], atol=1e-15)


def test_euler_xyz_matches_scipy_intrinsic() -> None:
    rng = np.random.default_rng(2)
    angles = np.column_stack([rng.uniform(-180, 180, 200), rng.uniform(-90, 90, 200), rng.uniform(-180, 180, 200)])
    R = euler_xyz_to_matrix(angles[:, 0], angles[:, 1], angles[:, 2])
    np.testing.assert_allclose(R, Rotation.from_euler("XYZ", angles, degrees=True).as_matrix(), atol=1e-14)
    # the product order of MODEL.md, in radians
    g, b, a = np.radians(angles.T)
    np.testing.assert_allclose(R, rot_x(g) @ rot_y(b) @ rot_z(a), atol=1e-15)
    assert euler_xyz_to_matrix(10.0, 20.0, 30.0).shape == (3, 3)
    np.testing.assert_array_equal(euler_xyz_to_matrix(0, 0, 0), np.eye(3))


def test_matrix_to_euler_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    angles = np.column_stack([rng.uniform(-180, 180, 200), rng.uniform(-89, 89, 200), rng.uniform(-180, 180, 200)])
    R = Rotation.from_euler("XYZ", angles, degrees=True).as_matrix()
    got = matrix_to_euler_xyz(R)
    assert got.shape == (200, 3)
    np.testing.assert_allclose(_wrap(got - angles), 0.0, atol=1e-9)
    np.testing.assert_allclose(_wrap(got - Rotation.from_matrix(R).as_euler("XYZ", degrees=True)), 0.0, atol=1e-9)


_angle = st.floats(-180.0, 180.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(gamma=_angle, beta=st.floats(-89.0, 89.0, exclude_min=True, exclude_max=True), alpha=_angle)
def test_euler_round_trip(gamma: float, beta: float, alpha: float) -> None:
    R = euler_xyz_to_matrix(gamma, beta, alpha)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    g, b, a = matrix_to_euler_xyz(R)
    assert -90.0 <= b <= 90.0 and -180.0 <= g <= 180.0 and -180.0 <= a <= 180.0
    np.testing.assert_allclose(_wrap(np.array([g, b, a]) - [gamma, beta, alpha]), 0.0, atol=1e-9)
    np.testing.assert_allclose(euler_xyz_to_matrix(g, b, a), R, atol=1e-14)


def test_matrix_to_euler_near_gimbal_lock_reproduces_matrix() -> None:
    # at |β| = 90° the split of γ and α is not unique, but the matrix must be rebuilt
    for beta in (90.0, -90.0):
        R = euler_xyz_to_matrix(30.0, beta, 0.0)
        np.testing.assert_allclose(euler_xyz_to_matrix(*matrix_to_euler_xyz(R)), R, atol=1e-7)


def _random_transforms(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    angles = np.column_stack([rng.uniform(-180, 180, n), rng.uniform(-90, 90, n), rng.uniform(-180, 180, n)])
    R = euler_xyz_to_matrix(*angles.T)
    t = rng.normal(0.0, 500.0, (n, 3))
    return R, t, transform(R, t)


def test_transform_layout() -> None:
    R, t, T = _random_transforms(np.random.default_rng(4), 10)
    assert T.shape == (10, 4, 4)
    np.testing.assert_array_equal(T[:, :3, :3], R)
    np.testing.assert_array_equal(T[:, :3, 3], t)
    np.testing.assert_array_equal(T[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (10, 1)))
    assert transform(np.eye(3), np.zeros(3)).shape == (4, 4)
    assert transform(np.eye(3), np.zeros((5, 3))).shape == (5, 4, 4)  # broadcast R


def test_apply_invert_round_trip() -> None:
    rng = np.random.default_rng(5)
    R, t, T = _random_transforms(rng, 100)
    p = rng.normal(0.0, 300.0, (100, 3))
    q = apply(T, p)
    np.testing.assert_allclose(q, np.einsum("nij,nj->ni", R, p) + t, atol=1e-9)
    homog = np.einsum("nij,nj->ni", T, np.column_stack([p, np.ones(100)]))
    np.testing.assert_allclose(q, homog[:, :3], atol=1e-9)
    Ti = invert(T)
    np.testing.assert_allclose(apply(Ti, q), p, atol=1e-9)
    np.testing.assert_allclose(Ti @ T, np.broadcast_to(np.eye(4), T.shape), atol=1e-12)
    np.testing.assert_allclose(T @ Ti, np.broadcast_to(np.eye(4), T.shape), atol=1e-12)
    np.testing.assert_allclose(Ti, np.linalg.inv(T), atol=1e-9)
    np.testing.assert_allclose(invert(Ti), T, atol=1e-9)
    # composition: apply(T1 @ T2, p) = apply(T1, apply(T2, p))
    np.testing.assert_allclose(apply(T[:-1] @ T[1:], p[1:]), apply(T[:-1], apply(T[1:], p[1:])), atol=1e-8)


def test_apply_broadcasts_one_transform_over_points() -> None:
    rng = np.random.default_rng(6)
    R, t, T = _random_transforms(rng, 1)
    p = rng.normal(size=(7, 3))
    np.testing.assert_allclose(apply(T[0], p), p @ R[0].T + t[0], atol=1e-12)
    assert apply(T[0], p[0]).shape == (3,)
    np.testing.assert_allclose(apply(invert(T[0]), apply(T[0], p)), p, atol=1e-12)
