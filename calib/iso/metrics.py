"""ISO 9283 pose accuracy and repeatability of the MedRUE (docs/MODEL.md, "ISO 9283 assessment").

The test box, its nine points and the cycle path that the controller runs, and the metrics
computed from the measured SMR positions of one or more sessions: APA (accuracy), RP
(repeatability), RPA (relative accuracy) per point, and vAP (multi-directional variation) at
P1. Everything is in mm and in the world frame Φ_W.

Input tables follow the iso session table of ``docs/ARCHITECTURE.md``: one row per measured
pose with ``session, pose, point, x, y, z, cmd_x, cmd_y, cmd_z`` (``cycle`` is carried along
but not needed). Several sessions may be pooled: clusters pool all sessions, while
"the shot before" (RPA pairs, vAP approach directions) is always looked up within a session.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

POINTS: tuple[str, ...] = tuple(f"P{i}" for i in range(1, 10))
"""Point labels, P1 the centre of the box."""

CORNER_SIGNS: NDArray[np.float64] = np.array(
    [
        [-1, -1, -1],  # C1   lower face (z−), counter-clockwise seen from above
        [+1, -1, -1],  # C2
        [+1, +1, -1],  # C3
        [-1, +1, -1],  # C4
        [-1, -1, +1],  # C5   upper face: C5..C8 above C1..C4
        [+1, -1, +1],  # C6
        [+1, +1, +1],  # C7
        [-1, +1, +1],  # C8
    ],
    dtype=float,
)
"""Signs of the half-sizes along x_W, y_W, z_W of the corners C1..C8, shape ``(8, 3)``."""

CORNER_FRACTION = 0.8
"""ISO 9283 puts P2..P9 at 80 % of the way from P1 to the corners."""

CYCLE: tuple[str, ...] = (
    "P9", "P1", "P8", "P1", "P7", "P1", "P6", "P1",
    "P5", "P1", "P4", "P1", "P3", "P1", "P2", "P1",
)  # fmt: skip
"""Points visited by one cycle; P1 is reached from each of the eight other points."""

XYZ: list[str] = ["x", "y", "z"]
CMD: list[str] = ["cmd_x", "cmd_y", "cmd_z"]

METRIC_COLUMNS: tuple[str, ...] = (
    "model", "point", "n",
    "APA", "APAx", "APAy", "APAz",
    "RP", "RPx", "RPy", "RPz",
    "RPA", "RPAx", "RPAy", "RPAz",
)  # fmt: skip
"""Columns of ``results/<campaign>/iso/<model>.parquet`` (docs/CAMPAIGN.md)."""

CMD_TOL = 1e-6
"""mm; commanded positions of one point further apart than this are different points."""

# --------------------------------------------------------------------------- geometry / path


def _vec3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from exc
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


def iso_points(centre: ArrayLike, half_size: ArrayLike) -> NDArray[np.float64]:
    """The nine ISO 9283 points of a box.

    Parameters
    ----------
    centre : (3,) array_like
        Centre of the box in Φ_W, mm; this is P1.
    half_size : (3,) array_like
        Half-sizes of the box along x_W, y_W, z_W, mm, all > 0.

    Returns
    -------
    (9, 3) ndarray
        Row ``k`` is P_{k+1}: P1 = centre, P_{j+1} = P1 + 0.8 (C_j − P1) with the corners
        C_j = centre + ``CORNER_SIGNS[j-1]`` · half_size.
    """
    c = _vec3(centre, "centre")
    h = _vec3(half_size, "half_size")
    if (h <= 0).any():
        # A zero or negative half-size would merge or renumber points.
        raise ValueError(f"half_size must be > 0 along every axis, got {h.tolist()}")
    corners = c + CORNER_SIGNS * h  # (8, 3)
    return np.vstack([c, c + CORNER_FRACTION * (corners - c)])


def _check_cycles(cycles: object) -> int:
    # bool is an int subclass; True cycles is a config mistake, not 1.
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 1:
        raise ValueError(f"cycles must be an integer >= 1, got {cycles!r}")
    return int(cycles)


def iso_path(cycles: int) -> pd.DataFrame:
    """The ISO 9283 cycle path, pose by pose.

    Parameters
    ----------
    cycles : int
        Number of cycles, >= 1 (30 in the reference campaign).

    Returns
    -------
    pd.DataFrame, ``16 * cycles`` rows
        ``pose`` (int64, 1…), ``cycle`` (int64, 1…), ``point`` (str): each cycle visits
        P9 P1 P8 P1 P7 P1 P6 P1 P5 P1 P4 P1 P3 P1 P2 P1.
    """
    n = _check_cycles(cycles)
    k = len(CYCLE)
    return pd.DataFrame(
        {
            "pose": np.arange(1, k * n + 1, dtype=np.int64),
            "cycle": np.repeat(np.arange(1, n + 1, dtype=np.int64), k),
            "point": pd.Series(np.tile(CYCLE, n), dtype=str),
        }
    )


def _point_index(points: pd.Series) -> NDArray[np.intp]:
    """Row of :func:`iso_points` for each label ``"P1"…"P9"``, shape ``(n,)``."""
    return points.map({p: i for i, p in enumerate(POINTS)}).to_numpy(dtype=np.intp)


def iso_targets(iso_cfg: Mapping[str, object]) -> pd.DataFrame:
    """The commanded path of a campaign.yaml ``iso:`` block.

    Parameters
    ----------
    iso_cfg : mapping
        ``centre`` (3,), ``half_size`` (3,) in mm (Φ_W), ``cycles`` (int). ``gamma`` (the tool
        orientation, deg) may be present; it does not move the SMR targets and is left to
        the inverse kinematics that turns these targets into joint values.

    Returns
    -------
    pd.DataFrame, ``16 * cycles`` rows
        :func:`iso_path` columns plus ``cmd_x, cmd_y, cmd_z`` (float64, mm, Φ_W).
    """
    missing = [k for k in ("centre", "half_size", "cycles") if k not in iso_cfg]
    if missing:
        raise ValueError(f"iso block is missing key(s): {', '.join(missing)}")
    points = iso_points(iso_cfg["centre"], iso_cfg["half_size"])  # type: ignore[arg-type]
    path = iso_path(iso_cfg["cycles"])  # type: ignore[arg-type]
    cmd = points[_point_index(path["point"])]
    return path.assign(cmd_x=cmd[:, 0], cmd_y=cmd[:, 1], cmd_z=cmd[:, 2])


# --------------------------------------------------------------------------- validation


def _require_columns(df: pd.DataFrame, required: Sequence[str]) -> None:
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(f"ISO table is missing column(s): {', '.join(missing)}")


def _float_block(df: pd.DataFrame, cols: Sequence[str]) -> NDArray[np.float64]:
    try:
        # na_value: nullable Float64 columns would otherwise refuse to convert <NA>.
        return df[list(cols)].to_numpy(dtype=float, na_value=np.nan)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"columns {', '.join(cols)} must be numeric") from exc


def _first_bad(df: pd.DataFrame, bad: NDArray[np.bool_]) -> pd.Series:
    return df.loc[bad].iloc[0]


def _prepare(df: pd.DataFrame, coords: Sequence[str]) -> pd.DataFrame:
    """Validated copy of ``df`` sorted by session then pose, with a fresh index.

    Checks the columns, the point labels, finite ``coords``, one row per (session, pose).
    ``session`` and ``point`` become ``str``.
    """
    _require_columns(df, ["session", "pose", "point", *coords])
    out = df.copy()
    if out["session"].isna().any():
        raise ValueError("session must be given on every row")
    out["session"] = out["session"].astype(str)

    bad = ~out["point"].isin(POINTS).to_numpy()
    if bad.any():
        labels = sorted({str(p) for p in out.loc[bad, "point"]})
        raise ValueError(f"point label(s) outside P1..P9: {', '.join(labels)}")
    out["point"] = out["point"].astype(str)

    pose = _float_block(out, ["pose"])[:, 0]
    if not (np.isfinite(pose) & (pose == np.round(pose))).all():
        raise ValueError("pose must be an integer on every row")

    values = _float_block(out, coords)
    bad = np.asarray(~np.isfinite(values).all(axis=1))
    if bad.any():
        row = _first_bad(out, bad)
        raise ValueError(
            f"non-finite coordinates in session {row['session']!r} pose {row['pose']} ({int(bad.sum())} row(s) in all)"
        )
    out[list(coords)] = values

    dup = out.duplicated(["session", "pose"]).to_numpy()
    if dup.any():
        # With two shots at one pose "the shot before" is ambiguous.
        row = _first_bad(out, dup)
        raise ValueError(f"session {row['session']!r} has pose {row['pose']} more than once")

    # Stable sort: the pairing rule is "immediately preceding pose within the session".
    return out.sort_values(["session", "pose"], kind="stable").reset_index(drop=True)


def _predecessor(df: pd.DataFrame, cols: Sequence[str]) -> pd.DataFrame:
    """``cols`` of the previous pose of the same session (NaN for a session's first pose).

    ``df`` must be sorted by session then pose (:func:`_prepare`).
    """
    return df.groupby("session", sort=False)[list(cols)].shift(1)


def _check_shot_counts(df: pd.DataFrame) -> None:
    counts = df["point"].value_counts().reindex(list(POINTS), fill_value=0)
    few = counts[counts < 2]
    if len(few):
        listed = ", ".join(f"{p} ({n} shot{'s' if n != 1 else ''})" for p, n in few.items())
        raise ValueError(f"every point needs at least 2 shots for RP; too few at {listed}")


def _commanded(df: pd.DataFrame) -> pd.DataFrame:
    """Commanded position per point, ``(9, 3)`` frame indexed by point.

    Raises if the commanded values of a point disagree by more than ``CMD_TOL`` anywhere;
    the reference is the point's first row (first session, lowest pose).
    """
    first = df.groupby("point")[[*CMD, "session", "pose"]].transform("first")
    dev = np.linalg.norm(df[CMD].to_numpy() - first[CMD].to_numpy(dtype=float), axis=1)
    bad = dev > CMD_TOL
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        row, ref = df.iloc[i], first.iloc[i]
        raise ValueError(
            f"commanded position of {row['point']} in session {row['session']!r} "
            f"(pose {row['pose']}) differs by {dev[i]:.3g} mm from session "
            f"{ref['session']!r} (pose {ref['pose']})"
        )
    return df.groupby("point")[CMD].first().reindex(list(POINTS))


# --------------------------------------------------------------------------- metrics


def _norm_and_axes(d: NDArray[np.float64], prefix: str) -> dict[str, NDArray[np.float64]]:
    """``{prefix: |d|, prefix+'x': |d_x|, …}`` for ``d : (n, 3)``."""
    a = np.abs(d)
    return {prefix: np.linalg.norm(d, axis=1), **{prefix + s: a[:, k] for k, s in enumerate("xyz")}}


def rpa_pairs(df: pd.DataFrame) -> pd.DataFrame:
    """The (P1 → P_i) pairs of the RPA, one row per P_i shot that has one.

    A P_i shot (i ≠ 1) is paired with the pose immediately before it in pose order within
    its session, if that pose is a P1 shot; otherwise (e.g. the first P9 of a session) it
    is skipped. Pairs never span two sessions.

    Parameters
    ----------
    df : pd.DataFrame
        ``session, pose, point, x, y, z`` (mm, Φ_W), one row per pose.

    Returns
    -------
    pd.DataFrame
        ``session, pose, point`` of the P_i shot, ``p1_pose`` of its P1 shot and the measured
        ``dx, dy, dz`` = p_i − p_1 (mm), sorted by session then pose.
    """
    shots = _prepare(df, XYZ)
    return _pairs(shots)


def _pairs(shots: pd.DataFrame) -> pd.DataFrame:
    prev = _predecessor(shots, ["point", "pose", *XYZ])
    keep = ((shots["point"] != "P1") & (prev["point"] == "P1")).to_numpy()
    d = shots.loc[keep, XYZ].to_numpy() - prev.loc[keep, XYZ].to_numpy(dtype=float)
    return pd.DataFrame(
        {
            "session": shots.loc[keep, "session"].to_numpy(),
            "pose": shots.loc[keep, "pose"].to_numpy(),
            "point": shots.loc[keep, "point"].to_numpy(),
            "p1_pose": prev.loc[keep, "pose"].to_numpy(),
            "dx": d[:, 0],
            "dy": d[:, 1],
            "dz": d[:, 2],
        }
    )


def iso_metrics(df: pd.DataFrame, model: str) -> pd.DataFrame:
    """APA, RP and RPA of every ISO point (docs/MODEL.md), pooling all sessions of ``df``.

    Parameters
    ----------
    df : pd.DataFrame
        One row per measured pose: ``session`` (str), ``pose`` (int), ``point`` (``"P1"``…
        ``"P9"``), ``x, y, z`` (measured SMR centre, mm, Φ_W), ``cmd_x, cmd_y, cmd_z``
        (commanded, mm, Φ_W). Other columns (``cycle``…) are ignored. Every pose of a
        session must be present: "the shot before" is the previous row in pose order.
    model : str
        Written to the ``model`` column (``"nominal"`` or ``"calibrated"``).

    Returns
    -------
    pd.DataFrame, 9 rows (P1…P9)
        ``METRIC_COLUMNS``: ``n`` the cluster size; with p̄ the barycentre, p̂ the
        commanded point and l = |p − p̄|:
        ``APA = |p̄ − p̂|``, ``APAx = |x̄ − x̂|`` …;
        ``RP = mean(l) + 3 std(l, ddof=1)``, ``RPx`` with l = |x − x̄| …;
        ``RPA = |mean(p_i − p_1) − (p̂_i − p̂_1)|`` over the pairs of :func:`rpa_pairs`,
        ``RPAx`` with the x components …; RPA* is NaN for P1 (and for a point without pairs).

    Raises
    ------
    ValueError
        Missing columns, labels outside P1..P9, non-finite coordinates (naming session and
        pose), a repeated (session, pose), a point with fewer than 2 shots, or commanded
        positions of one point that disagree by more than ``CMD_TOL`` (naming point and
        session).
    """
    shots = _prepare(df, [*XYZ, *CMD])
    _check_shot_counts(shots)
    cmd = _commanded(shots)

    by_point = shots.groupby("point")
    bary = by_point[XYZ].mean().reindex(list(POINTS))  # (9, 3)

    # Repeatability: distances of each shot to its own cluster's barycentre.
    d = shots[XYZ].to_numpy() - by_point[XYZ].transform("mean").to_numpy()
    spread = pd.DataFrame(_norm_and_axes(d, "RP")).groupby(shots["point"].to_numpy())
    rp = (spread.mean() + 3.0 * spread.std(ddof=1)).reindex(list(POINTS))

    apa = pd.DataFrame(_norm_and_axes(bary.to_numpy() - cmd.to_numpy(), "APA"), index=bary.index)

    # Relative accuracy: mean measured step from P1 against the commanded step.
    pairs = _pairs(shots)
    mean_step = pairs.groupby("point")[["dx", "dy", "dz"]].mean().reindex(list(POINTS))
    cmd_step = cmd.to_numpy() - cmd.loc["P1"].to_numpy()
    # P1 is the reference of every step, never a step itself: it has no pairs, so NaN here.
    rpa = pd.DataFrame(_norm_and_axes(mean_step.to_numpy() - cmd_step, "RPA"), index=bary.index)

    out = pd.concat([apa, rp, rpa], axis=1)
    out.insert(0, "n", by_point.size().reindex(list(POINTS)).astype(np.int64))
    out.insert(0, "point", pd.Series(POINTS, index=out.index, dtype=str))
    out.insert(0, "model", pd.Series(str(model), index=out.index, dtype=str))
    return out.reset_index(drop=True)[list(METRIC_COLUMNS)]


def p1_approach_clusters(df: pd.DataFrame) -> pd.DataFrame:
    """Every P1 shot labelled with the point it was approached from.

    Parameters
    ----------
    df : pd.DataFrame
        ``session, pose, point, x, y, z`` (mm, Φ_W), one row per pose; other columns are
        carried along.

    Returns
    -------
    pd.DataFrame
        The P1 rows of ``df`` sorted by session then pose, plus ``approach`` (str): the point
        of the pose immediately before within the session, NaN for a session's first pose.
    """
    shots = approach_labels(df)
    return shots.loc[(shots["point"] == "P1").to_numpy()].reset_index(drop=True)


def approach_labels(df: pd.DataFrame) -> pd.DataFrame:
    """Every shot labelled with the point it was approached from.

    ``df``: ``session, pose, point, x, y, z`` (mm, Φ_W), one row per pose. Returns its rows
    sorted by session then pose, plus ``approach``: the point of the session's previous pose
    (NaN for its first).
    """
    shots = _prepare(df, XYZ)
    return shots.assign(approach=_predecessor(shots, ["point"])["point"])


def cluster_spread(clusters: pd.DataFrame) -> float:
    """The largest distance (mm) between two approach directions' barycentres.

    ``clusters``: ``approach, x, y, z`` (mm) of one point's shots that have a predecessor; 0 with a
    single direction.
    """
    bary = clusters.groupby("approach")[XYZ].mean().to_numpy()  # (k, 3)
    dist = np.linalg.norm(bary[:, None, :] - bary[None, :, :], axis=-1)  # (k, k)
    return float(dist.max())


def vap_p1(df: pd.DataFrame) -> float:
    """Multi-directional pose accuracy variation vAP at P1, mm.

    The P1 shots are grouped by approach point (:func:`p1_approach_clusters`; shots without
    a predecessor are left out) and vAP is the largest distance between two of the groups'
    barycentres (0 with a single approach direction).

    Parameters
    ----------
    df : pd.DataFrame
        ``session, pose, point, x, y, z`` (mm, Φ_W), one row per pose.

    Returns
    -------
    float
    """
    clusters = p1_approach_clusters(df).dropna(subset=["approach"])
    if clusters.empty:
        raise ValueError("vAP needs P1 shots with a preceding pose; there are none")
    return cluster_spread(clusters)
