"""The radius that holds a position's error with a stated probability.

A position's error e ~ N(0, C) in 3D: the radius U with P(|e| ≤ U) = p is the p-quantile of
|e|, where |e|² = Σ λ_i z_i² (λ the eigenvalues of C, z standard normal). For one dominant
direction U = 1.96·√λ_max (the k = 2 of one number); for an isotropic C it is 2.80·σ, so
"k·√λ_max", the expanded uncertainty of the worst direction, holds a 3D error only 74 % of the
time. The quantile is that of the scaled χ² with the same mean and variance as |e|²
(Welch–Satterthwaite: c·χ²_ν, c = Σλ²/Σλ, ν = (Σλ)²/Σλ²), exact for one direction and for an
isotropic C and within about 1 % of the exact quantile in between (tested against sampling).

>>> import numpy as np
>>> float(np.round(coverage_radius(np.eye(3)[None])[0], 2))  # isotropic, σ = 1
2.8
>>> float(np.round(coverage_radius(np.diag([1.0, 0.0, 0.0])[None])[0], 3))  # one direction
1.96
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.fit.quantiles import chi2_ppf
from calib.limits import COVERAGE

__all__ = ["coverage_radius", "expanded"]

Array = NDArray[np.float64]


def coverage_radius(C: ArrayLike, p: float = COVERAGE) -> Array:
    """``U : (n,)``, the radius holding a 3D error ~ N(0, C) with probability ``p``, for ``C : (n, 3, 3)``."""
    lam = np.clip(np.linalg.eigvalsh(np.asarray(C, dtype=float)), 0.0, None)
    a = lam.sum(axis=-1)
    b = (lam**2).sum(axis=-1)
    out = np.zeros(a.shape)
    ok = a > 0
    c = b[ok] / a[ok]
    nu = a[ok] ** 2 / b[ok]
    out[ok] = np.sqrt(c * chi2_ppf(p, nu))
    return out


def expanded(C_p: ArrayLike, k: float = 2.0) -> Array:
    """``k·sqrt(λ_max) : (n,)``: the expanded uncertainty of the worst-known direction of ``C_p : (n, 3, 3)``.

    The uncertainty of one number measured along that direction; not the radius that holds a
    3D error (:func:`coverage_radius`).

    >>> expanded(np.diag([4.0, 1.0, 0.25])[None])  # λ_max = 4 → U = 2·2
    array([4.])
    """
    lam = np.linalg.eigvalsh(np.asarray(C_p, dtype=float))
    return k * np.sqrt(np.clip(lam[..., -1], 0.0, None))
