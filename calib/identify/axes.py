"""Joint axes from one sweep or link session: circle fits per nest (MODEL.md §2, §4).

A sweep's circles are fitted in the tracker frame; a link session's in the three-nest
frame of the neighbouring link, then carried to the tracker frame at the home pose. Each
nest gives one :class:`AxisEstimate`; combining them is :mod:`calib.identify.joints`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import pose_rows
from calib.fit import CircleFit, fit_circle, fit_rigid, frame_from_points
from calib.fit.errors import FitError
from calib.identify.topology import View, link_views, sweep_views
from calib.model import JOINTS
from calib.rotations import apply, invert

Array = NDArray[np.float64]


class AxisError(ValueError):
    """A session whose shots cannot give the joint axes it should."""


@dataclass(frozen=True)
class FitLimits:
    """What a circle fit must achieve to be used.

    Attributes
    ----------
    min_arc_deg : shortest arc a nest must trace (deg).
    max_rms : largest RMS point-to-circle distance (mm). A nest listed under the wrong link,
        or a link that slipped, does not trace a circle; its fit must stop the run rather
        than yield numbers. Tracker noise gives about 0.01 mm, link-frame views 0.02–0.05 mm.
    """

    min_arc_deg: float = 20.0
    max_rms: float = 0.25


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
    """Every axis estimate of one session, with the fits' residuals for the report."""

    session: str
    estimates: tuple[AxisEstimate, ...]
    residuals: pd.DataFrame  # session, joint, nest, frame, pose, radial, axial (mm)

    def to_table(self) -> pd.DataFrame:
        """One row per estimate; ``cov`` flattened into 36 columns."""
        rows = []
        for e in self.estimates:
            row = {"session": e.session, "joint": e.joint, "nest": e.nest, "frame": e.frame,
                   "n_points": e.n_points, "rms": e.rms, "arc_deg": e.arc_deg, "radius": e.radius,
                   "cx": e.centre[0], "cy": e.centre[1], "cz": e.centre[2],
                   "nx": e.normal[0], "ny": e.normal[1], "nz": e.normal[2], "home_sigma": e.home_sigma}
            row |= {f"cov_{i}{j}": e.cov[i, j] for i in range(6) for j in range(6)}
            home = np.full(9, np.nan) if e.home is None else e.home.ravel()
            row |= {f"home_{k}": home[k] for k in range(9)}
            rows.append(row)
        return pd.DataFrame(rows)

    @classmethod
    def from_tables(cls, table: pd.DataFrame, residuals: pd.DataFrame) -> "SessionAxes":
        """Inverse of :meth:`to_table` (with the residual table)."""
        est = []
        for r in table.itertuples(index=False):
            d = r._asdict()
            cov = np.array([[d[f"cov_{i}{j}"] for j in range(6)] for i in range(6)])
            home = np.array([d[f"home_{k}"] for k in range(9)])
            est.append(AxisEstimate(d["joint"], d["session"], d["nest"], d["frame"],
                                    np.array([d["cx"], d["cy"], d["cz"]]), np.array([d["nx"], d["ny"], d["nz"]]),
                                    cov, None if np.isnan(home).any() else home.reshape(3, 3),
                                    float(d["home_sigma"]), d["radius"], d["rms"], d["arc_deg"], int(d["n_points"])))
        session = str(table["session"].iloc[0]) if len(table) else ""
        return cls(session, tuple(est), residuals)


#: how far (mm, deg) a logged joint may be from the model's home and still be "at home":
#: a log in rad or m with 6 decimals carries 6e-5° and 1e-3 mm of rounding
HOME_TOLERANCE = 2e-3


def _poses(df: pd.DataFrame) -> pd.DataFrame:
    """One row per pose: its joint values, index ``pose``."""
    return df.drop_duplicates("pose").set_index("pose")[list(JOINTS)]


def home_pose(df: pd.DataFrame, home: Sequence[float], session: str) -> int:
    """The pose whose joints equal the model's home (CAMPAIGN.md), within :data:`HOME_TOLERANCE`."""
    poses = _poses(df)
    match = np.all(np.abs(poses.to_numpy(dtype=float) - np.asarray(home)) <= HOME_TOLERANCE, axis=1)
    if not match.any():
        raise AxisError(f"{session}.robot.csv: no home pose (a pose with joints equal to the model's home "
                        f"{dict(zip(JOINTS, home))})")
    return int(poses.index[np.flatnonzero(match)[0]])


def check_sweep_log(df: pd.DataFrame, session: str, joint: str, home: Sequence[float], min_arc_deg: float) -> None:
    """A sweep moves its own joint over at least ``min_arc_deg`` and keeps every other one at home."""
    poses = _poses(df)
    q = poses.to_numpy(dtype=float)
    col = JOINTS.index(joint)
    off = np.abs(q - np.asarray(home)) > HOME_TOLERANCE
    off[:, col] = False
    if off.any():
        k, j = np.argwhere(off)[0]
        raise AxisError(f"{session}.robot.csv pose {poses.index[k]}: {JOINTS[j]} = {q[k, j]:g}, but a sweep of "
                        f"{joint} keeps every other joint at home ({JOINTS[j]} = {home[j]:g}); "
                        f"{int(off.any(axis=1).sum())} pose(s) affected")
    span = float(np.ptp(q[:, col])) if len(q) else 0.0
    if span < min_arc_deg:
        raise AxisError(f"{session}.robot.csv: {joint} moves over {span:g}° only; a sweep needs at least "
                        f"{min_arc_deg:g}° (min_arc_deg)")


def _shots(df: pd.DataFrame, names: Sequence[str]) -> tuple[Array, Array]:
    """Poses shot for every one of ``names``, and the shots ``(n_poses, k, 3)`` in pose order."""
    sub = df[df["target"].isin(list(names))]
    if set(names) - set(sub["target"]):
        return np.zeros(0, dtype=np.int64), np.zeros((0, len(names), 3))
    wide = sub.pivot(index="pose", columns="target", values=["x", "y", "z"]).dropna()
    poses = wide.index.to_numpy()
    pts = np.stack([wide[[("x", n), ("y", n), ("z", n)]].to_numpy(dtype=float) for n in names], axis=1)
    return poses, pts


def _fit(points: Array, view: View, session: str, nest: str, limits: FitLimits) -> CircleFit:
    where = "tracker frame" if view.frame == "L" else f"frame of {view.frame}"
    try:
        fit = fit_circle(points, min_arc_deg=limits.min_arc_deg)
    except FitError as exc:
        raise AxisError(f"{session}: circle of nest {nest} about {view.joint} ({where}): {exc}") from None
    if fit.rms > limits.max_rms:
        raise AxisError(f"{session}: circle of nest {nest} about {view.joint} ({where}): RMS {fit.rms:.3f} mm "
                        f"exceeds {limits.max_rms} mm (max_fit_rms): is {nest} fixed to {view.traced} as "
                        "campaign.yaml says, and did the link not slip?")
    return fit


def _residual_rows(session: str, view: View, nest: str, poses: Array, res: Array) -> pd.DataFrame:
    return pd.DataFrame({"session": session, "joint": view.joint, "nest": nest, "frame": view.frame,
                         "pose": poses.astype(np.int64), "radial": res[:, 0], "axial": res[:, 1]})


def sweep_axes(df: pd.DataFrame, session: str, mech: str, joint: str, layout: Mapping[str, Sequence[str]],
               home: Sequence[float], limits: FitLimits = FitLimits()) -> SessionAxes:
    """Axes traced in the tracker frame while ``joint`` sweeps (topology decides which)."""
    df = pose_rows(df)
    check_sweep_log(df, session, joint, home, limits.min_arc_deg)
    estimates, residuals = [], []
    for view in sweep_views(mech, joint):
        for nest in layout.get(view.traced, []):
            poses, pts = _shots(df, [nest])
            if len(poses) == 0:
                continue
            c = _fit(pts[:, 0], view, session, nest, limits)
            estimates.append(AxisEstimate(view.joint, session, nest, "L", c.centre, c.normal, c.cov[:6, :6],
                                          None, float("nan"), c.radius, c.rms, c.arc_deg, c.n_points))
            residuals.append(_residual_rows(session, view, nest, poses, c.residuals))
    _require(estimates, session, [v.joint for v in sweep_views(mech, joint)])
    return SessionAxes(session, tuple(estimates), pd.concat(residuals, ignore_index=True))


def _require(estimates: Sequence[AxisEstimate], session: str, joints: Sequence[str]) -> None:
    missing = sorted(set(joints) - {e.joint for e in estimates})
    if missing:
        raise AxisError(f"{session}: no nest traces {missing}; check the nests listed in campaign.yaml")


def rigid_sigma(pts: Array) -> tuple[float, int]:
    """Per-coordinate σ of shots of one rigid nest set, from rigid-body residuals.

    ``pts : (n_poses, k, 3)``; the shape is the mean in the first pose's best-fit frame.
    Returns (σ, degrees of freedom).
    """
    n, k, _ = pts.shape
    shape = pts[0]
    for _ in range(2):  # refine the mean shape once: the first pose's noise would bias it
        aligned = [apply(invert(fit_rigid(shape, p).T), p) for p in pts]
        shape = np.mean(aligned, axis=0)
    ss = sum(float(np.sum(fit_rigid(shape, p).residuals ** 2)) for p in pts)
    dof = 3 * k * n - 6 * n - 3 * k + 6
    return float(np.sqrt(ss / dof)), dof


def link_axes(df: pd.DataFrame, session: str, mech: str, layout: Mapping[str, Sequence[str]],
              home: Sequence[float], limits: FitLimits = FitLimits()) -> SessionAxes:
    """Axes between moving links, each seen in the three-nest frame of its neighbour."""
    df = pose_rows(df)
    h = home_pose(df, home, session)
    views = link_views(mech, layout)
    frames = {v.frame for v in views}
    sig2, dofs = [], []
    for link in sorted(frames):
        _, pts = _shots(df, layout[link])
        if len(pts) < 3:
            raise AxisError(f"{session}: link {link} needs its nests shot in at least 3 poses, got {len(pts)}")
        s, dof = rigid_sigma(pts)
        sig2.append(s**2 * dof)
        dofs.append(dof)
    sigma = float(np.sqrt(sum(sig2) / sum(dofs)))
    estimates, residuals = [], []
    for view in views:
        frame_nests = list(layout[view.frame])[:3]
        for nest in layout[view.traced]:
            poses, pts = _shots(df, [*frame_nests, nest])
            if h not in poses:
                raise AxisError(f"{session}: the home pose {h} lacks a shot of {[*frame_nests, nest]}")
            T_L_F = frame_from_points(pts[:, 0], pts[:, 1], pts[:, 2])
            p_F = apply(invert(T_L_F), pts[:, 3])
            c = _fit(p_F, view, session, nest, limits)
            home_shots = pts[int(np.flatnonzero(poses == h)[0]), :3]
            estimates.append(AxisEstimate(view.joint, session, nest, view.frame, c.centre, c.normal, c.cov[:6, :6],
                                          home_shots, sigma, c.radius, c.rms, c.arc_deg, c.n_points))
            residuals.append(_residual_rows(session, view, nest, poses, c.residuals))
    _require(estimates, session, [v.joint for v in views])
    return SessionAxes(session, tuple(estimates), pd.concat(residuals, ignore_index=True))
