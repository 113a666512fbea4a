"""The expanded uncertainty (k = 2) of the ISO 9283 figures: U_APA, U_RPA, U_RP per point.

The figures are measured by the tracker directly, so their uncertainty is the measurement's:

- **APA** = |p̄ − p̂|: the barycentre's random error (the cluster's own scatter over √n), the
  tracker's systematic error at the point (its MPE at that distance, k = 2: u = MPE/2, all of it
  counted as systematic) and the world frame's (and the session's registration's) uncertainty
  carried to the point. U_APA = 2·√λ_max of their sum: along the worst-known direction, so it
  holds whatever the direction of the error.
- **RPA** = |mean(p_i − p_1) − (p̂_i − p̂_1)|: the pairs' scatter over √(pairs), the tracker's
  error of a length (its MPE for the step's length, a + b·L, k = 2), and the world frame's
  rotation turning the step.
- **RP** = mean(l) + 3 S_l: its sampling uncertainty, by a bootstrap of each cluster (the
  tracker's random noise is in the scatter, so it is in RP and in this U; it only ever makes a
  measured RP larger than the robot's, so no correction is applied and a decision on RP is on
  the safe side).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from calib.iso.metrics import CMD, POINTS, XYZ, _pairs, _prepare
from calib.limits import K

__all__ = ["BOOTSTRAP", "UNCERTAINTY_COLUMNS", "iso_uncertainty", "rp_of", "skew"]

Array = NDArray[np.float64]

#: the columns it adds to an ISO table (mm)
UNCERTAINTY_COLUMNS = ("U_APA", "U_RPA", "U_RP")
#: resamples of each cluster for U_RP; fixed seed, so a table is the same every run
BOOTSTRAP = 400
SEED = 9283


def skew(v: ArrayLike) -> Array:
    """``[v]× : (..., 3, 3)``, with ``[v]× w = v × w``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], axis=-1),
            np.stack([v[..., 2], z, -v[..., 0]], axis=-1),
            np.stack([-v[..., 1], v[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def rp_of(xyz: ArrayLike) -> Array:
    """RP = mean(l) + 3·S_l of clusters ``xyz : (..., n, 3)``: ``(...,)`` (l the distances to the barycentre)."""
    x = np.asarray(xyz, dtype=float)
    ell = np.linalg.norm(x - x.mean(axis=-2, keepdims=True), axis=-1)
    return np.asarray(ell.mean(axis=-1) + 3.0 * ell.std(axis=-1, ddof=1), dtype=np.float64)


def _worst(C: Array) -> float:
    return float(K * np.sqrt(max(float(np.linalg.eigvalsh(C)[-1]), 0.0)))


def iso_uncertainty(
    shots: pd.DataFrame,
    frame_cov: Callable[[Array], Array],
    rotation_cov: ArrayLike,
    trackers: Mapping[str, ArrayLike],
    mpe: tuple[float, float],
) -> pd.DataFrame:
    """``U_APA, U_RPA, U_RP`` (mm, k = 2) per point P1 … P9 of ISO shots (see the module docstring).

    Parameters
    ----------
    shots : one row per pose: ``session, pose, point, x, y, z, cmd_x, cmd_y, cmd_z`` (Φ_W, mm).
    frame_cov : ``(m, 3) -> (m, 3, 3)``: the covariance a point measured there gets from the
        world frame and the session's registration (Φ_W, mm²).
    rotation_cov : (3, 3) the world frame's rotation covariance (rad²), which turns a step.
    trackers : session -> where the tracker stood, in Φ_W (mm).
    mpe : ``(a, b)`` of the tracker's maximum permissible error ±(a + b·d): a in mm, b per mm.

    Returns
    -------
    DataFrame, 9 rows: ``point``, :data:`UNCERTAINTY_COLUMNS` (U_RPA NaN at P1).
    """
    df = _prepare(shots, [*XYZ, *CMD])
    a, b = mpe
    R_cov = np.asarray(rotation_cov, dtype=float)
    rng = np.random.default_rng(SEED)
    tracker = np.stack([np.asarray(trackers.get(s, np.zeros(3)), dtype=float) for s in df["session"]])
    pairs = _pairs(df)
    cmd = df.groupby("point")[CMD].first()
    out = []
    for point in POINTS:
        rows = (df["point"] == point).to_numpy()
        xyz = df.loc[rows, XYZ].to_numpy(dtype=float)
        n = len(xyz)
        bary = xyz.mean(axis=0)
        distance = float(np.mean(np.linalg.norm(xyz - tracker[rows], axis=1)))
        u_point = 0.5 * (a + b * distance)
        C_apa = np.cov(xyz.T, ddof=1) / n + u_point**2 * np.eye(3) + frame_cov(bary[None])[0]
        picks = rng.integers(0, n, size=(BOOTSTRAP, n))
        U_rp = K * float(np.std(rp_of(xyz[picks]), ddof=1))
        U_rpa = np.nan
        if point != POINTS[0]:
            d = pairs.loc[pairs["point"] == point, ["dx", "dy", "dz"]].to_numpy(dtype=float)
            if len(d) >= 2:
                step = cmd.loc[point].to_numpy(dtype=float) - cmd.loc[POINTS[0]].to_numpy(dtype=float)
                u_length = 0.5 * (a + b * float(np.linalg.norm(step)))
                S = skew(step)
                C_rpa = np.cov(d.T, ddof=1) / len(d) + u_length**2 * np.eye(3) + S @ R_cov @ S.T
                U_rpa = _worst(C_rpa)
        out.append({"point": point, "U_APA": _worst(C_apa), "U_RPA": U_rpa, "U_RP": U_rp})
    return pd.DataFrame(out)
