"""Acceptance of a calibrated robot: its after-calibration ISO 9283 figures against limits.

The limits are campaign.yaml's ``acceptance`` (``max_APA``, ``max_RPA``, ``max_RP``, mm, each
optional; a limit it does not give is :data:`DEFAULT_LIMITS`'), and so is the decision rule
(``acceptance.rule``, ILAC-G8):

- ``guarded`` (the default): a metric passes only where, at every point P1 … P9, its value plus
  its expanded uncertainty U (k = 2, the ISO table's ``U_<metric>``) is within the limit; it
  fails where, at some point, its value minus U is over the limit; otherwise it is
  INCONCLUSIVE: the measurement cannot tell (so is a metric whose U is not stated and whose
  values are all within the limit: without U there is no guard band to pass it by);
- ``simple``: the value alone against the limit (no guard band).

A verdict stands only on runs of the current program: an after-calibration run whose commanded
joints are not those of the current ``iso_program_calibrated.csv`` validated another model
(:func:`stale_runs`), and the verdict is PENDING until the current program is measured.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from calib.limits import DEFAULT_LIMITS, DEFAULT_RULE

__all__ = [
    "DEFAULT_LIMITS",
    "DEFAULT_RULE",
    "FAIL",
    "INCONCLUSIVE",
    "METRICS",
    "PASS",
    "PENDING",
    "RULES",
    "VERDICT_COLUMNS",
    "MetricCheck",
    "Verdict",
    "acceptance_limits",
    "acceptance_rule",
    "stale_runs",
    "verdict",
    "worst",
]

#: the metrics judged, in the order the report shows them, and their campaign.yaml keys
METRICS = ("APA", "RPA", "RP")
#: the decision rules (ILAC-G8); the default rule and limits are calib.limits'
RULES = ("guarded", "simple")
#: the verdict's states
PASS, FAIL, INCONCLUSIVE, PENDING = "PASS", "FAIL", "INCONCLUSIVE", "PENDING"
#: commanded joints of a run and of the program further apart than this are another program
#: (the controller logs 6 decimals: mm, deg)
PROGRAM_TOLERANCE = 2e-6


@dataclass(frozen=True)
class MetricCheck:
    """One metric against its limit.

    Attributes
    ----------
    metric : "APA", "RPA" or "RP".
    value : its largest value over P1 … P9 (mm); NaN when not measured.
    U : the expanded uncertainty (k = 2, mm) at the point that decides (NaN without one).
    limit : the acceptance limit (mm).
    state : :data:`PASS`, :data:`FAIL`, :data:`INCONCLUSIVE`, or None when not measured.
    point : the point that decides (``"P4"``), "" when not measured.
    """

    metric: str
    value: float
    U: float
    limit: float
    state: str | None
    point: str = ""

    @property
    def ok(self) -> bool | None:
        """True for PASS, False for FAIL, None for an inconclusive or unmeasured metric."""
        return {PASS: True, FAIL: False}.get(self.state or "")


@dataclass(frozen=True)
class Verdict:
    """The verdict on the after-calibration ISO figures.

    Attributes
    ----------
    status : :data:`PASS` (every metric passes), :data:`FAIL` (one fails), :data:`INCONCLUSIVE`
        (none fails, one cannot be told), or :data:`PENDING` (no after-calibration run of the
        current program, or a metric not measured; ``reason`` says which).
    checks : one :class:`MetricCheck` per metric of :data:`METRICS`; empty when PENDING for
        want of a run.
    rule : the decision rule applied (:data:`RULES`).
    reason : why it is PENDING ("" otherwise).
    """

    status: str
    checks: tuple[MetricCheck, ...]
    rule: str = DEFAULT_RULE
    reason: str = ""

    def to_table(self) -> pd.DataFrame:
        """The ``verdict`` artifact: one row per metric, then the verdict's own (``metric`` "verdict")."""
        rows = [
            {
                "metric": c.metric,
                "value": c.value,
                "U": c.U,
                "limit": c.limit,
                "state": c.state or "",
                "point": c.point,
                "rule": self.rule,
                "reason": "",
            }
            for c in self.checks
        ]
        rows.append(
            {
                "metric": "verdict",
                "value": np.nan,
                "U": np.nan,
                "limit": np.nan,
                "state": self.status,
                "point": "",
                "rule": self.rule,
                "reason": self.reason,
            }
        )
        return pd.DataFrame(rows, columns=list(VERDICT_COLUMNS))

    @classmethod
    def from_table(cls, table: pd.DataFrame) -> Verdict:
        """Inverse of :meth:`to_table`."""
        own = table[table["metric"] == "verdict"].iloc[0]
        checks = tuple(
            MetricCheck(str(r.metric), float(r.value), float(r.U), float(r.limit), str(r.state) or None, str(r.point))
            for r in table[table["metric"] != "verdict"].itertuples(index=False)
        )
        return cls(str(own["state"]), checks, str(own["rule"]), str(own["reason"]))


#: the columns of ``results/<c>/verdict.parquet``
VERDICT_COLUMNS = ("metric", "value", "U", "limit", "state", "point", "rule", "reason")


def acceptance_rule(acceptance: Mapping[str, object] | None) -> str:
    """campaign.yaml's ``acceptance.rule``, :data:`DEFAULT_RULE` when not given."""
    rule = str((acceptance or {}).get("rule") or DEFAULT_RULE)
    if rule not in RULES:
        raise ValueError(f"acceptance.rule: {rule!r} is not one of {', '.join(RULES)}")
    return rule


def acceptance_limits(acceptance: Mapping[str, float] | None) -> dict[str, float]:
    """campaign.yaml's ``acceptance`` (mm) with :data:`DEFAULT_LIMITS` for the keys it omits.

    Parameters
    ----------
    acceptance : the ``acceptance`` mapping (``max_APA``, ``max_RPA``, ``max_RP``), or None.
    """
    given = dict(acceptance or {})
    return {key: float(given.get(key, default)) for key, default in DEFAULT_LIMITS.items()}


def worst(iso: pd.DataFrame) -> dict[str, float]:
    """The largest APA, RPA and RP (mm) over the points of an ISO table; NaN for a column
    with no finite value (RPA has none at P1)."""
    out = {}
    for metric in METRICS:
        v = iso[metric].to_numpy(dtype=float) if metric in iso.columns else np.array([])
        out[metric] = float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")
    return out


def _check(metric: str, iso: pd.DataFrame, limit: float, rule: str) -> MetricCheck:
    values = iso[metric].to_numpy(dtype=float) if metric in iso.columns else np.array([])
    column = f"U_{metric}"
    U = iso[column].to_numpy(dtype=float) if column in iso.columns else np.full(len(values), np.nan)
    points = iso["point"].astype(str).to_numpy() if "point" in iso.columns else np.array([""] * len(values))
    measured = np.isfinite(values)
    if not measured.any():
        return MetricCheck(metric, float("nan"), float("nan"), limit, None)
    v, u, pts = values[measured], U[measured], points[measured]
    if rule == "simple":
        k = int(np.argmax(v))
        state = PASS if (v <= limit).all() else FAIL
        return MetricCheck(metric, float(v[k]), float(u[k]), limit, state, str(pts[k]))
    if not np.isfinite(u).all():
        # no U, no guard band: a value over the limit still fails, but nothing can be passed
        k = int(np.argmax(v))
        state = FAIL if (v > limit).any() else INCONCLUSIVE
        return MetricCheck(metric, float(v[k]), float(u[k]), limit, state, str(pts[k]))
    if (v - u > limit).any():
        k = int(np.argmax(v - u))
        return MetricCheck(metric, float(v[k]), float(u[k]), limit, FAIL, str(pts[k]))
    k = int(np.argmax(v + u))
    state = PASS if (v + u <= limit).all() else INCONCLUSIVE
    return MetricCheck(metric, float(v[k]), float(u[k]), limit, state, str(pts[k]))


def verdict(
    iso_after: pd.DataFrame | None,
    limits: Mapping[str, float] | None = None,
    rule: str = DEFAULT_RULE,
    stale: Sequence[str] = (),
    copied: Mapping[str, str] | None = None,
) -> Verdict:
    """The verdict on an after-calibration ISO table (``iso/calibrated.parquet``).

    Parameters
    ----------
    iso_after : the calibrated model's ISO metrics (a row per point: APA, RPA, RP and their
        U_* in mm), or None when that run has not been measured.
    limits : ``max_APA``, ``max_RPA``, ``max_RP`` in mm (:func:`acceptance_limits`); the
        defaults when None.
    rule : ``guarded`` or ``simple`` (module docstring).
    stale : the after-calibration runs that were not measured with the current program
        (:func:`stale_runs`): the verdict is then PENDING, whatever the figures.
    copied : after-calibration run -> the before-calibration run whose shots it holds, shot for
        shot (:func:`copied_runs`): not a measurement of the calibrated robot; PENDING too.

    Returns
    -------
    Verdict
        PENDING without a table, for stale runs, or with a metric not measured and none
        failing; else FAIL if one fails, INCONCLUSIVE if one cannot be told, PASS.
    """
    lim = acceptance_limits(limits)
    if iso_after is None or iso_after.empty:
        return Verdict(PENDING, (), rule, "no after-calibration ISO 9283 run (iso/calibrated/) has been measured")
    checks = tuple(_check(metric, iso_after, lim[f"max_{metric}"], rule) for metric in METRICS)
    if copied:
        pairs = ", ".join(f"{after} holds the shots of {before}" for after, before in sorted(copied.items()))
        return Verdict(
            PENDING,
            checks,
            rule,
            f"{pairs}, shot for shot: no tracker measures a run twice alike, so the before-calibration run's "
            "export was copied in place of the after-calibration one's: measure the current program's run",
        )
    if stale:
        return Verdict(
            PENDING,
            checks,
            rule,
            f"{', '.join(stale)}: measured with another program than the current iso_program_calibrated.csv "
            "(the calibrated model has changed since): run the current program and measure it again",
        )
    states = [c.state for c in checks]
    if FAIL in states:
        return Verdict(FAIL, checks, rule)
    if None in states:
        missing = ", ".join(c.metric for c in checks if c.state is None)
        return Verdict(PENDING, checks, rule, f"{missing} not measured")
    return Verdict(INCONCLUSIVE if INCONCLUSIVE in states else PASS, checks, rule)


def copied_runs(after: Mapping[str, pd.DataFrame], before: Mapping[str, pd.DataFrame]) -> dict[str, str]:
    """The after-calibration runs (session key -> its ingested table) whose shots are a
    before-calibration run's, shot for shot (the same coordinates, in the same order): the
    run it is a copy of, by key."""
    from calib.campaign import pose_rows

    def shots(run: pd.DataFrame) -> np.ndarray:
        return pose_rows(run)[["x", "y", "z"]].to_numpy(dtype=float)

    theirs = {key: shots(run) for key, run in before.items()}
    copied = {}
    for key, run in after.items():
        mine = shots(run)
        same = [k for k, xyz in theirs.items() if len(mine) and xyz.shape == mine.shape and np.array_equal(xyz, mine)]
        if same:
            copied[key] = same[0]
    return copied


def stale_runs(
    program: pd.DataFrame, runs: Mapping[str, pd.DataFrame], tolerance: float = PROGRAM_TOLERANCE
) -> list[str]:
    """The after-calibration runs (session key -> its ingested table) whose commanded joints are
    not the current ``program``'s (``pose, q1 … q6``, the same poses); reference shots aside."""
    from calib.campaign import pose_rows

    joints = [f"q{j}" for j in range(1, 7)]
    current = program.set_index("pose")[joints]
    stale = []
    for key, run in runs.items():
        logged = pose_rows(run).drop_duplicates("pose").set_index("pose")[joints]
        same = logged.index.isin(current.index).all() and len(logged) > 0
        if same:
            diff = np.abs(logged.to_numpy(dtype=float) - current.loc[logged.index].to_numpy(dtype=float))
            same = bool(np.nanmax(diff) <= tolerance)
        if not same:
            stale.append(key)
    return stale
