"""A robot's history: its campaigns in time order, what changed between them, and whether to recalibrate.

The campaigns whose campaign.yaml give the same ``robot_serial`` are one robot's history
(docs/FLEET.md), ordered by the time of their first shot. For each identified parameter the
history has its series (value ± :data:`BAND_K` σ per campaign) and, between each two
successive campaigns, the change Δ = x₂ − x₁ against its combined standard uncertainty

    σ_c = sqrt(σ₁² + σ₂²)

(two campaigns are independent measurements). A change is a **significant drift** when
``|Δ| > THRESHOLD · σ_c``, ``THRESHOLD = DRIFT_K · SCATTER`` = 3.5 × 1.5 = 5.25.

The threshold
-------------
If each campaign's σ were the whole story, a stable robot would give z = Δ/σ_c ~ N(0, 1) for
every parameter of every pair, and one test would raise a false alarm with probability
p = erfc(k/√2). A history tests about 37 parameters per pair of campaigns; a Bonferroni-style
choice keeps the chance of *any* false alarm over the whole family small: :data:`DRIFT_K` =
3.5 gives p = 4.65e-4 per test, a family-wise false-alarm rate of 1.7 % per pair of campaigns
(37 tests, :func:`false_alarm_rate`) and at most 5.0 % for a history of four campaigns (111
tests).

The σ a campaign reports are those of its measurement noise, and two campaigns of the same
robot differ by a little more: other shots are left out as outliers, other tool poses are
drawn, correlated parameters (l_i3 and l_i4) trade off differently. In simulated histories of
stable robots (``python -m calib.simulate history`` without a drift, 7 pairs of campaigns,
231 changes) the RMS of Δ/σ_c was 1.15 overall and up to 1.5 for the world frame (group 1)
and the link lengths (group 4), and the largest |Δ|/σ_c was 3.55; the repository's own
uncertainty checks accept an RMS z up to 2 (tests/test_identify.py). So Δ is judged against
:data:`SCATTER` × σ_c, a reproducibility of 1.5 times the reported σ_c, with the Bonferroni
:data:`DRIFT_K` on top: if the campaign-to-campaign scatter is at most 1.5 σ_c the
false-alarm rates above hold (tests/test_history.py checks both by Monte Carlo). A drift is
then found from 5.25 σ_c: 0.03 mm for l_12 (σ_c ≈ 0.006 mm), 0.1 mm for l_14 (σ_c ≈ 0.017
mm). Parameters without a σ (held at nominal, or not identified) are not tested.

The verdict
-----------
:func:`recalibration` says ``recalibrate`` when any change is a significant drift (the model
no longer describes the robot) or the last campaign's acceptance verdict is FAIL (the
calibrated robot misses its limits), and ``stable`` otherwise; its reasons say which.

Everything here is pure: tables and dates in, tables and a decision out. The workflow's
``robot_history`` rule (workflow/rules/fleet.smk) reads the artifacts and writes the results.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime

import numpy as np
import pandas as pd

from calib.iso.acceptance import FAIL, INCONCLUSIVE, METRICS, PASS, PENDING

__all__ = [
    "BAND_K",
    "DRIFT_K",
    "RECALIBRATE",
    "SCATTER",
    "STABLE",
    "THRESHOLD",
    "CampaignRecord",
    "Decision",
    "accuracy",
    "changes",
    "combined_z",
    "false_alarm_rate",
    "first_shot",
    "order",
    "recalibration",
    "series",
]

#: coverage factor of the band drawn around each identified value (≈ 95 %)
BAND_K = 2.0
#: the Bonferroni-style coverage factor: two-sided p = 4.65e-4 per test, a 1.7 % chance of a
#: false alarm over 37 parameters (module docstring, "The threshold")
DRIFT_K = 3.5
#: how much more two campaigns of a stable robot differ than their reported σ say (the
#: reproducibility factor; module docstring, "The threshold")
SCATTER = 1.5
#: a change is a significant drift above this many combined standard uncertainties
THRESHOLD = DRIFT_K * SCATTER
#: the history verdict's two states
RECALIBRATE, STABLE = "recalibrate", "stable"

#: columns of :func:`changes` (the drift table) and their units
CHANGE_UNITS = {
    "parameter": "",
    "group": "",
    "unit": "",
    "from_campaign": "",
    "to_campaign": "",
    "from_date": "",
    "to_date": "",
    "before": "[unit]",
    "after": "[unit]",
    "delta": "[unit]",
    "sigma_c": "[unit]",
    "z": "",
    "significant": "",
}
_DTYPES = {"group": np.int64, "significant": bool, **dict.fromkeys(("before", "after", "delta", "sigma_c", "z"), float)}
#: columns of :func:`accuracy` and their units
ACCURACY_UNITS = {
    "campaign": "",
    "date": "",
    **{f"{m}_{model}": "mm" for model in ("nominal", "calibrated") for m in METRICS},
    "verdict": "",
}


@dataclass(frozen=True)
class CampaignRecord:
    """What a history needs of one campaign.

    Attributes
    ----------
    name : the campaign's name.
    date : the time of its first shot (naive, UTC), or None if no shot has a time.
    parameters : its parameter table (``parameter, group, unit, identified, std``).
    iso_nominal, iso_calibrated : the worst APA, RPA, RP (mm) of its ISO runs before and
        after calibration (:func:`calib.iso.acceptance.worst`), None if not measured.
    verdict : its acceptance verdict (PASS, FAIL, INCONCLUSIVE or PENDING: the verdict stage's).
    """

    name: str
    date: datetime | None
    parameters: pd.DataFrame
    iso_nominal: Mapping[str, float] | None = None
    iso_calibrated: Mapping[str, float] | None = None
    verdict: str = PENDING


@dataclass(frozen=True)
class Decision:
    """The history's verdict: :data:`RECALIBRATE` or :data:`STABLE`, and why (one line each)."""

    status: str
    reasons: tuple[str, ...] = field(default_factory=tuple)


def first_shot(times: Iterable[str]) -> datetime | None:
    """The earliest of ISO 8601 ``times`` (empty ones skipped) as naive UTC; None if none.

    A time with a UTC offset is converted to UTC; one without is taken as UTC.

    >>> first_shot(["", "2026-11-02T09:00:00", "2026-11-02T10:00:00+02:00"])
    datetime.datetime(2026, 11, 2, 8, 0)
    """
    out = None
    for text in times:
        if not text:
            continue
        t = datetime.fromisoformat(str(text))
        if t.tzinfo is not None:
            t = t.astimezone(UTC).replace(tzinfo=None)
        out = t if out is None or t < out else out
    return out


def order(records: Iterable[CampaignRecord]) -> list[CampaignRecord]:
    """``records`` by date, then name; campaigns without a date last (by name)."""
    return sorted(records, key=lambda r: (r.date is None, r.date or datetime.min, r.name))


def _date(record: CampaignRecord) -> str:
    return record.date.isoformat() if record.date is not None else ""


def series(records: Sequence[CampaignRecord]) -> pd.DataFrame:
    """Every parameter of every campaign, in history order, with its ±BAND_K·σ band.

    Returns
    -------
    DataFrame
        ``index`` (0-based place in the history), ``campaign``, ``date``, ``parameter``,
        ``group``, ``unit``, ``identified``, ``std``, ``lower``, ``upper`` (NaN band when σ is).
    """
    frames = []
    for i, r in enumerate(records):
        p = r.parameters
        frames.append(
            pd.DataFrame(
                {
                    "index": i,
                    "campaign": r.name,
                    "date": _date(r),
                    "parameter": p["parameter"].astype(str).to_numpy(),
                    "group": p["group"].to_numpy(dtype=np.int64),
                    "unit": p["unit"].astype(str).to_numpy(),
                    "identified": p["identified"].to_numpy(dtype=float),
                    "std": p["std"].to_numpy(dtype=float),
                }
            )
        )
    if not frames:
        return pd.DataFrame(columns=["index", "campaign", "date", "parameter", "group", "unit", "identified", "std"])
    out = pd.concat(frames, ignore_index=True)
    out["lower"] = out["identified"] - BAND_K * out["std"]
    out["upper"] = out["identified"] + BAND_K * out["std"]
    return out


def combined_z(
    x1: np.ndarray, s1: np.ndarray, x2: np.ndarray, s2: np.ndarray, k: float = THRESHOLD
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Changes of values ``x1 → x2`` with standard uncertainties ``s1``, ``s2`` (any one shape).

    Returns
    -------
    delta, sigma_c, z, significant : arrays of that shape: ``x2 - x1``, ``hypot(s1, s2)``,
        ``delta / sigma_c`` and ``|z| > k``. Where a σ is not finite, or both are 0 (nothing
        to judge against), ``sigma_c`` and ``z`` are NaN and ``significant`` False.

    >>> combined_z(np.array([10.0]), np.array([0.003]), np.array([10.027]), np.array([0.004]))[2].round(6)
    array([5.4])
    """
    x1, s1, x2, s2 = (np.asarray(a, dtype=float) for a in (x1, s1, x2, s2))
    delta = x2 - x1
    sigma_c = np.hypot(s1, s2)
    judged = np.isfinite(sigma_c) & (sigma_c > 0)
    sigma_c = np.where(judged, sigma_c, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(judged, delta / sigma_c, np.nan)
    return delta, sigma_c, z, judged & (np.abs(np.nan_to_num(z)) > k)


def changes(records: Sequence[CampaignRecord], k: float = THRESHOLD) -> pd.DataFrame:
    """Each parameter's change between successive campaigns of ``records`` (history order).

    Returns
    -------
    DataFrame
        One row per pair of successive campaigns and parameter (in the earlier table's order),
        columns :data:`CHANGE_UNITS`, by :func:`combined_z`: ``delta`` = after − before,
        ``sigma_c`` = sqrt(σ_before² + σ_after²), ``z`` = delta / sigma_c, ``significant`` =
        |z| > k. A parameter with no finite σ in either campaign (held, not identified) has
        NaN ``sigma_c`` and ``z`` and is not significant; one missing from either table is
        left out.
    """
    frames = []
    for a, b in itertools.pairwise(records):
        keep = ["parameter", "group", "unit", "identified", "std"]
        pair = a.parameters[keep].merge(
            b.parameters[["parameter", "identified", "std"]], on="parameter", suffixes=("_1", "_2"), sort=False
        )
        delta, sigma_c, z, significant = combined_z(
            pair["identified_1"], pair["std_1"], pair["identified_2"], pair["std_2"], k
        )
        frames.append(
            pd.DataFrame(
                {
                    "parameter": pair["parameter"].astype(str),
                    "group": pair["group"].to_numpy(dtype=np.int64),
                    "unit": pair["unit"].astype(str),
                    "from_campaign": a.name,
                    "to_campaign": b.name,
                    "from_date": _date(a),
                    "to_date": _date(b),
                    "before": pair["identified_1"].to_numpy(dtype=float),
                    "after": pair["identified_2"].to_numpy(dtype=float),
                    "delta": delta,
                    "sigma_c": sigma_c,
                    "z": z,
                    "significant": significant,
                }
            )
        )
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=_DTYPES.get(c, object)) for c in CHANGE_UNITS})
    return pd.concat(frames, ignore_index=True)


def accuracy(records: Sequence[CampaignRecord]) -> pd.DataFrame:
    """The worst ISO figures (mm) before and after calibration and the verdict of each campaign.

    Columns :data:`ACCURACY_UNITS`; NaN for a figure not measured.
    """
    rows = []
    for r in records:
        row: dict[str, object] = {"campaign": r.name, "date": _date(r)}
        for model, figures in (("nominal", r.iso_nominal), ("calibrated", r.iso_calibrated)):
            for m in METRICS:
                row[f"{m}_{model}"] = float(figures[m]) if figures is not None else math.nan
        row["verdict"] = r.verdict
        rows.append(row)
    return pd.DataFrame(rows, columns=list(ACCURACY_UNITS))


def _fmt(value: float, unit: str) -> str:
    return f"{value:+.4f} {unit}".rstrip()


def recalibration(drift: pd.DataFrame, accuracy_table: pd.DataFrame, k: float = THRESHOLD) -> Decision:
    """The history's verdict from its drift table (:func:`changes`) and :func:`accuracy`.

    :data:`RECALIBRATE` when any change is significant or the last campaign's verdict is
    FAIL; :data:`STABLE` otherwise. The reasons name each drift (parameter, campaigns, Δ,
    |Δ|/σ_c) and the last verdict, or say why nothing was found.
    """
    reasons = []
    flagged = drift[drift["significant"]] if len(drift) else drift
    for row in flagged.itertuples(index=False):
        reasons.append(
            f"{row.parameter} changed by {_fmt(row.delta, row.unit)} from {row.from_campaign} to "
            f"{row.to_campaign}: {abs(row.z):.1f} σ_c > {k:g} σ_c"
        )
    last = str(accuracy_table["verdict"].iloc[-1]) if len(accuracy_table) else PENDING
    last_name = str(accuracy_table["campaign"].iloc[-1]) if len(accuracy_table) else ""
    if last == FAIL:
        reasons.append(f"the last campaign {last_name} FAILs its acceptance limits")
    status = RECALIBRATE if reasons else STABLE
    if status == STABLE:
        tested = int(np.isfinite(drift["z"].to_numpy(dtype=float)).sum()) if len(drift) else 0
        if len(accuracy_table) < 2:
            reasons.append("one campaign: no change to judge yet")
        else:
            reasons.append(f"no significant drift: every one of {tested} changes is within {k:g} σ_c")
        if last == PASS:
            reasons.append(f"the last campaign {last_name} PASSes its acceptance limits")
        elif last == INCONCLUSIVE:
            reasons.append(
                f"the last campaign {last_name}'s acceptance is INCONCLUSIVE (a figure within its U of its limit)"
            )
        elif last_name:
            reasons.append(
                f"the last campaign {last_name}'s acceptance is {last} "
                "(no after-calibration ISO run of its current model)"
            )
    return Decision(status, tuple(reasons))


def false_alarm_rate(tests: int, k: float = DRIFT_K) -> float:
    """The chance that at least one of ``tests`` independent N(0, 1) z-scores exceeds ``k`` in size.

    >>> round(false_alarm_rate(37), 4)
    0.0171
    """
    p = math.erfc(k / math.sqrt(2.0))
    return 1.0 - (1.0 - p) ** tests
