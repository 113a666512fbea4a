"""The shots of the world sessions (world/nests, world/origin, world/plate, world/guide) the
world frame is built from, and their screening for gross errors: each shot far off its fit
(the nests' and the origin's means, the plate's plane, the carriage's path along the guide)
is left out and named (docs/METHOD.md, "Gross errors").
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import pose_rows
from calib.fit import fit_line, fit_plane
from calib.fit.errors import FitError
from calib.fit.path import choose_degree, fit_path, path_leverage, path_offsets
from calib.fit.plane import plane_jacobian
from calib.fit.robust import (
    Problem,
    Rejection,
    least_median,
    max_rejections,
    outlier_table,
    reject,
    robust_means,
    tracker_floor,
    worst_lines,
)

Array = NDArray[np.float64]
#: the groups of repeated shots whose means the world frame uses, and their sessions
REPEATED = ("PW1", "PW2", "PW3", "origin")
#: which session each group of :class:`WorldShots` comes from (for messages without labels)
GROUP_SESSION = {
    "PW1": "world/nests",
    "PW2": "world/nests",
    "PW3": "world/nests",
    "origin": "world/origin",
    "plate": "world/plate",
    "guide": "world/guide",
}
#: fewest plate spots (docs/CAMPAIGN.md), before and after leaving out outliers
MIN_PLATE = 6
#: fewest guide shots the line fit is judged on
MIN_GUIDE = 3
#: how far off its straight line a guide's carriage may run (mm): tens of µm on a real guide
#: (docs/MODEL.md); the shots further off the least-median line do not shape the first path
GUIDE_STRAIGHTNESS = 0.2
#: what identifies a shot in the outlier table and messages
LABEL_COLUMNS = ("session", "line", "pose", "target", "sigma")
log = logging.getLogger(__name__)


class WorldError(ValueError):
    """World sessions that cannot define the frames."""


@dataclass(frozen=True)
class WorldShots:
    """The shots the world frame is built from, all in Φ_L (mm).

    nests : name -> (k, 3) repeated shots of PW1, PW2, PW3.
    plate : (m, 3) SMR centres on the plate; origin : (k, 3); guide : (n, 3) in pose order
    with ``guide_q1 : (n,)``.
    labels : group (``PW1`` … ``PW3``, ``origin``, ``plate``, ``guide``) -> one row per shot,
        in the order of the arrays: ``session, line, pose, target, sigma`` (the tracker file's
        line and the shot's σ, mm); groups without labels are named by their position.
    """

    nests: Mapping[str, Array]
    plate: Array
    origin: Array
    guide: Array
    guide_q1: Array
    labels: Mapping[str, pd.DataFrame] = field(default_factory=dict)

    def points(self, group: str) -> Array:
        """(k, 3) the shots of one group."""
        if group in ("PW1", "PW2", "PW3"):
            return np.asarray(self.nests.get(group, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        return np.asarray(getattr(self, group), dtype=float).reshape(-1, 3)

    def label(self, group: str) -> pd.DataFrame:
        """The group's labels (:data:`LABEL_COLUMNS`), made up from positions when absent."""
        n = len(self.points(group))
        df = self.labels.get(group)
        if df is not None and len(df) == n:
            return df.reset_index(drop=True)
        target = (
            group
            if group in ("PW1", "PW2", "PW3")
            else {"origin": "origin SMR", "plate": "plate spot", "guide": "guide SMR"}[group]
        )
        return pd.DataFrame(
            {
                "session": GROUP_SESSION[group],
                "line": np.full(n, -1, dtype=np.int64),
                "pose": np.arange(1, n + 1, dtype=np.int64),
                "target": target,
                "sigma": np.full(n, np.nan),
            }
        )

    def subset(self, keep: Mapping[str, NDArray[np.bool_]]) -> WorldShots:
        """The same shots without the ones ``keep`` (group -> mask) leaves out."""

        def pick(group: str) -> Array:
            return self.points(group)[keep[group]] if group in keep else self.points(group)

        labels = {
            g: self.label(g)[keep[g]].reset_index(drop=True) if g in keep else self.label(g)
            for g in (*REPEATED, "plate", "guide")
        }
        q1 = np.asarray(self.guide_q1, dtype=float)
        return WorldShots(
            {n: pick(n) for n in self.nests},
            pick("plate"),
            pick("origin"),
            pick("guide"),
            q1[keep["guide"]] if "guide" in keep else q1,
            labels,
        )


def _outlier_rows(labels: pd.DataFrame, idx: Iterable[int], fit: str, rej: Rejection) -> list[dict]:
    rows = []
    for i in idx:
        lab = labels.iloc[int(i)]
        rows.append(
            {
                "session": str(lab["session"]),
                "line": int(lab["line"]),
                "pose": int(lab["pose"]),
                "target": str(lab["target"]),
                "fit": fit,
                "residual": float(rej.norm[i]),
                "threshold": float(rej.threshold[i]),
                **rej.judged(i),
            }
        )
    return rows


def _fitting(what: str, fit):
    """``fit`` with a FitError worded as a world frame problem."""

    def run(keep):
        try:
            return fit(keep)
        except FitError as exc:
            raise WorldError(f"world frame: {what}: {exc}") from None

    return run


def _repeated_outliers(shots: WorldShots) -> tuple[dict[str, NDArray[np.bool_]], list[dict]]:
    """Means of the repeated shots of PW1, PW2, PW3 and the origin SMR (:func:`robust_means`)."""
    groups = [g for g in REPEATED if len(shots.points(g))]
    pts = np.concatenate([shots.points(g) for g in groups])
    gid = np.concatenate([np.full(len(shots.points(g)), g, dtype=object) for g in groups])
    labels = pd.concat([shots.label(g) for g in groups], ignore_index=True)
    _, rej = robust_means(pts, gid, tracker_floor(labels["sigma"]))
    keep, rows = {}, []
    for g in groups:
        mine = np.flatnonzero(gid == g)
        fit = "mean of the origin SMR" if g == "origin" else f"mean of {g}"
        group_rows = _outlier_rows(labels, [i for i in rej.rejected if gid[i] == g], fit, rej)
        if len(group_rows) > max_rejections(len(mine)) or not rej.keep[mine].any():
            session, target = group_rows[0]["session"], group_rows[0]["target"]
            raise WorldError(
                f"{session}.tracker.csv: {len(group_rows)} of {len(mine)} shots of {target} are far from their "
                f"mean (robust σ {rej.sigma:.4f} mm per coordinate; at most {max_rejections(len(mine))} may be "
                "left out): did the SMR move in its nest, or are shots of another target named after it? Worst: "
                + worst_lines(outlier_table(group_rows))
            )
        keep[g] = rej.keep[mine]
        rows += group_rows
    return keep, rows


def nest_means(nests: pd.DataFrame, names: Sequence[str]) -> dict[str, Array]:
    """Robust mean position of each world nest's shots in a ``world/nests`` table (its pose rows).

    The same means the world frame is built from (:func:`calib.fit.robust.robust_means` at the
    tracker's noise): a beam break of any size is left out, whereas within 1 mm of the median
    would keep one of 0.5–1 mm and move the nest by a fifth of it.
    """
    rows = pose_rows(nests)
    rows = rows[rows["target"].isin(list(names))]
    if rows.empty:
        return {}
    sigma = rows["sigma"] if "sigma" in rows.columns else None
    found, rej = robust_means(
        rows[["x", "y", "z"]].to_numpy(dtype=float), rows["target"].to_numpy(dtype=object), tracker_floor(sigma)
    )
    return {str(n): rej.model[k] for k, n in enumerate(found)}


def _plate_outliers(shots: WorldShots) -> tuple[NDArray[np.bool_], list[dict]]:
    pts, labels = shots.points("plate"), shots.label("plate")
    fit = _fitting("plate", lambda keep: fit_plane(pts[keep]))

    def heights(pl) -> Array:
        return ((pts - pl.point) @ pl.normal)[:, None]

    def leverage(pl, keep) -> Array:
        J = plane_jacobian(pts - pl.point, pl.u, pl.v)
        return np.einsum("ij,jk,ik->i", J, np.linalg.pinv(J[keep].T @ J[keep]), J)

    start = least_median(lambda keep: fit_plane(pts[keep]), heights, len(pts), 3)
    problem = Problem(n=len(pts), dof=1, n_params=3, fit=fit, residuals=heights, leverage=leverage)
    rej = reject(problem, floor=tracker_floor(labels["sigma"]), min_keep=MIN_PLATE, start=start)
    rows = _outlier_rows(labels, rej.rejected, "plate plane", rej)
    left = int(rej.keep.sum())
    if not rej.complete or rej.n_rejected > max_rejections(len(pts)) or left < MIN_PLATE:
        session = rows[0]["session"] if rows else "world/plate"
        raise WorldError(
            f"{session}.tracker.csv: {rej.n_rejected} of {len(pts)} plate spots are far off the plate's plane "
            f"(robust σ {rej.sigma:.4f} mm; at most {max_rejections(len(pts))} may be left out, and at least "
            f"{MIN_PLATE} spots must remain): an SMR not resting on the plate, or a plate that is not flat? "
            "Worst: " + worst_lines(outlier_table(rows), with_target=True)
        )
    return rej.keep, rows


def _guide_outliers(shots: WorldShots) -> tuple[NDArray[np.bool_], list[dict]]:
    """The guide SMR's shots judged against the carriage's smooth path (:mod:`calib.fit.path`),
    not its straight line: a guide that bows by tens of µm is not scatter."""
    pts, labels = shots.points("guide"), shots.label("guide")

    def line_offsets(line) -> Array:
        d = pts - line.point
        return np.column_stack([d @ line.u, d @ line.v])

    # a robust start: the shots within GUIDE_STRAIGHTNESS of the least-median line choose the
    # path's degree and shape it first; a least-squares path through all would bend towards a
    # few gross errors
    line = least_median(lambda keep: fit_line(pts[keep]), line_offsets, len(pts), 2)
    near = np.ones(len(pts), dtype=bool)
    if line is not None and (np.linalg.norm(line_offsets(line), axis=1) <= GUIDE_STRAIGHTNESS).sum() >= MIN_GUIDE + 1:
        near = np.linalg.norm(line_offsets(line), axis=1) <= GUIDE_STRAIGHTNESS
    try:
        for _ in range(3):  # the near shots again by the path they give: the line's ends miss a wave
            degree = choose_degree(pts[near])
            path = fit_path(pts[near], degree)
            closer = np.linalg.norm(path_offsets(path, pts), axis=1) <= GUIDE_STRAIGHTNESS
            if closer.sum() < degree + 2 or (closer == near).all():
                break
            near = closer
    except FitError as exc:
        raise WorldError(f"world frame: guide: {exc}") from None
    fit = _fitting("guide", lambda keep: fit_path(pts[keep], degree))
    start = fit(near) if near.sum() >= max(MIN_GUIDE, degree + 2) else None
    problem = Problem(
        n=len(pts),
        dof=2,
        n_params=2 * (degree + 1),
        fit=fit,
        residuals=lambda path: path_offsets(path, pts),
        leverage=lambda path, keep: path_leverage(path, pts, keep),
    )
    rej = reject(problem, floor=tracker_floor(labels["sigma"]), min_keep=max(MIN_GUIDE, degree + 2), start=start)
    rows = _outlier_rows(labels, rej.rejected, "guide path", rej)
    if not rej.complete or rej.n_rejected > max_rejections(len(pts)):
        session = rows[0]["session"] if rows else "world/guide"
        shape = "a straight line" if degree == 1 else f"its line and a smooth straightness of degree {degree}"
        raise WorldError(
            f"{session}.tracker.csv: {rej.n_rejected} of {len(pts)} shots of the guide SMR are far off the "
            f"carriage's path along the guide ({shape}; robust σ "
            f"{rej.sigma:.4f} mm; at most {max_rejections(len(pts))} may be left out): an SMR that moved on the "
            "carriage, or shots of another target? Worst: " + worst_lines(outlier_table(rows))
        )
    return rej.keep, rows


def world_outliers(shots: WorldShots) -> tuple[WorldShots, pd.DataFrame]:
    """The world's shots without their outliers, and the table of those left out.

    Means of the repeated nest and origin shots (3 dof per shot), the plate's plane (1 dof:
    the distance from it) and the carriage's smooth path along the guide (2 dof: the offset
    from it, :mod:`calib.fit.path`), each by
    :func:`calib.fit.robust.reject` at the tracker's noise (the shots' ``sigma``) or the fit's
    own robust scale, whichever is larger.

    Raises
    ------
    WorldError
        More shots of one fit far off than :func:`calib.fit.robust.max_rejections` allows, or
        fewer left than the fit needs; the message names the file and its worst lines.
    """
    keep, rows = _repeated_outliers(shots)
    keep["plate"], plate_rows = _plate_outliers(shots)
    keep["guide"], guide_rows = _guide_outliers(shots)
    return shots.subset(keep), outlier_table([*rows, *plate_rows, *guide_rows])


def world_shots(sessions: Mapping[str, pd.DataFrame], targets: Mapping[str, object]) -> WorldShots:
    """Pick the world sessions' shots out of the ingested session tables."""

    def xyz(df: pd.DataFrame) -> Array:
        return df[["x", "y", "z"]].to_numpy(dtype=float)

    for key in ("world/nests", "world/plate", "world/origin", "world/guide"):
        if key not in sessions:
            raise WorldError(f"campaign has no {key} session")
    # reference shots register a session to Φ_W; they are not part of its measurement
    sessions = {key: pose_rows(sessions[key]) for key in ("world/nests", "world/plate", "world/origin", "world/guide")}
    nests_df = sessions["world/nests"]
    # campaign.yaml's targets.world names PW1, PW2, PW3 in that order
    names = list(targets["world"])  # type: ignore[call-overload]
    by_role = {role: nests_df[nests_df["target"] == name] for role, name in zip(("PW1", "PW2", "PW3"), names)}
    by_role = {role: df for role, df in by_role.items() if len(df)}
    guide = sessions["world/guide"].sort_values("pose", kind="stable")
    tables = {**by_role, "origin": sessions["world/origin"], "plate": sessions["world/plate"], "guide": guide}
    labels = {group: _labels(df, GROUP_SESSION[group]) for group, df in tables.items()}
    return WorldShots(
        {role: xyz(df) for role, df in by_role.items()},
        xyz(sessions["world/plate"]),
        xyz(sessions["world/origin"]),
        xyz(guide),
        guide["q1"].to_numpy(dtype=float),
        labels,
    )


def _labels(df: pd.DataFrame, session: str) -> pd.DataFrame:
    """:data:`LABEL_COLUMNS` of a session table's rows (in their order)."""
    n = len(df)

    def col(name: str, default: object) -> object:
        return df[name].to_numpy() if name in df.columns else np.full(n, default)

    return pd.DataFrame(
        {
            "session": col("session", session),
            "line": np.asarray(col("line", -1), dtype=np.int64),
            "pose": np.asarray(col("pose", -1), dtype=np.int64),
            "target": col("target", ""),
            "sigma": np.asarray(col("sigma", np.nan), dtype=float),
        }
    )
