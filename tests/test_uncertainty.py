"""The predicted SMR position uncertainty: first-order propagation, checked by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from calib.iso.program import iso_program
from calib.kinematics import smr_positions
from calib.model import JOINTS
from calib.uncertainty import (
    box_grid,
    expanded,
    parameter_covariance,
    position_covariance,
    smr_jacobian,
    uncertainty_map,
)


def test_box_grid_spans_the_box_x_fastest() -> None:
    g = box_grid([10.0, 0.0, 100.0], [5.0, 2.0, 1.0], counts=(3, 2, 2))
    assert g.shape == (12, 3)
    np.testing.assert_allclose(g[:3], [[5, -2, 99], [10, -2, 99], [15, -2, 99]])
    np.testing.assert_allclose(g.min(axis=0), [5, -2, 99]) and np.testing.assert_allclose(g.max(axis=0), [15, 2, 101])
    np.testing.assert_allclose(box_grid([0, 0, 0], [1, 1, 1], (2, 2, 2), scale=3.0).max(axis=0), [3, 3, 3])


@pytest.mark.parametrize(("diag", "U"), [((4.0, 1.0, 0.25), 4.0), ((0.0, 0.0, 0.0), 0.0), ((1e-6, 9e-6, 0.0), 6e-3)])
def test_expanded_is_k_times_the_largest_sigma(diag, U) -> None:
    assert expanded(np.diag(diag)[None])[0] == pytest.approx(U)


def test_a_world_translation_moves_every_point_by_itself(nominal) -> None:
    q = np.array([[0.0, -20.0, -40.0, -20.0, -40.0, 0.0], [50.0, -10.0, -30.0, -15.0, -35.0, 10.0]])
    J = smr_jacobian(nominal, ["x_W", "y_W", "z_W"], q)
    assert J.shape == (2, 3, 3)
    # a translation of the world frame's vector moves Φ_0, so every point, by the same vector
    np.testing.assert_allclose(np.abs(np.linalg.det(J)), 1.0, atol=1e-9)
    np.testing.assert_allclose(J[0], J[1], atol=1e-9)
    U = expanded(position_covariance(J, np.diag([0.01**2, 0.02**2, 0.005**2])))
    np.testing.assert_allclose(U, 0.04, rtol=1e-6)


def test_parameter_covariance_reads_the_cov_rows() -> None:
    import pandas as pd

    names = ("a", "b", "c")
    table = pd.DataFrame(
        {"parameter": ["a", "b", "c"], "cov": [np.array([4.0, 1.0, np.nan]), np.array([1.0, 9.0, np.nan]), None]}
    )
    est, cov = parameter_covariance(table, names)
    assert est == ("a", "b")
    np.testing.assert_array_equal(cov, [[4.0, 1.0], [1.0, 9.0]])


def test_first_order_propagation_matches_monte_carlo(fixture_result) -> None:
    """At the ISO points, U from J C Jᵀ is what 4000 draws of the parameters give (±8 %)."""
    fit = fixture_result.ident.end_effector
    names, cov = fit.estimated
    model = fixture_result.ident.calibrated
    program = iso_program(model, fixture_result.campaign.iso)
    q = program.drop_duplicates("point")[list(JOINTS)].to_numpy(float)
    U = expanded(position_covariance(smr_jacobian(model, names, q), cov))
    rng = np.random.default_rng(7)
    draws = rng.multivariate_normal(np.array([model[n] for n in names]), cov, size=4000)
    p = np.stack([smr_positions(model.replace(**dict(zip(names, d))), q, world=True) for d in draws])
    empirical = expanded(np.stack([np.cov(p[:, i, :].T) for i in range(len(q))]))
    np.testing.assert_allclose(empirical, U, rtol=0.08)
    assert 0.001 < U.max() < 0.05  # a few µm to tens of µm: what a calibrated robot is known to


def test_uncertainty_map_over_the_iso_box(fixture_result) -> None:
    fit = fixture_result.ident.end_effector
    names, cov = fit.estimated
    iso = fixture_result.campaign.iso
    m = uncertainty_map(fixture_result.ident.calibrated, names, cov, iso, counts=(5, 3, 3))
    assert list(m.columns) == ["x", "y", "z", "U"] and len(m) == 45
    assert (m["U"] > 0).all() and m["U"].max() < 0.05
    wide = uncertainty_map(fixture_result.ident.calibrated, names, cov, iso, scale=2.0, counts=(5, 3, 3))
    assert len(wide) <= 45 and wide["U"].max() >= m["U"].max() * 0.9
