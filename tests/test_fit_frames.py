"""Three-point frames (MODEL.md "Frames")."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from calib.fit import frame_from_points


def model_md_frame(a, b, c):
    """MODEL.md, literally: x = unit(b − a), z = unit((b − a) × (c − a)), y = z × x."""
    x = (b - a) / np.linalg.norm(b - a)
    z = np.cross(b - a, c - a)
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return x, y, z


def test_known_frame():
    a = np.array([1.0, 2.0, 3.0])
    T = frame_from_points(a, a + np.array([5, 0, 0]), a + np.array([7, 3, 0]))
    expected = np.eye(4)
    expected[:3, 3] = a
    np.testing.assert_allclose(T, expected, atol=1e-15)
    # a rotated by 90° about z: x_frame = y_in
    T = frame_from_points([0, 0, 0], [0, 2, 0], [-1, 1, 0])
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_world_frame_matches_model_md():
    rng = np.random.default_rng(1)
    pw1, pw2, pw3 = rng.uniform(-1, 1, (3, 3)) * 800 + [4000, -3000, 500]
    T_L_W = frame_from_points(pw3, pw1, pw2)
    x, y, z = model_md_frame(pw3, pw1, pw2)
    np.testing.assert_allclose(T_L_W[:3, :3], np.column_stack([x, y, z]), atol=1e-14)
    np.testing.assert_array_equal(T_L_W[:3, 3], pw3)
    np.testing.assert_array_equal(T_L_W[3], [0, 0, 0, 1])
    # p_in = T @ p_frame: the frame's points in frame coordinates
    T_W_L = np.linalg.inv(T_L_W)
    b_w = T_W_L @ np.r_[pw1, 1]
    c_w = T_W_L @ np.r_[pw2, 1]
    np.testing.assert_allclose(b_w[1:3], 0, atol=1e-9)
    assert b_w[0] > 0 and abs(c_w[2]) < 1e-9 and c_w[1] > 0


coord = st.floats(-6000.0, 6000.0, allow_nan=False)
point = st.tuples(coord, coord, coord).map(np.array)


@settings(max_examples=200, deadline=None)
@given(a=point, b=point, c=point)
def test_frame_is_proper_and_puts_points_in_place(a, b, c):
    ab, ac = b - a, c - a
    # three points at least 1 mm apart (a nest layout's are tens of mm): closer ones underflow
    assume(np.linalg.norm(ab) > 1.0 and np.linalg.norm(ac) > 1.0)
    assume(np.linalg.norm(np.cross(ab, ac)) > 1e-3 * np.linalg.norm(ab) * np.linalg.norm(ac))
    T = frame_from_points(a, b, c)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    b_f, c_f = R.T @ ab, R.T @ ac
    scale = max(np.linalg.norm(ab), np.linalg.norm(ac))
    assert b_f[0] > 0 and np.abs(b_f[1:]).max() < 1e-9 * scale
    assert c_f[1] > 0 and abs(c_f[2]) < 1e-9 * scale


def test_batched_equals_per_item():
    rng = np.random.default_rng(2)
    a, b, c = (rng.uniform(-1, 1, (7, 3)) * 500 + 5000 for _ in range(3))
    T = frame_from_points(a, b, c)
    assert T.shape == (7, 4, 4)
    for i in range(7):
        single = frame_from_points(a[i], b[i], c[i])
        assert single.shape == (4, 4)
        np.testing.assert_array_equal(T[i], single)


def test_broadcasting_and_nd_batches():
    rng = np.random.default_rng(3)
    a = rng.normal(size=3)
    b, c = rng.normal(size=(2, 5, 3))
    T = frame_from_points(a, b, c)
    assert T.shape == (5, 4, 4)
    np.testing.assert_array_equal(T[2], frame_from_points(a, b[2], c[2]))
    grid = rng.normal(size=(3, 2, 4, 3))
    assert frame_from_points(*grid).shape == (2, 4, 4, 4)
