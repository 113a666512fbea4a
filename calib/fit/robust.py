"""Robust estimation: the outlier rule every fit of tracker shots shares, and its thresholds.

A laser tracker's shot is either good to its noise (a few µm) or grossly wrong (a beam
break: 0.5–5 mm off). Every fit of shots — the end-effector fit, the world frame's nest
means, plate and guide, the circles of the sweep and link sessions, the link frames' rigid
shapes — leaves the gross ones out by one rule, owned here:

- a shot is an outlier when its squared residual, in units of the fit's residual scale,
  exceeds the χ² quantile at :data:`OUTLIER_P` for the residual's degrees of freedom
  (:func:`chi2_threshold`; 3 dof: :data:`OUTLIER_CHI2`). The per-shot rate is set for a
  family-wise rate: about :data:`FAMILY_ALPHA` (1 %) of clean campaigns lose any shot at all,
  over :data:`CAMPAIGN_SHOTS` shots; a gross error (a beam break, 0.1 mm and more) is tens of
  σ away and is caught all the same;
- the scale is the fit's own, estimated robustly (1.4826 · median |r|, per residual
  component), never below the tracker's noise (the shots' ``sigma`` column when there is one,
  :data:`MIN_SCALE` at the least): model residuals are not all tracker noise (a link-frame
  view carries the frame's noise, a plate its flatness), and a clean fit must not lose shots
  to a scale that happens to come out small;
- :func:`reject` fits, leaves out the worst shot beyond the threshold, fits again, and so
  on; once nothing is beyond it, the scale is re-estimated from the kept shots' RMS (more
  precise than the median) and the decision repeated until it is stable. What it needs of
  the fit (its items, its fit on some of them, their residuals …) is a
  :class:`RobustProblem`; :class:`Problem` builds one from functions;
- more than :data:`MAX_OUTLIER_SHARE` of a fit's shots left out (at least one is always
  allowed: :func:`max_rejections`), or fewer left than the fit needs, is not the odd beam
  break but a bad session: the caller stops naming the worst lines.

Rejected shots are listed in a table with :data:`OUTLIER_COLUMNS` (:func:`outlier_table`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.fit.quantiles import chi2_isf, chi2_sf

__all__ = [
    "CHI2_QUANTILES",
    "LMEDS_SUBSETS",
    "MAD_TO_SIGMA",
    "MAX_OUTLIER_SHARE",
    "MIN_SCALE",
    "OUTLIER_CHI2",
    "OUTLIER_COLUMNS",
    "OUTLIER_P",
    "OUTLIER_UNITS",
    "Problem",
    "Rejection",
    "RobustProblem",
    "chi2_threshold",
    "least_median",
    "log_outliers",
    "max_rejections",
    "outlier_table",
    "reject",
    "robust_means",
    "tracker_floor",
    "worst_lines",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: the family-wise false-alarm rate of the outlier rule: the share of clean campaigns (tracker
#: noise only) that lose any shot at all, over a campaign of CAMPAIGN_SHOTS shots judged
FAMILY_ALPHA = 0.01
#: shots a campaign's fits judge (the reference design: ~3 500; a fit judging a shot twice, or
#: a larger campaign, uses some of the margin)
CAMPAIGN_SHOTS = 5000
#: a shot whose residual is this improbable under the fit's noise is an outlier: the per-shot
#: rate that gives FAMILY_ALPHA over CAMPAIGN_SHOTS shots (Šidák), 2.0e-6
OUTLIER_P = 1.0 - (1.0 - FAMILY_ALPHA) ** (1.0 / CAMPAIGN_SHOTS)
#: χ² quantiles at OUTLIER_P, ``scipy.stats.chi2.isf(OUTLIER_P, dof)`` for 1 … 3 dof (written
#: out, as the threshold has always been; a test checks them)
CHI2_QUANTILES: Mapping[int, float] = {1: 22.585398, 2: 26.234687, 3: 29.223299}
#: a 3-dof residual (a shot's full 3D residual) is an outlier when |r|² / σ² exceeds this
OUTLIER_CHI2 = CHI2_QUANTILES[3]
#: more rejected shots than this share of a fit's means a bad session, not the odd beam break
MAX_OUTLIER_SHARE = 0.10
#: floor of the robust residual scale (mm): below the tracker's noise, about 5 µm per coordinate
MIN_SCALE = 0.003
#: the median absolute residual of a normal distribution is 1/1.4826 of its σ
MAD_TO_SIGMA = 1.4826

#: the rejected-shots table of a stage (``world.outliers.parquet``, ``axes/<key>.outliers.parquet``)
OUTLIER_COLUMNS = ("session", "line", "pose", "target", "fit", "residual", "threshold", "sigmas", "p")
#: their units: residual and threshold in mm
OUTLIER_UNITS: Mapping[str, str] = {
    "session": "",
    "line": "",
    "pose": "",
    "target": "",
    "fit": "",
    "residual": "mm",
    "threshold": "mm",
    "sigmas": "",
    "p": "",
}
#: a left-out shot this far off (mm) is a gross error (a beam break, a wrong target), not noise
GROSS_ERROR = 0.1


def chi2_threshold(dof: int) -> float:
    """The χ² quantile at :data:`OUTLIER_P` for ``dof`` degrees of freedom."""
    if dof in CHI2_QUANTILES:
        return CHI2_QUANTILES[dof]
    return float(chi2_isf(OUTLIER_P, dof))


def _chi2_median(dof: int) -> float:
    """Median of χ² with ``dof`` degrees of freedom (Wilson–Hilferty; exact to 1e-3 from 1 dof)."""
    return {1: 0.454936, 2: 1.386294, 3: 2.365974}.get(dof, dof * (1.0 - 2.0 / (9.0 * dof)) ** 3)


def max_rejections(n: int) -> int:
    """The most shots a fit of ``n`` may leave out: :data:`MAX_OUTLIER_SHARE` of them, at least one."""
    return max(1, int(MAX_OUTLIER_SHARE * n))


def tracker_floor(sigma: Iterable[float] | None = None) -> float:
    """The noise floor of a fit's residual scale (mm): the median of the shots' own ``sigma``
    (the tracker's per-coordinate σ, NaN when the export has none), at least :data:`MIN_SCALE`."""
    if sigma is None:
        return MIN_SCALE
    s = np.asarray(list(sigma) if not isinstance(sigma, np.ndarray) else sigma, dtype=float)
    s = s[np.isfinite(s)]
    return max(MIN_SCALE, float(np.median(s))) if len(s) else MIN_SCALE


@dataclass(frozen=True)
class Rejection:
    """What :func:`reject` decided.

    Attributes
    ----------
    model : the fit on the kept items.
    keep : (n,) the items kept.
    d2 : (n,) squared residual of each item at ``model`` in units of ``scale`` (χ², ``dof``).
    norm : (n,) residual norm of each item (mm).
    threshold : (n,) the residual norm (mm) at which an item with this residual's direction
        would be left out.
    scale : (d,) the residual scale per component (mm; one value when isotropic).
    chi2 : the χ² threshold; dof : its degrees of freedom.
    complete : False when the rejection stopped early: more than :func:`max_rejections` of
        ``n_shots``, or fewer than ``min_keep`` items left.
    """

    model: Any
    keep: NDArray[np.bool_]
    d2: Array
    norm: Array
    threshold: Array
    scale: Array
    chi2: float
    dof: int
    complete: bool

    @property
    def rejected(self) -> NDArray[np.intp]:
        """Indices of the rejected items, worst first."""
        idx = np.flatnonzero(~self.keep)
        return idx[np.argsort(-self.d2[idx], kind="stable")]

    @property
    def n_rejected(self) -> int:
        return int((~self.keep).sum())

    def judged(self, i: int) -> dict[str, float]:
        """How far off item ``i`` is: ``sigmas`` (its residual in units of its fit's noise, √χ²)
        and ``p``, the chance of a residual at least that large for a clean shot (per shot)."""
        return {"sigmas": float(np.sqrt(self.d2[i])), "p": float(chi2_sf(self.d2[i], self.dof))}

    @property
    def sigma(self) -> float:
        """One number for messages: the RMS of the component scales (mm)."""
        return float(np.sqrt(np.mean(self.scale**2)))


def _scales(r: Array, floor: float, n_params: float, isotropic: bool, dof: int, robust: bool) -> Array:
    """Residual scale from the kept items' residuals ``r : (m, d)`` (see :func:`reject`)."""
    m, d = r.shape
    if isotropic:
        redundancy = max(m * dof - n_params, 1.0) / max(m * dof, 1)
        ss = np.sum(r**2, axis=1)
        if robust:
            s2 = float(np.median(ss)) / _chi2_median(dof) / redundancy if m else 0.0
        else:
            s2 = float(np.sum(ss)) / max(m * dof - n_params, 1.0)
        return np.array([max(floor, np.sqrt(s2))])
    per = n_params / d  # the fit's parameters, shared out over the components
    if robust:
        s = MAD_TO_SIGMA * np.median(np.abs(r), axis=0) * np.sqrt(m / max(m - per, 1.0)) if m else np.zeros(d)
    else:
        s = np.sqrt(np.sum(r**2, axis=0) / max(m - per, 1.0))
    return np.maximum(floor, s)


class RobustProblem(Protocol):
    """What :func:`reject` needs of a fit of ``n`` items (shots, poses …) with ``d`` residual
    components each.

    Attributes
    ----------
    n : number of items.
    dof : degrees of freedom of one item's residual (the χ² test's).
    n_params : parameters the fit estimates from the kept items (for the residuals' degrees
        of freedom).
    norms : ``norms(model) -> (n,)`` each item's residual in mm, when ``residuals`` are
        whitened (divided by each item's own model σ, so that ``floor`` is 1): the reported
        ``norm`` and ``threshold`` are then in mm all the same. None: the residuals' own norms.
    leverage : ``leverage(model, keep) -> (n,)`` each item's leverage in the fit on ``keep``
        (the hat matrix's diagonal for kept items, ``xᵀ (JᵀJ)⁻¹ x`` for the others), for fits of
        few items (a plate of twelve spots): a kept item's residual is then divided by
        √(1 − h) and a left-out one's by √(1 + h), so that an item is judged by the same
        statistic whether it is in the fit or not. None: every item judged by its residual.
    """

    @property
    def n(self) -> int: ...

    @property
    def dof(self) -> int: ...

    @property
    def n_params(self) -> float: ...

    @property
    def norms(self) -> Callable[[Any], Array] | None: ...

    @property
    def leverage(self) -> Callable[[Any, Mask], Array] | None: ...

    def fit(self, keep: Mask, /) -> Any:
        """The model fitted to the items where ``keep : (n,)`` is True; it may raise (e.g.
        :class:`calib.fit.FitError`), which propagates."""
        ...

    def residuals(self, model: Any, /) -> Array:
        """``(n, d)`` residuals of every item at ``model``, kept or not (mm), in the fit's
        natural components (a circle's radial and axial distances …)."""
        ...


@dataclass(frozen=True)
class Problem:
    """A :class:`RobustProblem` from functions: ``fit(keep) -> model``, ``residuals(model) ->
    (n, d)``, and the optional ``norms`` and ``leverage`` (None by default; see there)."""

    n: int
    dof: int
    n_params: float
    fit: Callable[[Mask], Any]
    residuals: Callable[[Any], Array]
    norms: Callable[[Any], Array] | None = None
    leverage: Callable[[Any, Mask], Array] | None = None


def reject(
    problem: RobustProblem,
    *,
    floor: float,
    min_keep: int,
    n_shots: int | None = None,
    limit: int | None = None,
    isotropic: bool = False,
    start: Any = None,
) -> Rejection:
    """Iterative outlier rejection with a χ² rule (see the module docstring).

    Parameters
    ----------
    problem : the fit, its ``n`` items and their residuals (:class:`RobustProblem`).
    floor : the smallest residual scale (mm): the tracker's noise (:func:`tracker_floor`).
    min_keep : the fewest items the fit needs.
    n_shots : shots at stake (for :func:`max_rejections`), ``problem.n`` by default.
    limit : the most items that may be rejected before the rejection stops early,
        ``max_rejections(n_shots)`` by default.
    isotropic : one scale for all components (``d2 = Σ r² / σ²``), for residuals whose
        components share the degrees of freedom (a rigid fit's); otherwise one scale per
        component (``d2 = Σ_j (r_j / σ_j)²``), for fits whose components have different
        noise (a link-frame view's axial residual is several times its radial one).
    start : a robust first model to judge the items by (medians, a least-median fit: when a
        least-squares fit with a gross error in would be pulled so far that the error no longer
        stands out, or would not converge); the items beyond its threshold are left out of the
        first fit proper, and judged again by it. ``problem.fit(all)`` by default.

    Returns
    -------
    Rejection
    """
    fit, residuals, n, dof, n_params = problem.fit, problem.residuals, problem.n, problem.dof, problem.n_params
    norms, leverage = problem.norms, problem.leverage
    chi2 = chi2_threshold(dof)
    if limit is None:
        limit = max_rejections(n if n_shots is None else n_shots)
    keep = np.ones(n, dtype=bool)
    model = fit(keep) if start is None else start

    def judge(model: Any, keep: NDArray[np.bool_], robust: bool) -> tuple[Array, Array, Array]:
        r = np.asarray(residuals(model), dtype=float).reshape(n, -1)
        scale = _scales(r[keep], floor, n_params, isotropic, dof, robust)
        d2 = np.sum((r / scale) ** 2, axis=1) if not isotropic else np.sum(r**2, axis=1) / scale[0] ** 2
        if leverage is not None and model is not start:
            h = np.clip(np.asarray(leverage(model, keep), dtype=float), 0.0, 0.99)
            d2 = d2 / np.where(keep, 1.0 - h, 1.0 + h)
        return r, scale, d2

    def stopped(model: Any, keep: NDArray[np.bool_], robust: bool) -> Rejection:
        """Too many out: say how bad, judged once more by a fit on the shots within the threshold."""
        try:
            model = fit(keep)
            r, scale, d2 = judge(model, keep, robust)
            keep = d2 <= chi2
        except Exception:
            r, scale, d2 = judge(model, keep, robust)
        return result(model, keep, r, scale, d2, complete=False)

    def result(model: Any, keep: NDArray[np.bool_], r: Array, scale: Array, d2: Array, complete: bool) -> Rejection:
        norm = np.linalg.norm(r, axis=1) if norms is None else np.asarray(norms(model), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            thr = np.where(d2 > 0, norm * np.sqrt(chi2 / d2), np.sqrt(chi2) * float(np.sqrt(np.mean(scale**2))))
        return Rejection(model, keep.copy(), d2, norm, thr, scale, chi2, dof, complete)

    if start is not None:
        # 0: everything beyond the threshold of the robust start out at once (a least-squares
        # fit with a gross error left in can be pulled far, or not converge), then the fit
        # proper, by which the items are judged again (the start is coarser than the fit)
        r, scale, d2 = judge(model, keep, robust=True)
        first = d2 <= chi2
        if first.sum() >= min_keep:
            model = fit(first)
            r, scale, d2 = judge(model, first, robust=True)
            keep = d2 <= chi2
            if n - keep.sum() > limit or keep.sum() < min_keep:
                return stopped(model, keep, robust=True)
            if not np.array_equal(keep, first):
                model = fit(keep)
        else:
            model = fit(keep)
    # 1: the worst beyond the threshold out, one at a time, by the robust (median) scale
    while True:
        r, scale, d2 = judge(model, keep, robust=True)
        masked = np.where(keep, d2, -np.inf)
        worst = int(np.argmax(masked))
        if masked[worst] <= chi2:
            break
        keep[worst] = False
        if n - keep.sum() > limit or keep.sum() < min_keep:
            return stopped(model, keep & (d2 <= chi2), robust=True)
        model = fit(keep)
    # 2: the decision again by the kept items' RMS, until it no longer changes
    for _ in range(5):
        r, scale, d2 = judge(model, keep, robust=False)
        decided = d2 <= chi2
        if np.array_equal(decided, keep):
            break
        if n - decided.sum() > limit or decided.sum() < min_keep:
            return stopped(model, decided, robust=False)
        keep = decided
        model = fit(keep)
        r, scale, d2 = judge(model, keep, robust=False)
    return result(model, keep, r, scale, d2, complete=True)


def outlier_table(rows: Iterable[Mapping[str, Any]] = ()) -> pd.DataFrame:
    """The rejected-shots table (:data:`OUTLIER_COLUMNS`), typed, empty when nothing was rejected."""
    df = pd.DataFrame(list(rows), columns=list(OUTLIER_COLUMNS))
    return df.astype(
        {
            "session": str,
            "line": np.int64,
            "pose": np.int64,
            "target": str,
            "fit": str,
            "residual": np.float64,
            "threshold": np.float64,
            "sigmas": np.float64,
            "p": np.float64,
        }
    ).reset_index(drop=True)


def worst_lines(table: pd.DataFrame, k: int = 5, with_target: bool = False) -> str:
    """``line 57 (pose 12) 1.234 mm, …``: the ``k`` largest residuals of an outlier table."""
    rows = table.sort_values("residual", ascending=False, kind="stable").head(k)
    parts = []
    for r in rows.itertuples(index=False):
        what = f"pose {r.pose}, {r.target}" if with_target else f"pose {r.pose}"
        parts.append(f"line {r.line} ({what}) {r.residual:.3f} mm")
    more = len(table) - len(rows)
    return ", ".join(parts) + (f" and {more} more" if more > 0 else "")


def log_outliers(table: pd.DataFrame, logger: Any) -> None:
    """One warning per rejected shot: file, line, pose, target, fit, residual and threshold."""
    for r in table.itertuples(index=False):
        logger.warning(
            "outlier left out: %s.tracker.csv line %d (pose %d, %s): %s, residual %.3f mm (threshold %.3f mm)",
            r.session,
            r.line,
            r.pose,
            r.target,
            r.fit,
            r.residual,
            r.threshold,
        )


#: subsets a least-median start tries at the most (all of them when there are fewer)
LMEDS_SUBSETS = 500


def least_median(
    fit: Callable[[NDArray[np.bool_]], Any],
    residuals: Callable[[Any], Array],
    n: int,
    size: int,
    subsets: int = LMEDS_SUBSETS,
) -> Any:
    """A robust start for :func:`reject`: the fit through ``size`` items (a plane through 3
    points, a line through 2) whose median squared residual over all items is least.

    Least squares over a dozen shots can be pulled so far by one gross error at the edge that
    the error no longer stands out (a plate spot 2 mm high tilts the plane of twelve); the
    least-median fit cannot, unless half the items are bad. Every subset when there are at most
    ``subsets``, else that many drawn with a fixed seed (the result is reproducible). Subsets
    the fit refuses (collinear points …) are skipped; None if every one is refused.
    """
    from itertools import combinations
    from math import comb

    if comb(n, size) <= subsets:
        picks = [np.array(c) for c in combinations(range(n), size)]
    else:
        rng = np.random.default_rng(0)
        picks = [rng.choice(n, size, replace=False) for _ in range(subsets)]
    best, best_cost = None, np.inf
    for pick in picks:
        mask = np.zeros(n, dtype=bool)
        mask[pick] = True
        try:
            model = fit(mask)
        except ValueError:
            continue
        r = np.asarray(residuals(model), dtype=float).reshape(n, -1)
        cost = float(np.median(np.sum(r**2, axis=1)))
        if cost < best_cost:
            best, best_cost = model, cost
    return best


def robust_means(points, groups, floor: float = MIN_SCALE) -> tuple[list[Any], Rejection]:
    """Means of groups of repeated shots (``points : (n, 3)``, ``groups : (n,)`` labels), robustly.

    One rejection over all groups (3 dof per shot), so that their residual scale is pooled:
    five shots of one nest say little about the noise. Judged from the groups' medians first,
    as one beam break pulls the mean of five shots by a fifth of its error. ``floor``: the
    tracker's noise (:func:`tracker_floor`). Each group may lose :func:`max_rejections` of its
    shots; the caller checks (``rej.keep``) and words the error.

    Returns
    -------
    names : the group labels, in order of first appearance.
    rej : :class:`Rejection` whose ``model`` is the ``(len(names), 3)`` means of the kept shots.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    groups = np.asarray(groups, dtype=object)
    names = list(dict.fromkeys(groups.tolist()))
    gid = np.array([names.index(g) for g in groups], dtype=np.int64)
    medians = np.stack([np.median(points[gid == k], axis=0) for k in range(len(names))])

    def means(keep: NDArray[np.bool_]) -> Array:
        return np.stack(
            [
                points[(gid == k) & keep].mean(axis=0) if ((gid == k) & keep).any() else medians[k]
                for k in range(len(names))
            ]
        )

    sizes = [int((gid == k).sum()) for k in range(len(names))]
    return names, reject(
        Problem(n=len(points), dof=3, n_params=3 * len(names), fit=means, residuals=lambda m: points - m[gid]),
        floor=floor,
        min_keep=len(names),
        limit=sum(max_rejections(n) for n in sizes),
        start=medians,
    )
