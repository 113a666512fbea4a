"""Tracker stations: each session registered to the frame of ``world/nests`` by its reference shots.

A campaign over several days moves the tracker between sessions. Every session but
``world/nests`` shoots the world nests PW1, PW2, PW3 at its start and at its end (reference
shots, rows with an empty pose). This module

- checks that the tracker did not move *during* the session: the start and end reference
  shots of each nest must agree within their noise; a bumped or drifting tracker is an error
  naming the session, the nests and the size of the move;
- registers the session to Φ_L0, the tracker frame of ``world/nests`` (in which the world
  frame Φ_W is built): a rigid transform from the reference shots onto the world nests' means,
  with its covariance from the shots' noise;
- keeps the identity when the reference shots agree with the world nests where they are (the
  tracker did not move since ``world/nests``): registering then would only add the reference
  shots' noise.

A session without reference shots is taken in Φ_L0 as it is: the tracker is assumed not to
have moved, and the station record says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import pose_rows, reference_rows
from calib.fit import fit_rigid
from calib.fit.errors import FitError
from calib.fit.rigid import perturb_points
from calib.fit.robust import MIN_SCALE
from calib.identify.world_shots import nest_means
from calib.list_columns import list_to_array
from calib.rotations import apply

Array = NDArray[np.float64]

#: floor of the reference shots' noise per coordinate (mm): the one of every fit of shots
MIN_SIGMA = MIN_SCALE
#: a start–end difference below this (mm) is never a move, whatever the noise estimate says
#: (four shots per nest estimate the noise poorly; a 0.15 mm bump is far above it)
MOVE_FLOOR = 0.05
#: χ² (3 dof per nest) of the start–end differences above which the tracker moved; with the
#: floor above, a clean session never trips it and a 0.1 mm bump always does
MOVE_CHI2_PER_NEST = 30.0
#: the reference shots must match the world nests' layout to this (mm RMS) after registration:
#: more means a nest was moved, or the reference shots name the wrong nests
MAX_LAYOUT_RMS = 0.05
#: the tracker is taken to be at the same station as for world/nests when every nest's
#: reference shots are within this many σ (and SAME_LIMIT mm) of the nest's mean there
SAME_STATION_SIGMAS = 5.0
SAME_LIMIT = 0.02


class StationError(ValueError):
    """Reference shots that show a tracker moved during a session, or do not fit the nests."""


@dataclass(frozen=True)
class Station:
    """How one session's tracker frame Φ_Ls relates to Φ_L0 (world/nests).

    Attributes
    ----------
    session : the session key.
    status : ``"defines"`` (world/nests), ``"same"`` (reference shots agree with Φ_L0: the
        identity is kept), ``"registered"`` (a new station: moved by ``T_L0_Ls``) or
        ``"assumed"`` (no reference shots: the tracker is assumed not to have moved).
    T_L0_Ls : (4, 4) ``p_L0 = T_L0_Ls @ p_Ls``.
    cov : (6, 6) over a small left perturbation (δt mm, δω rad) of ``T_L0_Ls`` in Φ_L0; zeros
        unless ``registered``.
    sigma : per-coordinate σ of the reference shots (mm), NaN without them.
    offset : largest distance (mm) between a nest's reference shots and its world/nests
        mean before registration (how far the tracker moved, seen at the nests).
    drift : nest name -> distance (mm) between its start and end reference means.
    layout_rms : RMS (mm) of the reference shots about the registered nests.
    n_reference : number of reference shots.
    rejected : reference shots left out as gross errors: ``(line, target, distance mm)``.
    """

    session: str
    status: str
    T_L0_Ls: Array
    cov: Array
    sigma: float
    offset: float
    drift: dict[str, float]
    layout_rms: float
    n_reference: int
    rejected: tuple[tuple[int, str, float], ...] = ()

    @property
    def registered(self) -> bool:
        return self.status == "registered"

    def to_table(self) -> pd.DataFrame:
        """The ``station`` artifact (:mod:`calib.schemas`): one row, ``T_L0_Ls`` (16 values,
        row-major) and ``cov`` (36, row-major) as lists."""
        row: dict[str, object] = {
            "session": self.session,
            "status": self.status,
            "sigma": self.sigma,
            "offset": self.offset,
            "layout_rms": self.layout_rms,
            "n_reference": self.n_reference,
            "drift": ", ".join(f"{k} {v:.4f}" for k, v in self.drift.items()),
            "rejected": "; ".join(f"{line} {t} {d:.4f}" for line, t, d in self.rejected),
            "T_L0_Ls": np.ravel(self.T_L0_Ls).astype(float),
            "cov": np.ravel(self.cov).astype(float),
        }
        return pd.DataFrame([row])

    @classmethod
    def from_table(cls, df: pd.DataFrame) -> Station:
        """Inverse of :meth:`to_table`."""
        r = df.iloc[0]
        T = list_to_array(df["T_L0_Ls"].iloc[:1], 16).reshape(4, 4)
        cov = list_to_array(df["cov"].iloc[:1], 36).reshape(6, 6)
        drift = {}
        for item in str(r["drift"]).split(", "):
            if item:
                name, value = item.rsplit(" ", 1)
                drift[name] = float(value)
        rejected = []
        for item in str(r.get("rejected", "") or "").split("; "):
            if item:
                line, target, d = item.split(" ")
                rejected.append((int(line), target, float(d)))
        return cls(
            str(r["session"]),
            str(r["status"]),
            T,
            cov,
            float(r["sigma"]),
            float(r["offset"]),
            drift,
            float(r["layout_rms"]),
            int(r["n_reference"]),
            tuple(rejected),
        )


def identity_station(session: str, status: str, n_reference: int = 0) -> Station:
    """The station of a session measured in the reference frame itself (``status``: "defines"
    for world/nests, "assumed" for a session without reference shots): the identity, no
    uncertainty of its own."""
    nan = float("nan")
    return Station(session, status, np.eye(4), np.zeros((6, 6)), nan, nan, {}, nan, n_reference)


def _phases(table: pd.DataFrame, refs: pd.DataFrame) -> NDArray[np.object_]:
    """``start``, ``end`` or ``middle`` for each reference shot, by its line in the file."""
    lines = pose_rows(table)["line"].to_numpy()
    first, last = (lines.min(), lines.max()) if len(lines) else (np.inf, -np.inf)
    line = refs["line"].to_numpy()
    return np.where(line < first, "start", np.where(line > last, "end", "middle")).astype(object)


def _pooled_sigma(points: Array, groups: Sequence[object]) -> float:
    """Per-coordinate σ from the scatter of repeated shots within each group (floored)."""
    keys = list(dict.fromkeys(groups))
    ss, dof = 0.0, 0
    g = np.asarray(groups, dtype=object)
    for key in keys:
        p = points[g == key]
        if len(p) > 1:
            ss += float(np.sum((p - p.mean(axis=0)) ** 2))
            dof += 3 * (len(p) - 1)
    return max(MIN_SIGMA, float(np.sqrt(ss / dof))) if dof else MIN_SIGMA


def _check_drift(
    session: str, refs: pd.DataFrame, phase: NDArray[np.object_], sigma: float
) -> tuple[dict[str, float], list[str]]:
    """Start against end per nest; raise when the tracker moved in between.

    Returns the distances, and the nest (if any) that alone disagrees while every other nest
    agrees: that is no tracker move (a rigid move shifts every nest) but bad shots of that nest,
    which the caller leaves out.
    """
    drift, chi2 = {}, {}
    xyz = refs[["x", "y", "z"]].to_numpy(dtype=float)
    target = refs["target"].to_numpy()
    for name in dict.fromkeys(target):
        start = xyz[(target == name) & (phase == "start")]
        end = xyz[(target == name) & (phase == "end")]
        if len(start) and len(end):
            d = float(np.linalg.norm(end.mean(axis=0) - start.mean(axis=0)))
            drift[str(name)] = d
            chi2[str(name)] = d**2 / (sigma**2 * (1 / len(start) + 1 / len(end)))
    moved = [n for n in drift if drift[n] > MOVE_FLOOR and chi2[n] > MOVE_CHI2_PER_NEST]
    if len(moved) == 1 and len(drift) >= 3:
        return drift, moved
    if moved:
        sizes = ", ".join(f"{n} {drift[n]:.3f} mm" for n in drift)
        raise StationError(
            f"{session}.tracker.csv: the tracker moved during the session: the reference shots at its end differ "
            f"from those at its start by {sizes} (noise {sigma:.4f} mm per coordinate). A bumped or drifting "
            "tracker makes the whole session untrustworthy: measure it again with the tracker undisturbed "
            "(or split it where the tracker moved, with reference shots at both ends of each part)"
        )
    return drift, []


#: two reference shots of one nest in one phase further apart than this (mm, and REFERENCE_SIGMAS
#: σ per coordinate of a shot) hold a gross error (a beam break): the one further from the nest's
#: other shots is left out. The difference of two clean shots has √2 σ per coordinate, σ across
#: the tracker's line of sight above the mean σ: at 0.08 mm and 10 σ a clean campaign's ~66
#: pairs lose a shot far less than once in a hundred campaigns (calib.fit.robust.FAMILY_ALPHA),
#: and a beam break (0.5 mm and more) is still caught
REFERENCE_SPREAD = 0.08
REFERENCE_SIGMAS = 10.0


def _reference_outliers(
    refs: pd.DataFrame, phase: NDArray[np.object_], means: dict[str, Array], sigma_floor: float
) -> NDArray[np.bool_]:
    """Which reference shots are gross errors (True), judged within each nest's own shots."""
    xyz = refs[["x", "y", "z"]].to_numpy(dtype=float)
    target = refs["target"].to_numpy()
    bad = np.zeros(len(refs), dtype=bool)
    limit = max(REFERENCE_SPREAD, REFERENCE_SIGMAS * sigma_floor)
    for name in dict.fromkeys(target):
        for ph in ("start", "end", "middle"):
            idx = np.flatnonzero((target == name) & (phase == ph))
            if len(idx) < 2:
                continue
            centre = np.median(xyz[idx], axis=0)
            others = np.flatnonzero((target == name) & (phase != ph))
            if len(idx) == 2:
                if np.linalg.norm(xyz[idx[0]] - xyz[idx[1]]) <= limit:
                    continue
                # the pair disagrees: the shot further from the nest's other shots (or, without
                # them, from where world/nests has the nest) is the bad one
                ref = np.median(xyz[others], axis=0) if len(others) else means.get(str(name), centre)
                d = np.linalg.norm(xyz[idx] - ref, axis=1)
                bad[idx[int(np.argmax(d))]] = True
            else:
                bad[idx[np.linalg.norm(xyz[idx] - centre, axis=1) > limit]] = True
    return bad


def _check_scale(session: str, refs: pd.DataFrame, means: dict[str, Array]) -> None:
    """The nests must be as far apart from this station as from world/nests' (units)."""
    names = [n for n in dict.fromkeys(refs["target"]) if n in means]
    if len(names) < 2:
        return
    seen = {n: refs.loc[refs["target"] == n, ["x", "y", "z"]].to_numpy(dtype=float).mean(axis=0) for n in names}
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]
    here = sum(float(np.linalg.norm(seen[a] - seen[b])) for a, b in pairs)
    there = sum(float(np.linalg.norm(means[a] - means[b])) for a, b in pairs)
    ratio = here / there if there > 0 else 1.0
    if abs(ratio - 1.0) > 0.01:
        from calib.identify.plausibility import unit_hint

        raise StationError(
            f"{session}.tracker.csv: the world nests are {ratio:.4g} times as far apart in this session's reference "
            f"shots as in world/nests{unit_hint(ratio)}: the two files were not exported in the same unit (check the "
            "tracker software's export unit against units.length in campaign.yaml), or the reference shots are not "
            "of the world nests"
        )


def register_session(
    table: pd.DataFrame, nests: pd.DataFrame, world_targets: Sequence[str], session: str | None = None
) -> Station:
    """The station of one session from its reference shots (see the module docstring).

    Parameters
    ----------
    table : the session's table (``calib.campaign.read_session``), Φ_Ls.
    nests : the ``world/nests`` table, Φ_L0.
    world_targets : ``targets.world`` of campaign.yaml (PW1, PW2, PW3 in that order).
    session : the session's key, for messages (default: the table's ``session`` column).

    Raises
    ------
    StationError
        The tracker moved during the session (start and end disagree), or the reference
        shots do not fit the world nests' layout.
    """
    if session is None:
        session = str(table["session"].iloc[0]) if "session" in table.columns and len(table) else "?"
    refs = reference_rows(table)
    if refs.empty:
        return identity_station(session, "assumed")
    means = nest_means(nests, world_targets)
    missing = sorted(set(refs["target"]) - set(means))
    if missing:
        raise StationError(f"{session}.tracker.csv: reference shots of {missing}, which world/nests never shot")
    phase = _phases(table, refs)
    floor = MIN_SIGMA
    if "sigma" in refs.columns and refs["sigma"].notna().any():
        floor = max(floor, float(np.nanmedian(refs["sigma"].to_numpy(dtype=float))))
    gross = _reference_outliers(refs, phase, means, floor)
    rejected = tuple(
        (
            int(line),
            str(t),
            float(
                np.linalg.norm(
                    p
                    - np.median(
                        refs.loc[(refs["target"] == t).to_numpy() & ~gross, ["x", "y", "z"]].to_numpy(dtype=float),
                        axis=0,
                    )
                )
            ),
        )
        for line, t, p in zip(
            refs["line"][gross], refs["target"][gross], refs.loc[gross, ["x", "y", "z"]].to_numpy(dtype=float)
        )
    )
    refs, phase = refs[~gross].reset_index(drop=True), phase[~gross]
    xyz = refs[["x", "y", "z"]].to_numpy(dtype=float)
    _check_scale(session, refs, means)
    # the scatter of a few repeated shots, or the tracker's own σ when it says more
    sigma = _pooled_sigma(xyz, [f"{t} {p}" for t, p in zip(refs["target"], phase)])
    if "sigma" in refs.columns and refs["sigma"].notna().any():
        sigma = max(sigma, float(np.nanmedian(refs["sigma"].to_numpy(dtype=float))))
    drift, suspect = _check_drift(session, refs, phase, sigma)
    if suspect:  # one nest's start and end disagree while the others agree: its shots, not the tracker
        odd = refs["target"].isin(suspect).to_numpy()
        rejected += tuple((int(line), str(t), drift[str(t)]) for line, t in zip(refs["line"][odd], refs["target"][odd]))
        refs, phase = refs[~odd].reset_index(drop=True), phase[~odd]
        xyz = refs[["x", "y", "z"]].to_numpy(dtype=float)
    target = refs["target"].to_numpy()
    dst = np.stack([means[str(t)] for t in target])
    offset = max(float(np.linalg.norm(xyz[target == n].mean(axis=0) - means[str(n)])) for n in dict.fromkeys(target))
    n_nests = len(set(target))
    same_limit = max(SAME_LIMIT, SAME_STATION_SIGMAS * sigma * np.sqrt(3.0))
    if offset <= same_limit:
        return Station(session, "same", np.eye(4), np.zeros((6, 6)), sigma, offset, drift, offset, len(refs), rejected)
    if n_nests < 3:
        raise StationError(
            f"{session}.tracker.csv: the tracker is not where it was for world/nests (the reference "
            f"shots are {offset:.3f} mm off), and reference shots of {n_nests} nest(s) cannot register "
            "it: shoot all three world nests"
        )
    try:
        fit = fit_rigid(xyz, dst)
    except FitError as exc:
        raise StationError(f"{session}.tracker.csv: reference shots cannot register the session: {exc}") from None
    if fit.rms > MAX_LAYOUT_RMS:
        worst = np.linalg.norm(fit.residuals, axis=1)
        k = int(np.argmax(worst))
        raise StationError(
            f"{session}.tracker.csv: the reference shots do not match the world nests' layout (RMS {fit.rms:.3f} mm "
            f"after registration; worst line {int(refs['line'].iloc[k])}, {target[k]}, {worst[k]:.3f} mm): "
            "a nest moved since world/nests, or a reference shot names the wrong nest"
        )
    # the fit's covariance is scaled by its own residuals (3 dof of redundancy only): use the
    # noise of the repeated reference shots instead
    s0_sq = float(np.sum(fit.residuals**2)) / max(3 * len(xyz) - 6, 1)
    cov = fit.cov * (sigma**2 / s0_sq) if s0_sq > 0 else fit.cov
    return Station(session, "registered", fit.T, cov, sigma, offset, drift, fit.rms, len(refs), rejected)


def perturb(
    station: Station, points: Array, delta: Array, directions: Array | None = None
) -> tuple[Array, Array | None]:
    """Registered points ``(..., 3)`` (and directions) moved by a small error ``delta : (6,)`` of the
    registration (δt, δω, the parametrisation of :attr:`Station.cov`).

    ``p' = p + δt + δω × (p − t)`` with t the registration's translation (the image of the
    session frame's origin, which the covariance refers to); directions turn by δω only
    (:func:`calib.fit.rigid.perturb_points`).
    """
    return perturb_points(station.T_L0_Ls[:3, 3], points, delta, directions)


def registered(table: pd.DataFrame, station: Station) -> pd.DataFrame:
    """The session's table with every shot carried to Φ_L0."""
    if not station.registered:
        return table
    xyz = apply(station.T_L0_Ls, table[["x", "y", "z"]].to_numpy(dtype=float))
    return table.assign(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])
