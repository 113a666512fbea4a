"""The carriage beyond the tool poses' travel: a term of the budget (:mod:`calib.uncertainty.budget`).

The carriage's map (:mod:`calib.identify.carriage_map`) is fitted over the q1 range of the tool
poses and held at its ends beyond them: no shot of the tool says how the carriage moves there.
The guide session does say how its own SMR moves there, over the whole travel: the smooth path
of its shots about the model's straight guide, ``g(q1)`` (:func:`guide_path`). Beyond the tool
poses the held map misses what the carriage's path does after the span's end; the guide SMR
saw it change by ``Δ(q1) = g(q1) − g(q1_end)`` (:func:`beyond_shift`). The tool sees the same
straightness, and the carriage's rotations at another lever arm, which no session measures
beyond the tool poses; so Δ is not added to the map (on the simulated robots that was as often
worse as better), but taken as the standard uncertainty, per axis of Φ_0, of the held map there
(:func:`beyond_covariance`): zero within the tool poses' travel, as large as the guide's own
bend beyond it.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import ArrayLike, NDArray

__all__ = ["MAX_DEGREE", "beyond_covariance", "beyond_shift", "guide_path"]

Array = NDArray[np.float64]

#: the highest Legendre degree of the guide's path (as the carriage map's: waves down to about a
#: quarter of the travel); the degree of each axis is chosen by the Bayesian information criterion
MAX_DEGREE = 8


def guide_path(q1: ArrayLike, r_0: ArrayLike, max_degree: int = MAX_DEGREE) -> Array:
    """``(m, 3)``: the smooth path of the guide SMR's residuals ``r_0 : (m, 3)`` (Φ_0, mm) about
    the model's straight guide, at their ``q1 : (m,)`` (mm): per axis a Legendre series over
    the shots' q1 range, of the degree (0 … ``max_degree``, fewer than the shots) the Bayesian
    information criterion chooses, evaluated at ``q1``.

    Examples
    --------
    >>> q1 = np.linspace(-300.0, 300.0, 25)
    >>> bow = np.column_stack([0 * q1, 0.03 * (q1 / 300.0) ** 2, 0 * q1])
    >>> bool(np.allclose(guide_path(q1, bow), bow))
    True
    """
    q = np.asarray(q1, dtype=float)
    r = np.asarray(r_0, dtype=float).reshape(-1, 3)
    n = len(q)
    lo, hi = float(q.min()), float(q.max())
    u = (q - 0.5 * (lo + hi)) / max(0.5 * (hi - lo), 1e-9)
    out = np.empty_like(r)
    for a in range(3):
        best: tuple[float, Array] | None = None
        for d in range(0, min(max_degree, n - 2) + 1):
            V = legendre.legvander(u, d)
            coef, *_ = np.linalg.lstsq(V, r[:, a], rcond=None)
            rss = max(float(np.sum((r[:, a] - V @ coef) ** 2)), 1e-30)
            bic = n * np.log(rss / n) + (d + 1) * np.log(n)
            if best is None or bic < best[0]:
                best = (bic, V @ coef)
        assert best is not None
        out[:, a] = best[1]
    return out


def beyond_shift(path: ArrayLike, span: tuple[float, float], q1: ArrayLike) -> Array:
    """``(n, 3)``: ``Δ(q1) = g(q1) − g(q1 clipped to span)`` (Φ_0, mm) at commanded ``q1 : (n,)``.

    ``path : (m, 4)``: ``q1, g_x, g_y, g_z`` (:func:`guide_path` at the guide's shots), between
    which g is linear and beyond which it is held; ``span``: the tool poses' q1 range (mm),
    where the carriage's map ends. Zero within the span, and without a path.

    Examples
    --------
    >>> path = np.array([[-300.0, 0, 0.02, 0], [-200.0, 0, 0.0, 0], [200.0, 0, 0.0, 0], [300.0, 0, -0.01, 0]])
    >>> beyond_shift(path, (-200.0, 200.0), [-250.0, 0.0, 300.0, 350.0])[:, 1].round(3).tolist()
    [0.01, 0.0, -0.01, -0.01]
    """
    q = np.atleast_1d(np.asarray(q1, dtype=float))
    p = np.asarray(path, dtype=float).reshape(-1, 4)
    lo, hi = span
    if len(p) < 2 or not (np.isfinite(lo) and np.isfinite(hi)):
        return np.zeros((len(q), 3))
    p = p[np.argsort(p[:, 0], kind="stable")]
    end = np.clip(q, lo, hi)
    g = [p[:, 1 + a] for a in range(3)]
    return np.column_stack([np.interp(q, p[:, 0], g_a) - np.interp(end, p[:, 0], g_a) for g_a in g])


def beyond_covariance(path: ArrayLike, span: tuple[float, float], R_W0: ArrayLike, q1: ArrayLike) -> Array:
    """``(n, 3, 3)``: the term's covariance in Φ_W at commanded ``q1 : (n,)``: ``R_W0 diag(Δ²) R_W0ᵀ``
    with Δ of :func:`beyond_shift` (each axis of Φ_0 its own standard uncertainty, mm²)."""
    d = beyond_shift(path, span, q1)
    R = np.asarray(R_W0, dtype=float)
    return np.asarray(np.einsum("ij,nj,kj->nik", R, d**2, R), dtype=np.float64)
