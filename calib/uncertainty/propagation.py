"""First-order propagation of the parameters' joint covariance to the SMR's position.

After calibration the controller places the SMR with the identified model; how well it is
placed at ``p_W`` follows, for the part the parameters contribute, from their joint covariance
``C_θ`` by first-order propagation: ``C_p = J C_θ Jᵀ`` with ``J = ∂p_W/∂θ`` at the pose that
reaches ``p_W``. In a backlash-compensated program (:func:`calib.backlash.compensate_backlash`)
the guide's lost motion enters too: the command overshoots by s·b̂/2, so an error of b̂ moves
the carriage by s·(b̂ − b)/2 along the guide (:func:`smr_jacobian` with ``s``). What else a
position's uncertainty holds (what the model does not capture, the robot's repeatability, the
tracker) is :mod:`calib.uncertainty.budget`'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from calib.kinematics import UnreachableError, inverse, smr_positions
from calib.model import Model
from calib.uncertainty.radius import expanded

__all__ = [
    "box_grid",
    "parameter_covariance",
    "position_covariance",
    "reachable",
    "smr_jacobian",
    "uncertainty_map",
]

Array = NDArray[np.float64]

#: central-difference step over a parameter (mm or deg): the SMR position is smooth in every
#: parameter over far more than this, and the rounding of ~500 mm coordinates stays < 1e-8
STEP = 1e-4


def parameter_covariance(table: pd.DataFrame, names: Sequence[str]) -> tuple[tuple[str, ...], Array]:
    """The joint covariance of the estimated parameters from a table with a ``cov`` list column.

    Parameters
    ----------
    table : one row per parameter (``parameter``), its ``cov`` row over ``names`` (None or NaN
        for a parameter the fit did not estimate: held by the convention, not uncertain).
    names : the layout of every ``cov`` row.

    Returns
    -------
    estimated : the parameters with a covariance row, in ``names`` order.
    cov : (k, k) their covariance.
    """
    rows = {str(p): np.asarray(c, dtype=float) for p, c in zip(table["parameter"], table["cov"]) if c is not None}
    estimated = tuple(n for n in names if n in rows and np.isfinite(rows[n][list(names).index(n)]))
    idx = [list(names).index(n) for n in estimated]
    cov = np.array([rows[n][idx] for n in estimated]) if estimated else np.zeros((0, 0))
    return estimated, 0.5 * (cov + cov.T)


def smr_jacobian(
    model: Model, names: Sequence[str], q: ArrayLike, step: float = STEP, s: ArrayLike | None = None
) -> Array:
    """``∂p_W/∂θ : (n, 3, k)`` of the SMR position in Φ_W at joint values ``q : (n, 6)``.

    With ``s : (n,)``, the direction of the move into each pose of a backlash-compensated
    program (:func:`calib.backlash.backlash_direction`), the column of ``b_q1`` is what an
    error of it does to that program: ``−(s/2)·∂p_W/∂q1`` (the sign of the other columns: the
    error at a target is ``−J δθ``). Without ``s`` that column is 0 (a position by forward
    kinematics alone does not see the backlash).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    J = np.empty((len(q), 3, len(names)))
    for j, name in enumerate(names):
        hi = smr_positions(model.replace(**{name: model[name] + step}), q, world=True)
        lo = smr_positions(model.replace(**{name: model[name] - step}), q, world=True)
        J[:, :, j] = (hi - lo) / (2.0 * step)
    if s is not None and "b_q1" in names:
        dq = np.zeros(6)
        dq[0] = step
        dp_dq1 = (smr_positions(model, q + dq, world=True) - smr_positions(model, q - dq, world=True)) / (2.0 * step)
        J[:, :, list(names).index("b_q1")] = -0.5 * np.asarray(s, dtype=float)[:, None] * dp_dq1
    return J


def position_covariance(J: ArrayLike, cov: ArrayLike) -> Array:
    """``C_p = J C Jᵀ : (n, 3, 3)`` for ``J : (n, 3, k)`` and ``cov : (k, k)``."""
    J = np.asarray(J, dtype=float)
    return np.einsum("nik,kl,njl->nij", J, np.asarray(cov, dtype=float), J)


def box_grid(centre: ArrayLike, half_size: ArrayLike, counts: Sequence[int] = (9, 5, 5), scale: float = 1.0) -> Array:
    """``(m, 3)`` points of a regular grid over ``centre ± scale·half_size`` (mm), x fastest."""
    c, h = np.asarray(centre, dtype=float), scale * np.asarray(half_size, dtype=float)
    axes = [np.linspace(c[i] - h[i], c[i] + h[i], int(counts[i])) for i in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()])


def reachable(model: Model, p_W: Array, gamma: float) -> tuple[Array, Array]:
    """The points of ``p_W : (n, 3)`` the model reaches with the wrist at Rx(γ), and their joints."""
    try:
        return p_W, inverse(model, p_W, gamma)
    except UnreachableError:
        keep, qs = [], []
        for i, p in enumerate(p_W):
            try:
                qs.append(inverse(model, p, gamma)[0])
                keep.append(i)
            except UnreachableError:
                continue
        return p_W[keep], np.array(qs).reshape(-1, 6)


def uncertainty_map(
    model: Model,
    names: Sequence[str],
    cov: ArrayLike,
    iso: Mapping[str, Any],
    scale: float = 1.0,
    counts: Sequence[int] = (9, 5, 5),
) -> pd.DataFrame:
    """U (k = 2) of the SMR over a grid of the ISO box (``scale`` 1) or a volume around it.

    Parameters
    ----------
    model : the calibrated model.
    names, cov : the estimated parameters and their joint covariance (:func:`parameter_covariance`).
    iso : ``centre``, ``half_size`` (mm) and ``gamma`` (deg) of the ISO box (campaign.yaml's ``iso``).
    scale : the grid covers ``centre ± scale·half_size``; points the robot cannot reach are left out.

    Returns
    -------
    DataFrame with ``x, y, z`` (mm, Φ_W) and ``U`` (mm), one row per reachable grid point.
    """
    p_W = box_grid(iso["centre"], iso["half_size"], counts, scale)
    p_W, q = reachable(model, p_W, float(iso.get("gamma", 180.0)))
    if not len(names) or not len(q):
        return pd.DataFrame({"x": p_W[:, 0], "y": p_W[:, 1], "z": p_W[:, 2], "U": np.zeros(len(p_W))})
    U = expanded(position_covariance(smr_jacobian(model, names, q), cov))
    return pd.DataFrame({"x": p_W[:, 0], "y": p_W[:, 1], "z": p_W[:, 2], "U": U})
