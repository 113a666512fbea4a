"""The shots of a session's nests pose by pose, and the check that each link's nests move as one body.

A link's nests are listed in campaign.yaml (``nests.<mechanism>.<link>``); two nests listed
under each other's links make every later fit fail somewhere else, far from the cause. The
three nests of a link (its frame) keep their distances in every pose of every session; two
nests of different links do not, unless neither link moves. :func:`check_nest_layout` finds
the swap that makes every link rigid again, and says so.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.fit.rigid import align_many
from calib.fit.robust import tracker_floor

__all__ = [
    "AxisError",
    "NestLayoutError",
    "NestShots",
    "ShotIndex",
    "check_nest_layout",
    "distance_scatter",
    "nest_shots",
    "rigid_sigma",
]

Array = NDArray[np.float64]

#: a link's nests are "not one body" when their distances scatter by this many times the
#: tracker's noise: a swapped nest is millimetres off (tens of σ), a loose one or a beam break
#: raises σ by far less over a session's 50 or so poses
NOT_RIGID = 20.0
#: and a swap explains it when, with the two nests exchanged, every link is within this many
#: times the noise (the scatter of a rigid set's distances is the shots' noise)
RIGID = 3.0


class AxisError(ValueError):
    """A session whose shots cannot give the joint axes it should."""


class NestLayoutError(ValueError):
    """Nests listed under each other's links in campaign.yaml."""


@dataclass(frozen=True)
class NestShots:
    """The poses shot for every one of ``names``, in pose order: ``pts (n, k, 3)`` (Φ_L, mm)
    and each shot's tracker-file ``lines (n, k)`` and ``sigma (n, k)`` (mm, NaN if absent)."""

    names: tuple[str, ...]
    poses: NDArray[np.int64]
    pts: Array
    lines: NDArray[np.int64]
    sigma: Array

    def __len__(self) -> int:
        return len(self.poses)

    def subset(self, keep: NDArray[np.bool_]) -> NestShots:
        return NestShots(self.names, self.poses[keep], self.pts[keep], self.lines[keep], self.sigma[keep])


class ShotIndex:
    """A session's pose rows by target, to gather :class:`NestShots` of many nest sets from one
    table without pivoting it each time: ``target -> (poses (m,), xyz (m, 3), lines (m,),
    sigma (m,))``, in pose order.

    ``df``: pose rows ``target, pose, x, y, z`` (mm) and optional ``line`` and ``sigma``, one
    row per target and pose.
    """

    def __init__(self, df: pd.DataFrame) -> None:
        poses = df["pose"].to_numpy().astype(np.int64)
        xyz = df[["x", "y", "z"]].to_numpy(dtype=float)
        lines = df["line"].to_numpy(dtype=float) if "line" in df.columns else np.full(len(df), -1.0)
        sigma = df["sigma"].to_numpy(dtype=float) if "sigma" in df.columns else np.full(len(df), np.nan)
        targets = df["target"].to_numpy()
        self.by_target: dict[str, tuple[NDArray[np.int64], Array, Array, Array]] = {}
        for target in dict.fromkeys(targets):
            rows = np.flatnonzero(targets == target)
            rows = rows[np.argsort(poses[rows], kind="stable")]
            keep = np.all(np.isfinite(xyz[rows]), axis=1)
            rows = rows[keep]
            self.by_target[str(target)] = (poses[rows], xyz[rows], lines[rows], sigma[rows])


def nest_shots(df: pd.DataFrame | ShotIndex, names: Sequence[str]) -> NestShots:
    """:class:`NestShots` of ``names``: the poses that shot every one of them (none when one of
    them is never shot). ``df``: pose rows (``target, pose, x, y, z``, mm), or their
    :class:`ShotIndex` when many sets are gathered from one session.

    >>> df = pd.DataFrame({"target": ["a", "b", "a"], "pose": [2, 2, 1], "x": [1.0, 2, 3], "y": 0.0, "z": 0.0})
    >>> sh = nest_shots(df, ["a", "b"])
    >>> sh.poses.tolist(), sh.pts[:, :, 0].tolist()
    ([2], [[1.0, 2.0]])
    """
    index = df if isinstance(df, ShotIndex) else ShotIndex(df)
    names = tuple(names)
    k = len(names)
    if any(n not in index.by_target for n in names):
        return NestShots(
            names, np.zeros(0, dtype=np.int64), np.zeros((0, k, 3)), np.zeros((0, k), dtype=np.int64), np.zeros((0, k))
        )
    common = index.by_target[names[0]][0]
    for n in names[1:]:
        common = np.intersect1d(common, index.by_target[n][0], assume_unique=True)
    at = [np.searchsorted(index.by_target[n][0], common) for n in names]
    pts = np.stack([index.by_target[n][1][i] for n, i in zip(names, at, strict=True)], axis=1)
    lines = np.stack([index.by_target[n][2][i] for n, i in zip(names, at, strict=True)], axis=1).astype(np.int64)
    sigma = np.stack([index.by_target[n][3][i] for n, i in zip(names, at, strict=True)], axis=1)
    return NestShots(names, common.astype(np.int64), pts.reshape(len(common), k, 3), lines, sigma)


def rigid_sigma(pts: Array) -> tuple[float, int]:
    """Per-coordinate σ of shots of one rigid nest set, from rigid-body residuals.

    ``pts : (n_poses, k, 3)``; the shape is the mean in the first pose's best-fit frame.
    Returns (σ, degrees of freedom).

    Examples
    --------
    >>> pts = np.tile(np.eye(3) * 10.0, (4, 1, 1)) + np.arange(4)[:, None, None]
    >>> round(rigid_sigma(pts)[0], 9), rigid_sigma(pts)[1]
    (0.0, 9)
    """
    n, k, _ = pts.shape
    shape = pts[0]
    for _ in range(2):  # refine the mean shape once: the first pose's noise would bias it
        R, t, _ = align_many(shape, pts)
        shape = np.einsum("nji,nkj->nki", R, pts - t[:, None, :]).mean(axis=0)  # each pose in the shape's frame
    ss = float(np.sum(align_many(shape, pts)[2] ** 2))
    dof = 3 * k * n - 6 * n - 3 * k + 6
    return float(np.sqrt(ss / dof)), dof


def distance_scatter(df: pd.DataFrame | ShotIndex, nests: Sequence[str]) -> Array:
    """``(k, k)`` scatter (mm) of the distance between each two of ``nests`` over the poses that
    shot both, divided by √2: the per-coordinate σ of the shots when the two ride one body,
    millimetres when they do not. NaN for a pair shot together in fewer than 3 poses.

    ``df``: pose rows ``target, pose, x, y, z`` (mm), or their :class:`ShotIndex`.

    Examples
    --------
    >>> df = pd.DataFrame({"target": ["a", "b"] * 3, "pose": [1, 1, 2, 2, 3, 3],
    ...                    "x": [0.0, 1, 5, 6, 9, 10], "y": 0.0, "z": 0.0})
    >>> float(distance_scatter(df, ["a", "b"])[0, 1])
    0.0
    """
    index = df if isinstance(df, ShotIndex) else ShotIndex(df)
    shot = [index.by_target[n] for n in nests if n in index.by_target]
    poses = np.unique(np.concatenate([s[0] for s in shot])) if shot else np.zeros(0, dtype=np.int64)
    k = len(nests)
    pts = np.full((len(poses), k, 3), np.nan)
    for j, nest in enumerate(nests):
        if nest in index.by_target:
            at, xyz = index.by_target[nest][:2]
            pts[np.searchsorted(poses, at), j] = xyz
    d = np.linalg.norm(pts[:, :, None] - pts[:, None], axis=-1)  # (n, k, k), NaN where one is unshot
    counts = np.sum(np.isfinite(d), axis=0)
    with warnings.catch_warnings():  # the pairs shot together in one pose or none: NaN, dropped below
        warnings.simplefilter("ignore", RuntimeWarning)
        scatter = np.nanstd(d, axis=0, ddof=1) / np.sqrt(2.0) if len(d) > 1 else np.full((k, k), np.nan)
    return np.where(counts >= 3, scatter, np.nan)


def _frame_sigmas(scatter: Array, index: Mapping[str, int], layout: Mapping[str, Sequence[str]]) -> dict[str, float]:
    """link -> the RMS distance scatter of its first three nests (links with fewer nests, or
    whose nests are not shot together, left out)."""
    out = {}
    for link, nests in layout.items():
        if len(nests) >= 3:
            idx = [index[n] for n in list(nests)[:3]]
            values = np.array([scatter[i, j] for i, j in itertools.combinations(idx, 2)])
            if np.all(np.isfinite(values)):
                out[link] = float(np.sqrt(np.mean(values**2)))
    return out


def check_nest_layout(
    df: pd.DataFrame, layout: Mapping[str, Sequence[str]], session: str, mech: str, index: ShotIndex | None = None
) -> None:
    """Raise :class:`NestLayoutError` when two nests look listed under each other's links.

    ``df``: the session's pose rows (``target, pose, x, y, z``, mm); ``layout``: link -> its
    nests, as campaign.yaml lists them for mechanism ``mech``; ``index``: ``df``'s
    :class:`ShotIndex` when the caller has it. Says nothing when every link's
    nests move as one body, or when no single swap makes them (a loose nest, a gross error:
    the fits' own checks name those).
    """
    floor = tracker_floor(df["sigma"] if "sigma" in df.columns else None)
    nests = [n for ns in layout.values() for n in ns]
    scatter = distance_scatter(df if index is None else index, nests)
    index_of = {n: j for j, n in enumerate(nests)}
    listed = _frame_sigmas(scatter, index_of, layout)
    if not listed or max(listed.values()) <= NOT_RIGID * floor:
        return
    best: tuple[float, str, str, str, str] | None = None
    pairs = [(link, nest) for link, ns in layout.items() for nest in ns]
    for (la, na), (lb, nb) in itertools.combinations(pairs, 2):
        if la == lb:
            continue
        swapped = {link: [nb if n == na else na if n == nb else n for n in ns] for link, ns in layout.items()}
        sigmas = _frame_sigmas(scatter, index_of, swapped)
        if len(sigmas) == len(listed):
            worst = max(sigmas.values())
            if best is None or worst < best[0]:
                best = (worst, la, na, lb, nb)
    if best is None or best[0] > RIGID * floor:
        return
    worst, la, na, lb, nb = best
    bad = ", ".join(
        f"{link} ({', '.join(list(layout[link])[:3])}: {s:.3f} mm)"
        for link, s in sorted(listed.items())
        if s > NOT_RIGID * floor
    )
    raise NestLayoutError(
        f"{session}.tracker.csv: nests {na} and {nb} look swapped between links {la} and {lb} in campaign.yaml "
        f"(nests.{mech}): as listed, the distances between the nests of {bad} change from pose to pose; with "
        f"{na} under {lb} and {nb} under {la}, every link's nests keep their distances (scatter at most "
        f"{worst:.4f} mm, the tracker's noise {floor:.4f} mm). Check nests.{mech} in campaign.yaml, or the target "
        "names of these nests in the tracker files"
    )
