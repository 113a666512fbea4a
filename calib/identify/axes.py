"""Joint axes from one sweep or link session: circle fits per nest (docs/MODEL.md §2, §4).

A sweep's circles are fitted in the tracker frame; a link session's in the three-nest
frame of the neighbouring link, then carried to the tracker frame at the home pose. Each
nest gives one :class:`AxisEstimate`; combining them is :mod:`calib.identify.joints`'s job.

Every fit is robust (:mod:`calib.fit.robust`): each circle leaves out the shots far off it;
in a link session each link frame's three nests are first checked for their rigid shape pose
by pose, and a pose where one of them is off is left out of every view in that frame (its
frame would be wrong, and with it every point seen in it). The shots left out are named in
:attr:`SessionAxes.outliers`; too many of them in one fit stop the run.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import pose_rows
from calib.fit import frame_from_points
from calib.fit.robust import (
    log_outliers,
    outlier_table,
    tracker_floor,
)
from calib.identify.circle_fits import FitLimits, fit_nest_circle, frame_covariance, judge_noise, stated_variance, where
from calib.identify.link_frames import rigid_check
from calib.identify.nest_shots import AxisError, ShotIndex, check_nest_layout, nest_shots
from calib.identify.topology import View, link_views, sweep_views
from calib.list_columns import array_to_list, list_to_array
from calib.model import JOINTS
from calib.rotations import apply, invert

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class AxisEstimate:
    """One nest's estimate of a joint axis.

    A sweep's axis is fitted in the tracker frame; a link session's in the frame of a
    neighbouring link, which the home pose's shots of that link's three nests carry to the
    tracker frame. Those home shots are kept as an input of their own (``home``), so that
    the estimates sharing them stay correlated downstream.

    Attributes
    ----------
    joint : joint point name, e.g. ``"D2"``.
    session, nest : where it comes from; frame : ``"L"`` or the link whose frame was used.
    centre : (3,) circle centre (a point of the axis) in ``frame``, mm.
    normal : (3,) axis direction in ``frame``.
    cov : (6, 6) over (centre, normal), from the circle fit.
    home : (3, 3) home-pose shots (Φ_L) of the frame's three nests, or None for ``"L"``.
    home_sigma : per-coordinate σ of those shots, mm (NaN for ``"L"``).
    radius, rms, arc_deg, n_points : the circle fit's figures.
    """

    joint: str
    session: str
    nest: str
    frame: str
    centre: Array
    normal: Array
    cov: Array
    home: Array | None
    home_sigma: float
    radius: float
    rms: float
    arc_deg: float
    n_points: int

    @property
    def home_key(self) -> str | None:
        """Identifies the shared home-frame input (None for tracker-frame fits)."""
        return None if self.home is None else f"{self.session}:{self.frame}"

    def home_frame(self, home: Array | None = None) -> Array:
        """(4, 4) frame → Φ_L at the home pose, from the (optionally perturbed) home shots."""
        if self.home is None:
            return np.eye(4)
        return frame_from_points(*(self.home if home is None else home).reshape(3, 3))

    def axis_in_tracker(self, vector: Array | None = None, T_L_F: Array | None = None) -> Array:
        """(centre, normal) ``(6,)`` in Φ_L, optionally for a perturbed axis or home frame."""
        v = np.concatenate([self.centre, self.normal]) if vector is None else vector
        T = self.home_frame() if T_L_F is None else T_L_F
        return np.concatenate([apply(T, v[:3]), T[:3, :3] @ v[3:]])


@dataclass(frozen=True)
class SessionAxes:
    """Every axis estimate of one session, with the fits' residuals for the report.

    ``residuals`` has the shots each circle was fitted to (those left out are not in it);
    ``outliers`` the shots left out (:data:`calib.fit.robust.OUTLIER_COLUMNS`), written by
    the stage as ``axes/<key>.outliers.parquet``.
    """

    session: str
    estimates: tuple[AxisEstimate, ...]
    residuals: pd.DataFrame  # session, joint, nest, frame, pose, radial, axial (mm)
    outliers: pd.DataFrame = field(default_factory=outlier_table, compare=False)

    def to_table(self) -> pd.DataFrame:
        """The ``axes`` artifact (:mod:`calib.schemas`): one row per estimate, ``centre``,
        ``normal``, ``cov`` (6×6 row-major) and ``home`` (3×3 row-major, None without) as lists."""
        e = self.estimates
        return pd.DataFrame(
            {
                "session": [x.session for x in e],
                "joint": [x.joint for x in e],
                "nest": [x.nest for x in e],
                "frame": [x.frame for x in e],
                "n_points": np.array([x.n_points for x in e], dtype=np.int64),
                "rms": np.array([x.rms for x in e], dtype=float),
                "arc_deg": np.array([x.arc_deg for x in e], dtype=float),
                "radius": np.array([x.radius for x in e], dtype=float),
                "centre": array_to_list(np.array([x.centre for x in e]).reshape(-1, 3)),
                "normal": array_to_list(np.array([x.normal for x in e]).reshape(-1, 3)),
                "home_sigma": np.array([x.home_sigma for x in e], dtype=float),
                "cov": array_to_list(np.array([x.cov for x in e]).reshape(-1, 36)),
                "home": [None if x.home is None else np.ravel(x.home).astype(float) for x in e],
            }
        )

    @classmethod
    def from_tables(
        cls, table: pd.DataFrame, residuals: pd.DataFrame, outliers: pd.DataFrame | None = None
    ) -> SessionAxes:
        """Inverse of :meth:`to_table` (with the residual table and, optionally, the outliers)."""
        centre = list_to_array(table["centre"], 3)
        normal = list_to_array(table["normal"], 3)
        cov = list_to_array(table["cov"], 36).reshape(-1, 6, 6)
        home = list_to_array(table["home"], 9).reshape(-1, 3, 3)
        est = []
        for k, r in enumerate(table.itertuples(index=False)):
            est.append(
                AxisEstimate(
                    r.joint,
                    r.session,
                    r.nest,
                    r.frame,
                    centre[k],
                    normal[k],
                    cov[k],
                    None if np.isnan(home[k]).any() else home[k],
                    float(r.home_sigma),
                    r.radius,
                    r.rms,
                    r.arc_deg,
                    int(r.n_points),
                )
            )
        session = str(table["session"].iloc[0]) if len(table) else ""
        return cls(
            session,
            tuple(est),
            residuals,
            outlier_table() if outliers is None else outlier_table(outliers.to_dict("records")),
        )


#: how far (mm, deg) a logged joint may be from the model's home and still be "at home":
#: a log in rad or m with 6 decimals carries 6e-5° and 1e-3 mm of rounding
HOME_TOLERANCE = 2e-3


def _poses(df: pd.DataFrame) -> pd.DataFrame:
    """One row per pose: its joint values, index ``pose``."""
    return df.drop_duplicates("pose").set_index("pose")[list(JOINTS)]


def home_pose(df: pd.DataFrame, home: Sequence[float], session: str) -> int:
    """The pose whose joints equal the model's home (docs/CAMPAIGN.md), within :data:`HOME_TOLERANCE`."""
    poses = _poses(df)
    q = poses.to_numpy(dtype=float)
    match = np.all(np.abs(q - np.asarray(home)) <= HOME_TOLERANCE, axis=1)
    if not match.any():
        raise AxisError(
            f"{session}.robot.csv: no home pose (a pose with joints equal to the model's home "
            f"{dict(zip(JOINTS, home))}){_swapped_home(q, home, poses.index.to_numpy())}"
        )
    return int(poses.index[np.flatnonzero(match)[0]])


def _swapped_home(q: NDArray[np.float64], home: Sequence[float], poses: NDArray[np.int64]) -> str:
    """A hint when a pose is the home with two joints exchanged: two columns of the log swapped."""
    h = np.asarray(home, dtype=float)
    for i in range(len(JOINTS)):
        for j in range(i + 1, len(JOINTS)):
            if abs(h[i] - h[j]) <= HOME_TOLERANCE:
                continue  # exchanging equal values changes nothing
            swapped = h.copy()
            swapped[[i, j]] = h[[j, i]]
            match = np.flatnonzero(np.all(np.abs(q - swapped) <= HOME_TOLERANCE, axis=1))
            if len(match):
                return (
                    f"; pose {int(poses[match[0]])} is the home with {JOINTS[i]} and {JOINTS[j]} exchanged: "
                    f"are the log's columns {JOINTS[i]} and {JOINTS[j]} swapped?"
                )
    return ""


def check_sweep_log(df: pd.DataFrame, session: str, joint: str, home: Sequence[float], min_arc_deg: float) -> None:
    """A sweep moves its own joint over at least ``min_arc_deg`` and keeps every other one at home."""
    poses = _poses(df)
    q = poses.to_numpy(dtype=float)
    col = JOINTS.index(joint)
    off = np.abs(q - np.asarray(home)) > HOME_TOLERANCE
    off[:, col] = False
    if off.any():
        k, j = np.argwhere(off)[0]
        raise AxisError(
            f"{session}.robot.csv pose {poses.index[k]}: {JOINTS[j]} = {q[k, j]:g}, but a sweep of "
            f"{joint} keeps every other joint at home ({JOINTS[j]} = {home[j]:g}); "
            f"{int(off.any(axis=1).sum())} pose(s) affected"
        )
    span = float(np.ptp(q[:, col])) if len(q) else 0.0
    if span < min_arc_deg:
        raise AxisError(
            f"{session}.robot.csv: {joint} moves over {span:g}° only; a sweep needs at least "
            f"{min_arc_deg:g}° (min_arc_deg)"
        )


def _residual_rows(session: str, view: View, nest: str, poses: NDArray[Any], res: Array) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "session": session,
            "joint": view.joint,
            "nest": nest,
            "frame": view.frame,
            "pose": poses.astype(np.int64),
            "radial": res[:, 0],
            "axial": res[:, 1],
        }
    )


def sweep_axes(
    df: pd.DataFrame,
    session: str,
    mech: str,
    joint: str,
    layout: Mapping[str, Sequence[str]],
    home: Sequence[float],
    limits: FitLimits = FitLimits(),
) -> SessionAxes:
    """Axes traced in the tracker frame while ``joint`` sweeps (topology decides which)."""
    df = pose_rows(df)
    index = ShotIndex(df)
    check_sweep_log(df, session, joint, home, limits.min_arc_deg)
    check_nest_layout(df, layout, session, mech, index)
    estimates, residuals, outliers = [], [], []
    fits: dict[str, tuple[float, int]] = {}
    causes: dict[str, str] = {}
    for view in sweep_views(mech, joint):
        for nest in layout.get(view.traced, []):
            sh = nest_shots(index, [nest])
            if len(sh) == 0:
                continue
            c, keep, rows, ss = fit_nest_circle(
                sh.pts[:, 0], view, session, nest, limits, sh.poses, sh.lines[:, 0], tracker_floor(sh.sigma[:, 0])
            )
            name = _circle_name(nest, view)
            fits[name], causes[name] = ss, _circle_cause(nest, view)
            estimates.append(
                AxisEstimate(
                    view.joint,
                    session,
                    nest,
                    "L",
                    c.centre,
                    c.normal,
                    c.cov[:6, :6],
                    None,
                    float("nan"),
                    c.radius,
                    c.rms,
                    c.arc_deg,
                    c.n_points,
                )
            )
            residuals.append(_residual_rows(session, view, nest, sh.poses[keep], c.residuals))
            outliers += rows
    _require(estimates, session, sweep_views(mech, joint), layout, df["target"].unique())
    judge_noise(session, fits, stated_variance(df), causes)
    table = outlier_table(outliers)
    log_outliers(table, log)
    return SessionAxes(session, tuple(estimates), pd.concat(residuals, ignore_index=True), table)


def _circle_name(nest: str, view: View) -> str:
    return f"circle of nest {nest} about {view.joint} ({where(view)})"


def _circle_cause(nest: str, view: View) -> str:
    return f"is {nest} loose, or not fixed to {view.traced} as campaign.yaml says?"


def _frame_name(link: str, layout: Mapping[str, Sequence[str]]) -> str:
    return f"rigid shape of {link}'s nests ({', '.join(list(layout[link])[:3])})"


def _require(
    estimates: Sequence[AxisEstimate],
    session: str,
    views: Sequence[View],
    layout: Mapping[str, Sequence[str]],
    shot: Iterable[str],
) -> None:
    """Stop when a joint the session should show has no estimate: none of its traced link's
    nests was shot (the file of another session, or nests listed under the wrong link)."""
    missing = sorted({v.joint for v in views} - {e.joint for e in estimates})
    if not missing:
        return
    expected = _names({n for v in views if v.joint in missing for n in layout.get(v.traced, [])})
    raise AxisError(
        f"{session}: no nest traces {', '.join(missing)}: none of its nests ({expected or 'none listed'}) "
        f"is in {session}.tracker.csv, which has {_names(set(shot)) or 'no nest'}. Is the file this "
        "session's export (not another session's), and are the nests listed under the right links in "
        "campaign.yaml?"
    )


#: names listed in a message at most
LISTED = 12


def _names(names: Iterable[str]) -> str:
    """Names in their numbers' order (M1N2 before M1N10), at most :data:`LISTED` of them."""
    ordered = sorted(names, key=lambda n: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", n)])
    more = f" … ({len(ordered)} in all)" if len(ordered) > LISTED else ""
    return ", ".join(ordered[:LISTED]) + more


def link_axes(
    df: pd.DataFrame,
    session: str,
    mech: str,
    layout: Mapping[str, Sequence[str]],
    home: Sequence[float],
    limits: FitLimits = FitLimits(),
) -> SessionAxes:
    """Axes between moving links, each seen in the three-nest frame of its neighbour.

    Each frame's three nests are checked for their rigid shape first (:func:`calib.identify.link_frames.rigid_check`);
    its bad poses are left out of the views in that frame. The home-frame σ is pooled from the
    kept poses' rigid residuals.
    """
    df = pose_rows(df)
    index = ShotIndex(df)
    h = home_pose(df, home, session)
    check_nest_layout(df, layout, session, mech, index)
    views = link_views(mech, layout)
    frames = {
        link: rigid_check(nest_shots(index, list(layout[link])[:3]), session, link, h)
        for link in sorted({v.frame for v in views})
    }
    stated = stated_variance(df)
    judge_noise(
        session,
        {_frame_name(link, layout): (f.sigma2_dof, f.dof) for link, f in frames.items()},
        stated,
        {_frame_name(link, layout): "a loose nest, or an SMR not seated in it?" for link in frames},
    )
    fits: dict[str, tuple[float, int]] = {}
    causes: dict[str, str] = {}
    sigma = float(np.sqrt(sum(f.sigma2_dof for f in frames.values()) / sum(f.dof for f in frames.values())))
    estimates, residuals = [], []
    outliers = [row for f in frames.values() for row in f.rows]
    for view in views:
        frame_nests = list(layout[view.frame])[:3]
        frame = frames[view.frame]
        for nest in layout[view.traced]:
            sh = nest_shots(index, [*frame_nests, nest])
            if h not in sh.poses or frame.home is None:
                raise AxisError(f"{session}: the home pose {h} lacks a shot of {[*frame_nests, nest]}")
            sh = sh.subset(~np.isin(sh.poses, frame.bad_poses))
            to_F = invert(frame_from_points(sh.pts[:, 0], sh.pts[:, 1], sh.pts[:, 2]))
            p_F = apply(to_F, sh.pts[:, 3])
            shape_F = np.stack([apply(to_F, sh.pts[:, j]) for j in range(3)], axis=1).mean(axis=0)
            c, keep, rows, ss = fit_nest_circle(
                p_F,
                view,
                session,
                nest,
                limits,
                sh.poses,
                sh.lines[:, 3],
                tracker_floor(sh.sigma),
                frame_covariance(p_F, shape_F),
            )
            name = _circle_name(nest, view)
            fits[name], causes[name] = ss, _circle_cause(nest, view)
            estimates.append(
                AxisEstimate(
                    view.joint,
                    session,
                    nest,
                    view.frame,
                    c.centre,
                    c.normal,
                    c.cov[:6, :6],
                    frame.home,
                    sigma,
                    c.radius,
                    c.rms,
                    c.arc_deg,
                    c.n_points,
                )
            )
            residuals.append(_residual_rows(session, view, nest, sh.poses[keep], c.residuals))
            outliers += rows
    _require(estimates, session, views, layout, df["target"].unique())
    judge_noise(session, fits, stated, causes)
    table = outlier_table(outliers)
    log_outliers(table, log)
    return SessionAxes(session, tuple(estimates), pd.concat(residuals, ignore_index=True), table)
