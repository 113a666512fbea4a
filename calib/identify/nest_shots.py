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

from calib.fit import fit_rigid
from calib.fit.robust import tracker_floor
from calib.rotations import apply, invert

__all__ = ["NestLayoutError", "NestShots", "check_nest_layout", "distance_scatter", "nest_shots", "rigid_sigma"]

Array = NDArray[np.float64]

#: a link's nests are "not one body" when their distances scatter by this many times the
#: tracker's noise: a swapped nest is millimetres off (tens of σ), a loose one or a beam break
#: raises σ by far less over a session's 50 or so poses
NOT_RIGID = 20.0
#: and a swap explains it when, with the two nests exchanged, every link is within this many
#: times the noise (the scatter of a rigid set's distances is the shots' noise)
RIGID = 3.0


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


def nest_shots(df: pd.DataFrame, names: Sequence[str]) -> NestShots:
    """:class:`NestShots` of ``names`` (none when one of them is never shot)."""
    names = tuple(names)
    sub = df[df["target"].isin(list(names))]
    k = len(names)
    if set(names) - set(sub["target"]):
        return NestShots(
            names, np.zeros(0, dtype=np.int64), np.zeros((0, k, 3)), np.zeros((0, k), dtype=np.int64), np.zeros((0, k))
        )
    sub = sub.assign(
        line=sub["line"] if "line" in sub.columns else -1, sigma=sub["sigma"] if "sigma" in sub.columns else np.nan
    )
    wide = sub.pivot(index="pose", columns="target", values=["x", "y", "z", "line", "sigma"])
    wide = wide.dropna(subset=[(c, n) for c in "xyz" for n in names])
    poses = wide.index.to_numpy().astype(np.int64)
    pts = np.stack([wide[[("x", n), ("y", n), ("z", n)]].to_numpy(dtype=float) for n in names], axis=1)
    lines = np.stack([wide[("line", n)].to_numpy(dtype=float) for n in names], axis=1).astype(np.int64)
    sigma = np.stack([wide[("sigma", n)].to_numpy(dtype=float) for n in names], axis=1)
    return NestShots(names, poses, pts, lines, sigma)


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
        aligned = [apply(invert(fit_rigid(shape, p).T), p) for p in pts]
        shape = np.mean(aligned, axis=0)
    ss = sum(float(np.sum(fit_rigid(shape, p).residuals ** 2)) for p in pts)
    dof = 3 * k * n - 6 * n - 3 * k + 6
    return float(np.sqrt(ss / dof)), dof


def distance_scatter(df: pd.DataFrame, nests: Sequence[str]) -> Array:
    """``(k, k)`` scatter (mm) of the distance between each two of ``nests`` over the poses that
    shot both, divided by √2: the per-coordinate σ of the shots when the two ride one body,
    millimetres when they do not. NaN for a pair shot together in fewer than 3 poses.

    ``df``: pose rows ``target, pose, x, y, z`` (mm).

    Examples
    --------
    >>> df = pd.DataFrame({"target": ["a", "b"] * 3, "pose": [1, 1, 2, 2, 3, 3],
    ...                    "x": [0.0, 1, 5, 6, 9, 10], "y": 0.0, "z": 0.0})
    >>> float(distance_scatter(df, ["a", "b"])[0, 1])
    0.0
    """
    wide = df[df["target"].isin(list(nests))].pivot_table(index="pose", columns="target", values=["x", "y", "z"])
    k = len(nests)
    pts = np.full((len(wide), k, 3), np.nan)
    for j, nest in enumerate(nests):
        if ("x", nest) in wide.columns:
            pts[:, j] = wide[[("x", nest), ("y", nest), ("z", nest)]].to_numpy(dtype=float)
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


def check_nest_layout(df: pd.DataFrame, layout: Mapping[str, Sequence[str]], session: str, mech: str) -> None:
    """Raise :class:`NestLayoutError` when two nests look listed under each other's links.

    ``df``: the session's pose rows (``target, pose, x, y, z``, mm); ``layout``: link -> its
    nests, as campaign.yaml lists them for mechanism ``mech``. Says nothing when every link's
    nests move as one body, or when no single swap makes them (a loose nest, a gross error:
    the fits' own checks name those).
    """
    floor = tracker_floor(df["sigma"] if "sigma" in df.columns else None)
    nests = [n for ns in layout.values() for n in ns]
    index = {n: j for j, n in enumerate(nests)}
    scatter = distance_scatter(df, nests)
    listed = _frame_sigmas(scatter, index, layout)
    if not listed or max(listed.values()) <= NOT_RIGID * floor:
        return
    best: tuple[float, str, str, str, str] | None = None
    pairs = [(link, nest) for link, ns in layout.items() for nest in ns]
    for (la, na), (lb, nb) in itertools.combinations(pairs, 2):
        if la == lb:
            continue
        swapped = {link: [nb if n == na else na if n == nb else n for n in ns] for link, ns in layout.items()}
        sigmas = _frame_sigmas(scatter, index, swapped)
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
