"""Covariance honesty: Monte Carlo scatter of the estimates against the reported covariance."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calib.fit import fit_circle, fit_line, fit_plane, fit_rigid
from tests.support.reference_fits import circle_angles, random_rotation

N_RUNS = 300
SIGMA = 0.01  # mm
FAR = np.array([5000.0, -2000.0, 800.0])


def assert_cov_agrees(samples, reported, std_rtol=0.25):
    """Sample scatter (N, k) against the mean reported covariance (k, k).

    Standard deviations within `std_rtol` (a sample std scatters by 1/sqrt(2N), 4% at
    N = 300); correlations within 4 sampling standard deviations, (1 − ρ²)/sqrt(N).
    """
    sample_cov = np.cov(samples, rowvar=False)
    s_std, r_std = np.sqrt(np.diag(sample_cov)), np.sqrt(np.diag(reported))
    np.testing.assert_allclose(s_std / r_std, 1.0, atol=std_rtol)
    s_corr = sample_cov / np.outer(s_std, s_std)
    r_corr = reported / np.outer(r_std, r_std)
    tol = 4.0 * (1.0 - r_corr**2) / np.sqrt(len(samples)) + 0.02
    assert np.all(np.abs(s_corr - r_corr) <= tol), np.abs(s_corr - r_corr) / tol


def noisy(rng, exact):
    return exact + rng.normal(scale=SIGMA, size=exact.shape)


@pytest.mark.parametrize("arc_deg", [90.0, 40.0])
def test_circle(arc_deg):
    rng = np.random.default_rng(1)
    R = random_rotation(rng)
    radius, n = 100.0, 25
    th = circle_angles(n, arc_deg)
    e1, e2, _normal = R.T
    exact = FAR + radius * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
    tangent = np.column_stack([e1, e2])
    samples, covs = [], []
    for _ in range(N_RUNS):
        fit = fit_circle(noisy(rng, exact), min_arc_deg=20.0)
        # (centre, radius, normal in the true tangent plane)
        samples.append(np.r_[fit.centre, fit.radius, tangent.T @ fit.normal])
        m = np.zeros((6, 7))
        m[:3, :3], m[3, 6], m[4:, 3:6] = np.eye(3), 1.0, tangent.T
        covs.append(m @ fit.cov @ m.T)
    samples, reported = np.array(samples), np.mean(covs, axis=0)
    assert_cov_agrees(samples, reported)
    # and unbiased to well within the scatter
    bias = samples.mean(0) - np.r_[FAR, radius, 0, 0]
    assert np.all(np.abs(bias) < 4 * np.sqrt(np.diag(reported) / N_RUNS))


def test_plane():
    rng = np.random.default_rng(2)
    R = random_rotation(rng)
    u, v, normal = R.T
    local = np.column_stack([rng.uniform(-1, 1, (20, 2)) * [300, 100], np.zeros(20)])
    exact = FAR + local @ R.T
    centroid = exact.mean(0)
    samples, covs = [], []
    for _ in range(N_RUNS):
        fit = fit_plane(noisy(rng, exact))
        fit = fit if fit.normal @ normal > 0 else fit.flipped()
        # tilt α about u moves n by −α v, tilt β about v by +β u
        samples.append([(fit.point - centroid) @ normal, -(fit.normal @ v), fit.normal @ u])
        sign = np.sign([1.0, fit.u @ u, fit.v @ v])  # fitted basis vs the true one
        covs.append(sign[:, None] * fit.cov * sign)
    assert_cov_agrees(np.array(samples), np.mean(covs, axis=0))


def test_line():
    rng = np.random.default_rng(3)
    R = random_rotation(rng)
    u, v, d = R.T
    t = np.linspace(-300, 300, 15)
    exact = FAR + t[:, None] * d
    samples, covs = [], []
    for _ in range(N_RUNS):
        fit = fit_line(noisy(rng, exact))
        # offsets of the point along u, v; tilt b_u about u moves d by −b_u v, b_v by +b_v u
        samples.append([(fit.point - FAR) @ u, (fit.point - FAR) @ v, -(fit.direction @ v), fit.direction @ u])
        s = np.sign([fit.u @ u, fit.v @ v])
        sign = np.r_[s, s]
        covs.append(sign[:, None] * fit.cov * sign)
    assert_cov_agrees(np.array(samples), np.mean(covs, axis=0))


def test_rigid():
    rng = np.random.default_rng(4)
    R, t = random_rotation(rng), FAR
    src = rng.uniform(-200, 200, (8, 3))
    exact = src @ R.T + t
    samples, covs = [], []
    for _ in range(N_RUNS):
        fit = fit_rigid(src, noisy(rng, exact))
        omega = Rotation.from_matrix(fit.R @ R.T).as_rotvec()  # left perturbation
        samples.append(np.r_[fit.t, omega])
        covs.append(fit.cov)
    assert_cov_agrees(np.array(samples), np.mean(covs, axis=0))
