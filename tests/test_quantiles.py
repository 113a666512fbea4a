"""The fits' χ² and F tails and quantiles (calib.fit.quantiles) against scipy.stats's own."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from calib.fit import quantiles

PROBABILITIES = st.floats(min_value=1e-9, max_value=1 - 1e-9)
DOF = st.floats(min_value=0.5, max_value=5000.0)


@settings(max_examples=200, deadline=None)
@given(p=PROBABILITIES, dof=DOF)
def test_chi2_quantiles_are_scipy_stats(p: float, dof: float) -> None:
    assert quantiles.chi2_ppf(p, dof) == pytest.approx(stats.chi2.ppf(p, dof), rel=1e-10)
    assert quantiles.chi2_isf(p, dof) == pytest.approx(stats.chi2.isf(p, dof), rel=1e-10)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=1e4), dof=DOF)
def test_chi2_tail_is_scipy_stats(x: float, dof: float) -> None:
    assert quantiles.chi2_sf(x, dof) == pytest.approx(stats.chi2.sf(x, dof), rel=1e-9, abs=1e-300)


@settings(max_examples=200, deadline=None)
@given(p=st.floats(min_value=1e-6, max_value=1 - 1e-6), dfn=st.integers(1, 2000), dfd=st.integers(1, 2000))
def test_f_quantile_is_scipy_stats(p: float, dfn: int, dfd: int) -> None:
    assert quantiles.f_ppf(p, dfn, dfd) == pytest.approx(stats.f.ppf(p, dfn, dfd), rel=1e-9)


@pytest.mark.parametrize(
    ("p", "dof", "by_hand"),
    [
        (0.95, 2, -2 * np.log(0.05)),  # χ²₂ is exponential with mean 2
        (0.5, 2, 2 * np.log(2.0)),
        (0.6826894921370859, 1, 1.0),  # χ²₁ ≤ 1 is |N(0, 1)| ≤ 1
    ],
)
def test_chi2_quantiles_by_hand(p: float, dof: int, by_hand: float) -> None:
    assert float(quantiles.chi2_ppf(p, dof)) == pytest.approx(by_hand, rel=1e-12)
    assert float(quantiles.chi2_sf(by_hand, dof)) == pytest.approx(1 - p, rel=1e-12)


def test_arrays_go_through_elementwise() -> None:
    nu = np.array([1.0, 2.5, 30.0])
    np.testing.assert_allclose(quantiles.chi2_ppf(0.95, nu), stats.chi2.ppf(0.95, nu), rtol=1e-12)


def test_no_stage_module_imports_scipy_stats() -> None:
    # the point of the module: the stage processes' preload without scipy.stats (half a second)
    import subprocess
    import sys

    from calib.runtime.runner import PRELOAD

    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in PRELOAD)
    code += "print('scipy.stats' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
