"""The column-scaled SVD finds planted null directions and the convention removes them."""

from __future__ import annotations

import numpy as np
import pytest

from calib.identify.identifiability import describe, null_basis, scaled_svd


def _jacobian(rng: np.random.Generator, m: int = 60) -> np.ndarray:
    """Columns a … e of very different scales; d = 2 a − 3 b (a planted null direction), e unused."""
    J = rng.normal(size=(m, 5)) * np.array([1.0, 50.0, 1e-3, 1.0, 0.0])
    J[:, 3] = 2.0 * J[:, 0] - 3.0 * J[:, 1]
    return J


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_planted_null_directions_are_found(seed: int) -> None:
    J = _jacobian(np.random.default_rng(seed))
    r = scaled_svd(J, list("abcde"))
    assert r.null_mask().tolist() == [False, False, False, True, True]
    assert r.condition == float("inf")
    assert r.scale[4] == 0.0
    # every null direction leaves J unchanged
    for direction in r.directions[r.null_mask()]:
        assert np.abs(J @ direction).max() < 1e-9 * np.abs(J).max()


def test_null_basis_moves_one_fixed_parameter_each() -> None:
    J = _jacobian(np.random.default_rng(4))
    r = scaled_svd(J, list("abcde"))
    basis = null_basis(r, ["d", "e"])
    # d = 2a − 3b: a unit of d is undone by −2 of a and +3 of b
    assert basis[0] == pytest.approx([-2.0, 3.0, 0.0, 1.0, 0.0], abs=1e-9)
    assert basis[1] == pytest.approx([0.0, 0.0, 0.0, 0.0, 1.0], abs=1e-9)
    assert describe(basis[0], r.names, normalise=False) == "−2 a +3 b +1 d"
    assert describe(basis[0], r.names) == "−0.667 a +1 b +0.333 d"


def test_fixing_the_wrong_parameters_is_refused() -> None:
    r = scaled_svd(_jacobian(np.random.default_rng(5)), list("abcde"))
    with pytest.raises(ValueError, match="2 null direction"):
        null_basis(r, ["d"])
    with pytest.raises(ValueError, match="does not remove every null direction"):
        null_basis(r, ["c", "e"])


def test_column_scaling_makes_units_irrelevant() -> None:
    """Rescaling a column (mm to µm) changes neither the singular values nor the verdict."""
    J = np.random.default_rng(6).normal(size=(30, 3))
    a = scaled_svd(J, ["x", "y", "z"])
    b = scaled_svd(J * np.array([1.0, 1000.0, 1.0]), ["x", "y", "z"])
    assert a.singular_values == pytest.approx(b.singular_values, rel=1e-12)
    assert a.condition == pytest.approx(b.condition, rel=1e-12)
    assert not a.null_mask().any()


def test_shape_is_checked() -> None:
    with pytest.raises(ValueError, match=r"J must be \(m, 2\) for 2 names, got shape \(4, 3\)"):
        scaled_svd(np.zeros((4, 3)), ["a", "b"])


def test_outlier_threshold_is_the_chi2_quantile() -> None:
    from scipy import stats

    from calib.fit.robust import CHI2_QUANTILES, FAMILY_ALPHA, OUTLIER_P
    from calib.identify.endeffector import OUTLIER_CHI2

    # Šidák: 1 % of clean campaigns of 5 000 shots lose any shot at all
    assert 1 - (1 - OUTLIER_P) ** 5000 == pytest.approx(FAMILY_ALPHA, rel=1e-9)
    assert OUTLIER_P == pytest.approx(2.01e-6, rel=1e-3)
    for dof, q in CHI2_QUANTILES.items():
        assert q == pytest.approx(stats.chi2.isf(OUTLIER_P, dof), abs=1e-5)
    assert OUTLIER_CHI2 == CHI2_QUANTILES[3]
