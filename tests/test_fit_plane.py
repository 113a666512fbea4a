"""Plane fit: null-space reference data, flipping."""

import numpy as np
import pytest

from calib.fit import fit_plane
from tests.support.reference_fits import angle_between, plane_reference, random_rotation


def aligned(fit, normal):
    return fit if fit.normal @ normal > 0 else fit.flipped()


@pytest.mark.parametrize(
    "seed, n, sigma, far",
    [(1, 3, 0.0, False), (2, 4, 0.05, False), (3, 30, 0.05, True), (4, 200, 0.2, True), (5, 10, 0.01, True)],
)
def test_null_space_reference(seed, n, sigma, far):
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-1, 1, 3) * (5000.0 if far else 10.0)
    ref = plane_reference(rng, n=n, sigma=sigma, rotation=random_rotation(rng), offset=offset)
    fit = aligned(fit_plane(ref.points), ref.normal)
    assert angle_between(fit.normal, ref.normal) < 1e-8
    assert np.max(np.abs(fit.point - ref.point)) < 1e-6
    np.testing.assert_allclose(fit.residuals, ref.residuals, atol=1e-9)
    assert fit.rms == pytest.approx(np.sqrt(np.mean(ref.residuals**2)), rel=1e-7, abs=1e-12)
    assert fit.n_points == n
    np.testing.assert_allclose(np.cross(fit.u, fit.v), fit.normal, atol=1e-15)


def test_three_points_have_undetermined_covariance():
    fit = fit_plane([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert np.isnan(fit.cov).all()


def test_flipped():
    rng = np.random.default_rng(6)
    ref = plane_reference(rng, n=20, rotation=random_rotation(rng))
    fit = fit_plane(ref.points)
    flip = fit.flipped()
    np.testing.assert_array_equal(flip.normal, -fit.normal)
    np.testing.assert_array_equal(flip.residuals, -fit.residuals)
    np.testing.assert_allclose(np.cross(flip.u, flip.v), flip.normal, atol=1e-15)
    np.testing.assert_allclose(np.diag(flip.cov), np.diag(fit.cov))
    np.testing.assert_allclose(flip.flipped().cov, fit.cov)
