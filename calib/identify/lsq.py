"""Least-squares steps shared by the end-effector fits: a trust-region solve polished to the
minimum itself by Gauss–Newton steps with a central-difference Jacobian, so that the solution
does not depend on where the solver's tolerances stop it (nor on the CPU's rounding).

``r`` is a residual function of a flat parameter vector ``x : (n,)`` returning ``(m,)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

__all__ = [
    "FLOOR_STEP",
    "GN_STEPS",
    "JAC_STEP",
    "POLISH_STEPS",
    "POLISH_TOL",
    "PRIOR_STEP",
    "central_jacobian",
    "fit_gauss_newton",
    "fit_polished",
    "polish",
]

Array = NDArray[np.float64]

#: central-difference step (mm, deg, prior σ units): the residuals carry ~1e-10 of rounding
#: (coordinates of ~500 mm over a σ of 5 µm), so 1e-6 gave Jacobians wrong by ~1e-4 and the
#: solution a CPU-dependent jitter; the kinematics' third derivatives are far below 1/h² here
JAC_STEP = 1e-4
#: the step for the prior's coordinates ξ (units of the prior's σ): the residuals are linear in
#: ξ to ~1e-4 over a unit step, so a step this long costs nothing in truncation and divides
#: the rounding noise of the Jacobian by 100 (the refinement's solution is then the same to
#: ~1e-9 mm whatever the CPU)
PRIOR_STEP = 1e-2
#: Gauss–Newton polish of a plain fit: at most this many steps, until no parameter moves by
#: more than POLISH_TOL (mm, deg, or prior σ units) or the steps stop shrinking (the residuals'
#: rounding floor)
POLISH_STEPS = 8
POLISH_TOL = 1e-10
#: Gauss–Newton from a start: at most this many steps before the trust region takes over
GN_STEPS = 12
#: a step this short (mm, deg, prior σ units) that raises the cost is the residuals' rounding
FLOOR_STEP = 1e-7


def fit_polished(r, x0: Array, loss: str, f_scale: float, steps: Array | float = JAC_STEP) -> Array:
    """``x : (n,)`` minimising ``r`` from ``x0`` (trust region, ``loss`` with ``f_scale``); a plain
    (``"linear"``) fit is then polished to the minimum itself (:func:`polish`)."""
    sol = optimize.least_squares(
        r, x0, loss=loss, f_scale=f_scale, method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200
    )
    x = np.asarray(sol.x, dtype=float)
    return polish(r, x, steps) if loss == "linear" else x


def polish(r, x: Array, steps: Array | float = JAC_STEP) -> Array:
    """Gauss–Newton steps with a central-difference Jacobian from a least-squares solution.

    trf with its forward-difference Jacobian stops on its cost tolerance while the gradient
    of the refinement is still ~0.04: along the prior's weak directions that leaves the
    solution ~1e-4 mm from the minimum, and *where* it stops depends on the CPU's rounding
    (different BLAS kernels gave different fixtures). These steps go to the minimum itself.
    """
    last = np.inf
    for _ in range(POLISH_STEPS):
        step = np.linalg.lstsq(central_jacobian(r, x, steps), -r(x), rcond=None)[0]
        size = float(np.max(np.abs(step)))
        if size >= 0.5 * last:  # no longer converging: at the rounding floor, keep the better point
            break
        x = x + step
        if size < POLISH_TOL:
            break
        last = size
    return x


def fit_gauss_newton(r, x0: Array, steps: Array | float = JAC_STEP) -> tuple[Array, Array]:
    """``x : (n,)`` minimising ``|r|²`` from a start near the minimum, and ``∂r/∂x : (m, n)`` there.

    Gauss–Newton steps with a central-difference Jacobian, as :func:`polish`, from ``x0``: on a
    problem this close to linear they reach the minimum itself in three to five Jacobians,
    where the trust region with its forward differences takes about fifteen before its
    tolerances stop it, and :func:`polish` three more. A step longer than :data:`FLOOR_STEP`
    that does not lower the cost (a start too far for plain steps), or :data:`GN_STEPS` steps
    that have not converged, hand the fit to :func:`fit_polished` from the last point. The
    Jacobian returned is at ``x`` itself, or at a point less than :data:`POLISH_TOL` from it.
    """
    x = np.asarray(x0, dtype=float)
    res = r(x)
    last = np.inf
    for _ in range(GN_STEPS):
        J = central_jacobian(r, x, steps)
        step = np.linalg.lstsq(J, -res, rcond=None)[0]
        size = float(np.max(np.abs(step)))
        if size < FLOOR_STEP and size >= 0.5 * last:  # no longer shrinking: the rounding floor
            return x, J
        res_new = r(x + step)
        if res_new @ res_new > res @ res * (1.0 + 1e-9) + 1e-300:
            if size < FLOOR_STEP:  # a rounding-sized step: x is the minimum
                return x, J
            break  # the cost went up: too far from the minimum for plain steps
        x, res, last = x + step, res_new, size
        if size < POLISH_TOL:
            return x, J
    x = fit_polished(r, x, "linear", 1.0, steps)
    return x, central_jacobian(r, x, steps)


def central_jacobian(r, x: Array, steps: Array | float = JAC_STEP) -> Array:
    """∂r/∂x : (m, n) by central differences, ``steps`` per column (or one for all)."""
    h = np.broadcast_to(np.asarray(steps, dtype=float), x.shape)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h[j]
        cols.append((r(x + e) - r(x - e)) / (2.0 * h[j]))
    return np.stack(cols, axis=-1)
