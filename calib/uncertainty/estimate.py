"""The budget's terms estimated from a campaign's artifacts (:mod:`calib.uncertainty.budget`).

Each function takes the tables the stages wrote (or their in-memory equal), so that the
workflow's ``uncertainty`` stage and a test that identifies a campaign in memory compute the
same numbers the same way:

- :func:`sweep_noise`: the tracker's noise along and across its line of sight, from the
  sweeps' circle residuals (:mod:`calib.uncertainty.noise`);
- :func:`repeatability`: the robot's repeatability, from the ISO runs' clusters at P2 … P9,
  less the tracker's noise there;
- :func:`unmodelled`: what the model does not capture, from the end-effector fit's residuals,
  less the tracker's noise and the robot's repeatability there; and the volume the tool shots
  span;
- :func:`carriage_beyond`: the tool poses' q1 range and the guide session's smooth path, for
  the term of the carriage beyond that range (:mod:`calib.uncertainty.beyond`);
- :func:`estimate_budget`: all of them, and the tracker's scale term, as one :class:`Budget`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from calib.rotations import apply, invert
from calib.uncertainty.beyond import guide_path
from calib.uncertainty.budget import Budget, _psd
from calib.uncertainty.noise import (
    SightNoise,
    circle_residual_directions,
    fit_sight_noise,
    line_of_sight,
    mean_shot_covariance,
)

__all__ = [
    "IsoRun",
    "Sweep",
    "carriage_beyond",
    "estimate_budget",
    "repeatability",
    "sweep_noise",
    "tracker_position",
    "unmodelled",
]

Array = NDArray[np.float64]

#: parameters of one circle fit (centre 3, normal 2, radius 1): its residuals' degrees of freedom
CIRCLE_PARAMETERS = 6
#: the fewest guide shots whose path the term of the carriage beyond the tool poses is taken from
MIN_GUIDE_SHOTS = 5


def tracker_position(T_L0_Ls: ArrayLike | None) -> Array:
    """Where the tracker stood for a session, in the frame of world/nests: the origin of its
    own frame carried by its registration ``T_L0_Ls`` (4, 4); the origin without one."""
    if T_L0_Ls is None:
        return np.zeros(3)
    return np.asarray(np.asarray(T_L0_Ls, dtype=float).reshape(4, 4)[:3, 3], dtype=np.float64)


@dataclass(frozen=True)
class Sweep:
    """One sweep session as its circle fits left it: ``shots`` (``pose, target, x, y, z``, the
    frame of world/nests), ``axes`` (``nest, frame, centre, normal``), ``residuals`` (``nest,
    pose, radial, axial``), and where the tracker stood (``tracker``, (3,))."""

    shots: pd.DataFrame
    axes: pd.DataFrame
    residuals: pd.DataFrame
    tracker: Array


def sweep_noise(sweeps: Sequence[Sweep]) -> SightNoise:
    """The tracker's noise (σ_r, σ_t) from the circle residuals of every sweep fitted in the tracker's frame."""
    values, directions, sights = [], [], []
    dof = 0.0
    for sweep in sweeps:
        axes = sweep.axes.set_index("nest")
        for nest, res in sweep.residuals.groupby("nest", sort=False):
            if nest not in axes.index or str(axes.loc[nest, "frame"]) != "L":
                continue
            shots = sweep.shots[sweep.shots["target"] == nest].drop_duplicates("pose").set_index("pose")
            p = shots.loc[res["pose"].to_numpy(), ["x", "y", "z"]].to_numpy(dtype=float)
            radial, axial = circle_residual_directions(p, axes.loc[nest, "centre"], axes.loc[nest, "normal"])
            sight = line_of_sight(p, sweep.tracker)
            values += [res["radial"].to_numpy(dtype=float), res["axial"].to_numpy(dtype=float)]
            directions += [radial, axial]
            sights += [sight, sight]
            dof += 2 * len(res) - CIRCLE_PARAMETERS
    if not values:
        raise ValueError("no sweep circle fitted in the tracker's frame: the tracker's noise cannot be estimated")
    return fit_sight_noise(np.concatenate(values), np.concatenate(directions), np.concatenate(sights), dof)


@dataclass(frozen=True)
class IsoRun:
    """One ISO session's shots (``point, x, y, z``, the frame of world/nests) and where the tracker stood."""

    shots: pd.DataFrame
    tracker: Array


def repeatability(runs: Sequence[IsoRun], noise: SightNoise, R_W_L: ArrayLike) -> tuple[Array, int]:
    """``(C_w (3, 3) in Φ_W, degrees of freedom)``: the scatter of each point's shots about their
    mean at P2 … P9, pooled, less the tracker's noise at those shots (direction by direction).

    P1 is left out: the path reaches it from eight directions, and a program without backlash
    compensation splits its cluster by the guide's lost motion. (0, 0) without ISO runs.
    """
    R = np.asarray(R_W_L, dtype=float)
    scatter, noise_sum, dof = np.zeros((3, 3)), np.zeros((3, 3)), 0
    for run in runs:
        rows = run.shots[run.shots["point"].astype(str) != "P1"]
        for _, cluster in rows.groupby(rows["point"].astype(str)):
            if len(cluster) < 2:
                continue
            xyz = cluster[["x", "y", "z"]].to_numpy(dtype=float)
            centred = xyz - xyz.mean(axis=0)
            scatter += R @ (centred.T @ centred) @ R.T
            noise_sum += (len(xyz) - 1) * mean_shot_covariance(xyz, run.tracker, noise, R)
            dof += len(xyz) - 1
    if dof == 0:
        return np.zeros((3, 3)), 0
    return _psd((scatter - noise_sum) / dof), dof


def unmodelled(
    residuals: pd.DataFrame,
    dof: float,
    noise: SightNoise,
    T_W_L: ArrayLike,
    trackers: Mapping[str, ArrayLike],
    repeatability_cov: ArrayLike,
) -> tuple[Array, Array, Array, Array]:
    """What the end-effector fit leaves in its shots beyond their noise.

    Parameters
    ----------
    residuals : the fit's residual table (``session, x, y, z, rx, ry, rz, outlier``, Φ_W, mm).
    dof : the residuals' degrees of freedom (3 per kept shot less the fit's share of the
        parameters: the fit's own a-posteriori σ is √(Σ r² / dof)).
    noise : the tracker's noise per shot; trackers : session -> where the tracker stood
        (frame of world/nests); T_W_L : (4, 4) that frame to Φ_W.
    repeatability_cov : (3, 3) the robot's repeatability (Φ_W), in every shot too.

    Returns
    -------
    C_u : (3, 3) what the model leaves (Φ_W, mm²), 0 in the directions within the noise.
    noise_cov : (3, 3) the mean tracker noise of the kept shots (Φ_W).
    low, high : (3,) the box the kept shots span (Φ_W, mm): the measured volume.
    """
    kept = residuals[~residuals["outlier"].astype(bool)]
    r = kept[["rx", "ry", "rz"]].to_numpy(dtype=float)
    p_W = kept[["x", "y", "z"]].to_numpy(dtype=float)
    T = np.asarray(T_W_L, dtype=float)
    p_L = apply(invert(T), p_W)
    noise_sum = np.zeros((3, 3))
    for session in kept["session"].unique():
        idx = np.flatnonzero((kept["session"] == session).to_numpy())
        tracker = np.asarray(trackers.get(str(session), np.zeros(3)), dtype=float)
        noise_sum += len(idx) * mean_shot_covariance(p_L[idx], tracker, noise, T[:3, :3])
    noise_cov = noise_sum / max(len(kept), 1)
    scatter = r.T @ r / max(dof / 3.0, 1.0)
    C_u = _psd(scatter - noise_cov - np.asarray(repeatability_cov, dtype=float))
    return C_u, np.asarray(noise_cov, dtype=np.float64), p_W.min(axis=0), p_W.max(axis=0)


def carriage_beyond(residuals: pd.DataFrame, guide: ArrayLike | None) -> tuple[tuple[float, float], Array]:
    """``(span, path)`` of :class:`Budget`: the q1 range of the end-effector fit's kept shots
    (``residuals``, with a ``q1`` column) and the guide SMR's smooth path over the guide's
    travel, from ``guide : (m, 4)``: q1 and the guide rows' residual about the straight guide
    (x, y, z in Φ_0, mm; the refinement's rows, the carriage's map left out). No term (NaN,
    (0, 4)) without guide rows or fewer than :data:`MIN_GUIDE_SHOTS`."""
    none = ((float("nan"), float("nan")), np.zeros((0, 4)))
    g = np.asarray(guide if guide is not None else np.zeros((0, 4)), dtype=float).reshape(-1, 4)
    kept = residuals[~residuals["outlier"].astype(bool)]
    if len(g) < MIN_GUIDE_SHOTS or "q1" not in kept.columns or kept.empty:
        return none
    q1 = kept["q1"].to_numpy(dtype=float)
    path = np.column_stack([g[:, 0], guide_path(g[:, 0], g[:, 1:])])
    return (float(q1.min()), float(q1.max())), np.asarray(path, dtype=np.float64)


def estimate_budget(
    names: Sequence[str],
    cov: ArrayLike,
    sweeps: Sequence[Sweep],
    iso_runs: Sequence[IsoRun],
    residuals: pd.DataFrame,
    dof: float,
    T_W_L: ArrayLike,
    trackers: Mapping[str, ArrayLike],
    scale: float,
    guide: ArrayLike | None = None,
) -> tuple[Budget, SightNoise, int]:
    """Every term of the budget (:class:`Budget`), with the noise model and the repeatability's degrees of freedom.

    ``names, cov``: the parameters' joint covariance (the end-effector fit's); ``scale``: the
    tracker's length-proportional standard uncertainty (mm per mm, half the ``b`` of its MPE);
    ``guide``: the guide rows of the refinement (:func:`carriage_beyond`), None without.
    """
    noise = sweep_noise(sweeps)
    R_W_L = np.asarray(T_W_L, dtype=float)[:3, :3]
    C_w, rep_dof = repeatability(iso_runs, noise, R_W_L)
    C_u, noise_cov, low, high = unmodelled(residuals, dof, noise, T_W_L, trackers, C_w)
    span, path = carriage_beyond(residuals, guide)
    budget = Budget(
        tuple(names), np.asarray(cov, dtype=float), C_u, C_w, noise_cov, float(scale), low, high, span, path
    )
    return budget, noise, rep_dof
