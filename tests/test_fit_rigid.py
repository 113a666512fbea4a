"""Rigid fit (Kabsch with the reflection guard)."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from calib.fit import fit_rigid
from tests.support.reference_fits import quaternion_matrix, random_rotation, rigid_reference

quaternion = (
    st.tuples(*[st.floats(-1.0, 1.0)] * 4)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
    .map(lambda q: q / np.linalg.norm(q))
)
translation = st.tuples(*[st.floats(-6000.0, 6000.0)] * 3).map(np.array)


@settings(max_examples=100, deadline=None)
@given(q=quaternion, t=translation, seed=st.integers(0, 2**32 - 1))
def test_recovers_exact_transform(q, t, seed):
    R = quaternion_matrix(q)
    src = np.random.default_rng(seed).uniform(-300, 300, (6, 3)) + np.array([5000, 0, 0])
    fit = fit_rigid(src, src @ R.T + t)
    np.testing.assert_allclose(fit.R, R, atol=1e-12)
    np.testing.assert_allclose(fit.t, t, atol=1e-8)
    assert fit.rms < 1e-9
    assert np.linalg.det(fit.R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_array_equal(fit.T[:3, :3], fit.R)
    np.testing.assert_array_equal(fit.T[:3, 3], fit.t)


@settings(max_examples=100, deadline=None)
@given(q=quaternion, t=translation, seed=st.integers(0, 2**32 - 1), n=st.integers(3, 8))
def test_planar_points_give_a_proper_rotation(q, t, seed, n):
    # For planar sets the cross-covariance is rank 2 and the SVD's third singular
    # vectors have arbitrary signs: without the guard, half the cases return det −1.
    rng = np.random.default_rng(seed)
    src = np.column_stack([rng.uniform(-300, 300, (n, 2)), np.zeros(n)])
    src = src @ random_rotation(rng).T + [0, 5000, 0]
    assume(np.linalg.svd(src - src.mean(0), compute_uv=False)[1] > 1.0)
    R = quaternion_matrix(q)
    fit = fit_rigid(src, src @ R.T + t)
    assert np.linalg.det(fit.R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(fit.R, R, atol=1e-10)
    assert fit.rms < 1e-8


def test_mirrored_points_give_the_best_proper_rotation():
    rng = np.random.default_rng(4)
    src = rng.uniform(-300, 300, (10, 3))
    dst = src * [-1, 1, 1] + [5000, 5000, 0]
    # the unguarded Kabsch rotation is a reflection here
    xs, xd = src - src.mean(0), dst - dst.mean(0)
    u, _, vt = np.linalg.svd(xs.T @ xd)
    assert np.linalg.det(vt.T @ u.T) < 0
    fit = fit_rigid(src, dst)
    assert np.linalg.det(fit.R) == pytest.approx(1.0, abs=1e-12)
    best, _ = Rotation.align_vectors(xd, xs)
    np.testing.assert_allclose(fit.R, best.as_matrix(), atol=1e-10)
    assert fit.rms > 1.0


@pytest.mark.parametrize("seed, n, sigma, far", [(1, 3, 0.05, True), (2, 10, 0.05, True), (3, 50, 0.2, False)])
def test_null_space_reference(seed, n, sigma, far):
    rng = np.random.default_rng(seed)
    shift = rng.uniform(-1, 1, 3) * (5000.0 if far else 10.0)
    ref = rigid_reference(rng, n=n, sigma=sigma, translation=shift, src_offset=-shift)
    fit = fit_rigid(ref.src, ref.dst)
    np.testing.assert_allclose(fit.R, ref.R, atol=1e-10)
    np.testing.assert_allclose(fit.t, ref.t, atol=1e-6)
    np.testing.assert_allclose(fit.residuals, ref.residuals, atol=1e-9)
    rms = np.sqrt(np.mean(np.sum(ref.residuals**2, axis=1)))
    assert fit.rms == pytest.approx(rms, rel=1e-7)
    assert fit.cov.shape == (6, 6) and fit.n_points == n
