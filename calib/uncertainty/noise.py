"""The laser tracker's noise of one shot, from the shots themselves.

A tracker measures a distance (its interferometer or ADM) and two angles: the noise of a shot
is σ_r along its line of sight and σ_t across it, in both directions (σ_t grows with the
distance, σ_r hardly). Its covariance in the tracker's frame, for a shot at ``p`` seen from
the tracker at ``t`` (ℓ the unit line of sight)::

    Σ = σ_r² ℓℓᵀ + σ_t² (I − ℓℓᵀ)

The circle fits of the sweeps measure it: a nest on a proximal link traces an exact circle
(the joint turns, nothing else moves), so its radial and axial residuals are tracker noise,
each along a known direction v, of variance σ_t² + (σ_r² − σ_t²)(v·ℓ)². A least-squares fit of
the squared residuals on (v·ℓ)², over the thousands of them, gives both (:func:`fit_sight_noise`).

Subtracting the noise from a scatter (the tool shots' residuals, the ISO runs' clusters) then
leaves what is not noise, direction by direction (:func:`mean_shot_covariance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SightNoise",
    "circle_residual_directions",
    "fit_sight_noise",
    "line_of_sight",
    "mean_shot_covariance",
    "shot_covariance",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SightNoise:
    """A tracker's noise per shot: ``sigma_r`` along the line of sight, ``sigma_t`` across it
    (mm, each direction), and the degrees of freedom of their estimate."""

    sigma_r: float
    sigma_t: float
    dof: float

    @property
    def per_coordinate(self) -> float:
        """The RMS over three directions (mm): √((σ_r² + 2σ_t²)/3)."""
        return float(np.sqrt((self.sigma_r**2 + 2.0 * self.sigma_t**2) / 3.0))


def line_of_sight(p: ArrayLike, tracker: ArrayLike) -> Array:
    """Unit vectors ``(n, 3)`` from the tracker at ``tracker : (3,) or (n, 3)`` to ``p : (n, 3)``."""
    d = np.atleast_2d(np.asarray(p, dtype=float)) - np.asarray(tracker, dtype=float)
    return np.asarray(d / np.linalg.norm(d, axis=-1, keepdims=True), dtype=np.float64)


def circle_residual_directions(p: ArrayLike, centre: ArrayLike, normal: ArrayLike) -> tuple[Array, Array]:
    """The directions ``(radial (n, 3), axial (n, 3))`` of a circle fit's residuals at shots ``p : (n, 3)``.

    Radial: in the circle's plane, from its centre through the shot; axial: the normal.
    """
    p = np.atleast_2d(np.asarray(p, dtype=float))
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    d = p - np.asarray(centre, dtype=float)
    inplane = d - np.outer(d @ n, n)
    radial = inplane / np.linalg.norm(inplane, axis=1, keepdims=True)
    return np.asarray(radial, dtype=np.float64), np.broadcast_to(n, p.shape).copy()


def fit_sight_noise(values: ArrayLike, directions: ArrayLike, sight: ArrayLike, dof: float) -> SightNoise:
    """σ_r and σ_t from residual ``values : (m,)`` along unit ``directions : (m, 3)``, at shots
    whose lines of sight are ``sight : (m, 3)``.

    ``dof``: the residuals' degrees of freedom in all (m less the fits' parameters): the
    squares are scaled by m/dof, so that a fit's own absorption of noise does not make it
    look smaller. Each variance is kept at 0 or more.

    >>> v = np.array([[1.0, 0, 0], [0, 1.0, 0]] * 50)            # along and across the sight
    >>> s = np.tile([1.0, 0, 0], (100, 1))
    >>> r = np.where(v[:, 0] == 1.0, 0.004, 0.008) * np.tile([1, -1], 50)
    >>> noise = fit_sight_noise(r, v, s, dof=100)
    >>> round(noise.sigma_r, 6), round(noise.sigma_t, 6)
    (0.004, 0.008)
    """
    r = np.asarray(values, dtype=float)
    c2 = np.einsum("ij,ij->i", np.asarray(directions, dtype=float), np.asarray(sight, dtype=float)) ** 2
    A = np.column_stack([np.ones_like(c2), c2])
    y = r**2 * (len(r) / max(dof, 1.0))
    (t2, slope), *_ = np.linalg.lstsq(A, y, rcond=None)
    t2 = max(float(t2), 0.0)
    r2 = max(t2 + float(slope), 0.0)
    return SightNoise(float(np.sqrt(r2)), float(np.sqrt(t2)), float(dof))


def shot_covariance(p: ArrayLike, tracker: ArrayLike, noise: SightNoise) -> Array:
    """``(n, 3, 3)`` each shot's noise covariance, in the frame of ``p`` and ``tracker``."""
    ell = line_of_sight(p, tracker)
    outer = np.einsum("ni,nj->nij", ell, ell)
    return np.asarray(noise.sigma_r**2 * outer + noise.sigma_t**2 * (np.eye(3) - outer), dtype=np.float64)


def mean_shot_covariance(p: ArrayLike, tracker: ArrayLike, noise: SightNoise, R: ArrayLike | None = None) -> Array:
    """``(3, 3)`` the mean noise covariance of shots ``p`` (tracker frame), rotated by ``R`` (e.g. R_W_L)."""
    C = shot_covariance(p, tracker, noise).mean(axis=0)
    if R is None:
        return np.asarray(C, dtype=np.float64)
    R = np.asarray(R, dtype=float)
    return np.asarray(R @ C @ R.T, dtype=np.float64)
