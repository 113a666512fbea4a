"""The χ² and F distributions' tails and quantiles the fits are judged by, from
:mod:`scipy.special` (importing :mod:`scipy.stats` for them would cost every stage process
half a second: its import is about that of the rest of scipy together).

Each equals its :mod:`scipy.stats` counterpart to rounding (``tests/test_quantiles.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

__all__ = ["chi2_isf", "chi2_ppf", "chi2_sf", "f_ppf"]

Array = NDArray[np.float64]


def chi2_ppf(p: ArrayLike, dof: ArrayLike) -> Array:
    """The χ² quantile: ``x`` with P(χ²_dof ≤ x) = ``p`` (``scipy.stats.chi2.ppf``).

    >>> round(float(chi2_ppf(0.95, 3)), 4)
    7.8147
    """
    return np.asarray(2.0 * special.gammaincinv(0.5 * np.asarray(dof, dtype=float), p), dtype=np.float64)


def chi2_isf(a: ArrayLike, dof: ArrayLike) -> Array:
    """The χ² upper quantile: ``x`` with P(χ²_dof > x) = ``a`` (``scipy.stats.chi2.isf``).

    >>> round(float(chi2_isf(0.05, 3)), 4)
    7.8147
    """
    return np.asarray(2.0 * special.gammainccinv(0.5 * np.asarray(dof, dtype=float), a), dtype=np.float64)


def chi2_sf(x: ArrayLike, dof: ArrayLike) -> Array:
    """P(χ²_dof > ``x``) (``scipy.stats.chi2.sf``).

    >>> round(float(chi2_sf(7.8147, 3)), 4)
    0.05
    """
    return np.asarray(special.gammaincc(0.5 * np.asarray(dof, dtype=float), 0.5 * np.asarray(x, dtype=float)))


def f_ppf(p: ArrayLike, dfn: ArrayLike, dfd: ArrayLike) -> Array:
    """The F quantile: ``x`` with P(F_{dfn, dfd} ≤ x) = ``p`` (``scipy.stats.f.ppf``).

    >>> round(float(f_ppf(0.95, 4, 20)), 4)
    2.8661
    """
    return np.asarray(special.fdtri(dfn, dfd, p), dtype=np.float64)
