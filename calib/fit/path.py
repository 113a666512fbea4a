"""A smooth path through points along a line: the line, and the offsets across it as
Legendre series of the position along it.

A carriage on a real guide does not run on a straight line: it moves off it by tens of µm,
smoothly (a bow, an S, a long wave; docs/MODEL.md, "Errors outside the geometric model").
Shots of its SMR are judged for gross errors against such a path, not against the line, so
that a guide that is not straight is told apart from scatter.

Examples
--------
>>> t = np.linspace(-300.0, 300.0, 25)
>>> bow = 0.05 * (1 - (t / 300.0) ** 2)  # 50 µm at the middle
>>> pts = np.column_stack([t, bow, np.zeros_like(t)])
>>> path = fit_path(pts, degree=2)
>>> float(np.abs(path_offsets(path, pts)).max()) < 1e-12
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import NDArray

from calib.fit.errors import FitError
from calib.fit.line import LineFit, fit_line

__all__ = ["PathFit", "choose_degree", "fit_path", "path_degree", "path_leverage", "path_offsets"]

Array = NDArray[np.float64]

#: the highest degree of the offsets' series: a bow is 2, an S 3, a wave of one and a half
#: periods over the travel 8 to 10
MAX_DEGREE = 10
#: points per coefficient the series needs at least (below, a lower degree is used)
POINTS_PER_TERM = 2


@dataclass(frozen=True)
class PathFit:
    """Result of :func:`fit_path`.

    line : the least-squares line of the points used (:class:`calib.fit.line.LineFit`).
    centre, half : the position along the line mapped to [-1, 1]: ``x = (t - centre) / half``
        with ``t = (p - line.point) · line.direction`` (mm).
    coef : (degree + 1, 2) Legendre coefficients of the offsets along ``line.u``, ``line.v`` (mm).
    """

    line: LineFit
    centre: float
    half: float
    coef: Array

    @property
    def degree(self) -> int:
        return len(self.coef) - 1

    def design(self, pts: Array) -> Array:
        """``(n, degree + 1)``: the Legendre polynomials at each point's position along the line."""
        t = (np.asarray(pts, dtype=float) - self.line.point) @ self.line.direction
        return np.asarray(legendre.legvander((t - self.centre) / self.half, self.degree), dtype=np.float64)


def path_degree(n: int) -> int:
    """The series' degree for ``n`` points: :data:`MAX_DEGREE`, or fewer for few points (one at
    least: a line's own offset and tilt).

    >>> path_degree(25), path_degree(12), path_degree(5)
    (10, 5, 1)
    """
    return int(max(1, min(MAX_DEGREE, n // POINTS_PER_TERM - 1)))


def fit_path(pts: Array, degree: int | None = None) -> PathFit:
    """The smooth path through ``pts : (n, 3)`` (mm): their line, and the offsets across it as
    Legendre series of degree ``degree`` (:func:`path_degree` of n by default) in the position
    along it, by least squares. Raises FitError for points that give no line, or too few
    points for the degree."""
    pts = np.asarray(pts, dtype=float)
    line = fit_line(pts)
    d = path_degree(len(pts)) if degree is None else int(degree)
    if len(pts) < d + 2:
        raise FitError(f"a smooth path of degree {d} needs at least {d + 2} points, got {len(pts)}")
    t = (pts - line.point) @ line.direction
    lo, hi = float(t.min()), float(t.max())
    half = max((hi - lo) / 2.0, 1e-9)
    path = PathFit(line, (hi + lo) / 2.0, half, np.zeros((d + 1, 2)))
    offsets = np.column_stack([(pts - line.point) @ line.u, (pts - line.point) @ line.v])
    coef = np.linalg.lstsq(path.design(pts), offsets, rcond=None)[0]
    return PathFit(line, path.centre, half, np.asarray(coef, dtype=np.float64))


def path_offsets(path: PathFit, pts: Array) -> Array:
    """``(n, 2)`` each point's offset (mm) from the path, along ``path.line.u`` and ``.v``."""
    d = np.asarray(pts, dtype=float) - path.line.point
    return np.column_stack([d @ path.line.u, d @ path.line.v]) - path.design(pts) @ path.coef


def path_leverage(path: PathFit, pts: Array, keep: NDArray[np.bool_]) -> Array:
    """``(n,)`` each point's leverage in the path fitted to the points ``keep``: the hat matrix's
    diagonal for kept points, ``xᵀ (XᵀX)⁻¹ x`` for the others (both offsets share it)."""
    X = path.design(pts)
    inv = np.linalg.pinv(X[keep].T @ X[keep])
    return np.asarray(np.einsum("ij,jk,ik->i", X, inv, X), dtype=np.float64)


def choose_degree(pts: Array, most: int | None = None) -> int:
    """The series' degree the points support, by the Bayesian information criterion over
    degrees 1 … ``most`` (:func:`path_degree` of n by default): each degree's least-squares
    path, ``m ln(RSS / m) + k ln m`` with m = 2n offsets and k = 2(degree + 1) coefficients.

    >>> t = np.linspace(-300.0, 300.0, 25)
    >>> rng = np.random.default_rng(0)
    >>> pts = np.column_stack([t, 0.05 * (1 - (t / 300.0) ** 2), np.zeros_like(t)]) + rng.normal(0, 0.0065, (25, 3))
    >>> choose_degree(pts)
    2
    """
    pts = np.asarray(pts, dtype=float)
    n = len(pts)
    top = path_degree(n) if most is None else int(most)
    m = 2 * n
    best, best_bic = 1, np.inf
    for d in range(1, top + 1):
        if n < d + 2:
            break
        path = fit_path(pts, d)
        rss = max(float(np.sum(path_offsets(path, pts) ** 2)), 1e-300)
        bic = m * np.log(rss / m) + 2 * (d + 1) * np.log(m)
        if bic < best_bic:
            best, best_bic = d, bic
    return best
