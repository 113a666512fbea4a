"""Line fit: null-space reference data, orientation along the point order."""

import numpy as np
import pytest

from calib.fit import fit_line
from tests.support.reference_fits import angle_between, line_reference, random_rotation


@pytest.mark.parametrize(
    "seed, n, length, sigma, far",
    [
        (1, 2, 100.0, 0.0, False),
        (2, 3, 200.0, 0.05, False),
        (3, 30, 500.0, 0.05, True),
        (4, 300, 800.0, 0.2, True),
        (5, 6, 50.0, 0.01, True),
    ],
)
def test_null_space_reference(seed, n, length, sigma, far):
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-1, 1, 3) * (5000.0 if far else 10.0)
    ref = line_reference(rng, n=n, length=length, sigma=sigma, rotation=random_rotation(rng), offset=offset)
    fit = fit_line(ref.points)
    assert angle_between(fit.direction, ref.direction) < 1e-8  # also checks the sign
    assert np.max(np.abs(fit.point - ref.point)) < 1e-6
    np.testing.assert_allclose(fit.residuals, ref.residuals, atol=1e-9)
    rms = np.sqrt(np.mean(np.sum(ref.residuals**2, axis=1)))
    assert fit.rms == pytest.approx(rms, rel=1e-7, abs=1e-12)
    np.testing.assert_allclose(np.cross(fit.u, fit.v), fit.direction, atol=1e-15)
    assert np.abs(fit.residuals @ fit.direction).max() < 1e-9


def test_direction_follows_point_order():
    rng = np.random.default_rng(7)
    ref = line_reference(rng, n=20, rotation=random_rotation(rng))
    assert fit_line(ref.points).direction @ ref.direction > 0
    assert fit_line(ref.points[::-1]).direction @ ref.direction < 0


def test_flipped():
    rng = np.random.default_rng(8)
    fit = fit_line(line_reference(rng, n=20, rotation=random_rotation(rng)).points)
    flip = fit.flipped()
    np.testing.assert_array_equal(flip.direction, -fit.direction)
    np.testing.assert_allclose(np.cross(flip.u, flip.v), flip.direction, atol=1e-15)
    np.testing.assert_allclose(np.diag(flip.cov), np.diag(fit.cov))
    assert np.isnan(fit_line([[0, 0, 0], [1, 2, 3]]).cov).all()
