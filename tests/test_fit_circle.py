"""3D circle fit: null-space reference data, orientation, arc span."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.fit import CircleFit, fit_circle
from tests.support.reference_fits import angle_between, circle_reference, random_rotation

POS_TOL = 1e-6  # mm
ANGLE_TOL = 1e-8  # rad
FAR = 5000.0  # mm, a tracker-to-robot distance


def assert_matches(fit: CircleFit, ref) -> None:
    assert np.max(np.abs(fit.centre - ref.centre)) < POS_TOL
    assert abs(fit.radius - ref.radius) < POS_TOL
    assert angle_between(fit.normal, ref.normal) < ANGLE_TOL
    np.testing.assert_allclose(fit.residuals, ref.residuals, atol=1e-9)
    assert fit.rms == pytest.approx(np.sqrt(np.mean(np.sum(ref.residuals**2, axis=1))), rel=1e-7)
    assert fit.n_points == len(ref.points)
    assert fit.arc_deg == pytest.approx(ref.arc_deg, abs=1e-6)


@pytest.mark.parametrize(
    "seed, n, radius, arc_deg, sigma, far",
    [
        (1, 8, 50.0, 60.0, 0.05, False),
        (2, 20, 150.0, 90.0, 0.05, True),
        (3, 40, 300.0, 30.0, 0.02, True),
        (4, 60, 250.0, 22.0, 0.01, True),  # the short L_i4 arc about D_i
        (5, 12, 80.0, 360.0, 0.1, True),  # full circle
        (6, 25, 120.0, 200.0, 0.05, True),
        (7, 66, 400.0, 130.0, 0.2, True),  # the paper's 2° steps over 130°
        (8, 4, 60.0, 45.0, 0.05, True),  # 8 residuals, 6 parameters
    ],
)
def test_null_space_reference(seed, n, radius, arc_deg, sigma, far):
    rng = np.random.default_rng(seed)
    rotation = random_rotation(rng)
    offset = rng.uniform(-1, 1, 3) * (FAR if far else 10.0)
    ref = circle_reference(
        rng,
        n=n,
        radius=radius,
        arc_deg=arc_deg,
        sigma=sigma,
        rotation=rotation,
        offset=offset,
        start_deg=rng.uniform(0, 360),
    )
    assert_matches(fit_circle(ref.points, min_arc_deg=20.0), ref)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1), radius=st.floats(20.0, 500.0), arc_deg=st.floats(25.0, 359.0), n=st.integers(6, 40)
)
def test_null_space_reference_any_pose(seed, radius, arc_deg, n):
    rng = np.random.default_rng(seed)
    offset = rng.normal(size=3)
    offset *= FAR / np.linalg.norm(offset)
    ref = circle_reference(
        rng,
        n=n,
        radius=radius,
        arc_deg=arc_deg,
        sigma=0.02,
        rotation=random_rotation(rng),
        offset=offset,
        start_deg=rng.uniform(0, 360),
    )
    assert_matches(fit_circle(ref.points, min_arc_deg=20.0), ref)


def test_three_points_are_exact_with_undetermined_covariance():
    rng = np.random.default_rng(11)
    ref = circle_reference(
        rng, n=3, radius=70.0, arc_deg=120.0, sigma=0.0, rotation=random_rotation(rng), offset=(FAR, -FAR, 100.0)
    )
    fit = fit_circle(ref.points, min_arc_deg=20.0)
    assert_matches(fit, ref)
    assert np.isnan(fit.cov).all()


def test_normal_follows_traced_direction():
    rng = np.random.default_rng(12)
    ref = circle_reference(
        rng, n=15, radius=90.0, arc_deg=100.0, sigma=0.05, rotation=random_rotation(rng), offset=(FAR, 0, 0)
    )
    fwd, back = fit_circle(ref.points, min_arc_deg=20.0), fit_circle(ref.points[::-1], min_arc_deg=20.0)
    assert angle_between(fwd.normal, ref.normal) < ANGLE_TOL
    assert angle_between(back.normal, -ref.normal) < ANGLE_TOL
    np.testing.assert_allclose(back.centre, fwd.centre, atol=POS_TOL)
    np.testing.assert_allclose(back.residuals[::-1] * [1, -1], fwd.residuals, atol=1e-9)
    # Reversing n reverses its covariance with the centre and radius, not its own block.
    sign = np.r_[np.ones(3), -np.ones(3), 1.0]
    np.testing.assert_allclose(back.cov, sign[:, None] * fwd.cov * sign, rtol=1e-6, atol=1e-6 * np.abs(fwd.cov).max())


def test_covariance_layout():
    rng = np.random.default_rng(13)
    ref = circle_reference(
        rng, n=30, radius=100.0, arc_deg=90.0, sigma=0.05, rotation=random_rotation(rng), offset=(FAR, FAR, 0)
    )
    fit = fit_circle(ref.points, min_arc_deg=20.0)
    assert fit.cov.shape == (7, 7)
    np.testing.assert_allclose(fit.cov, fit.cov.T, rtol=1e-12, atol=0)
    normal_block = fit.cov[3:6, 3:6]
    # Tangent space: rank 2, nothing along the normal itself.
    assert np.linalg.matrix_rank(normal_block, tol=1e-9 * np.abs(normal_block).max()) == 2
    assert np.abs(normal_block @ fit.normal).max() < 1e-12 * np.abs(normal_block).max() + 1e-30
    assert np.all(np.linalg.eigvalsh(fit.cov) > -1e-12 * np.abs(fit.cov).max())


@pytest.mark.parametrize(
    "n, arc_deg, expected",
    [(10, 25.0, 25.0), (20, 90.0, 90.0), (30, 180.0, 180.0), (31, 300.0, 300.0), (12, 360.0, 330.0)],
)
def test_arc_span(n, arc_deg, expected):
    rng = np.random.default_rng(14)
    ref = circle_reference(
        rng, n=n, radius=100.0, arc_deg=arc_deg, sigma=0.0, start_deg=170.0
    )  # crosses ±180°, where atan2 wraps
    perm = rng.permutation(n)
    fit = fit_circle(ref.points[perm], min_arc_deg=20.0)  # span does not depend on the order
    assert fit.arc_deg == pytest.approx(expected, abs=1e-6)


def test_min_arc_is_configurable():
    rng = np.random.default_rng(15)
    ref = circle_reference(rng, n=20, radius=200.0, arc_deg=15.0, sigma=0.001)
    fit = fit_circle(ref.points, min_arc_deg=10.0)
    assert fit.arc_deg == pytest.approx(15.0, abs=1e-6)


def test_result_is_frozen():
    ref = circle_reference(np.random.default_rng(16), n=10, radius=50.0, arc_deg=90.0)
    fit = fit_circle(ref.points, min_arc_deg=20.0)
    with pytest.raises(AttributeError):
        fit.radius = 1.0
    with pytest.raises(ValueError):
        fit.centre[0] = 1.0
