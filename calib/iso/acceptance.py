"""Acceptance of a calibrated robot: its after-calibration ISO 9283 figures against limits.

The limits are campaign.yaml's ``acceptance`` (``max_APA``, ``max_RPA``, ``max_RP``, mm,
each optional); a limit it does not give is :data:`DEFAULT_LIMITS`'. The decision rule is
simple acceptance: a metric passes when its largest value over P1 … P9 is at most its
limit, with no guard band (the ISO figures carry no uncertainty of their own).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["DEFAULT_LIMITS", "METRICS", "MetricCheck", "Verdict", "acceptance_limits", "verdict", "worst"]

#: the metrics judged, in the order the report shows them, and their campaign.yaml keys
METRICS = ("APA", "RPA", "RP")
#: default limits (mm), for a medical robot whose repeatability is about 0.01 mm: the largest
#: pose accuracy error (APA), relative pose accuracy error (RPA) and repeatability (RP) over
#: P1 … P9, each 0.05 mm (five times that repeatability, well under a surgical tolerance)
DEFAULT_LIMITS: dict[str, float] = {"max_APA": 0.05, "max_RPA": 0.05, "max_RP": 0.05}
#: the verdict's three states
PASS, FAIL, PENDING = "PASS", "FAIL", "PENDING"


@dataclass(frozen=True)
class MetricCheck:
    """One metric against its limit.

    Attributes
    ----------
    metric : "APA", "RPA" or "RP".
    value : its largest value over P1 … P9 (mm); NaN when not measured.
    limit : the acceptance limit (mm).
    ok : value ≤ limit; None when the value is NaN (not measured).
    """

    metric: str
    value: float
    limit: float
    ok: bool | None


@dataclass(frozen=True)
class Verdict:
    """The verdict on the after-calibration ISO figures.

    Attributes
    ----------
    status : :data:`PASS` (every metric within its limit), :data:`FAIL` (one over its limit),
        or :data:`PENDING` (no after-calibration ISO run, or a metric not measured and none
        over its limit).
    checks : one :class:`MetricCheck` per metric of :data:`METRICS`; empty when PENDING for
        want of a run.
    """

    status: str
    checks: tuple[MetricCheck, ...]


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


def verdict(iso_after: pd.DataFrame | None, limits: Mapping[str, float] | None = None) -> Verdict:
    """The verdict on an after-calibration ISO table (``iso/calibrated.parquet``).

    Parameters
    ----------
    iso_after : the calibrated model's ISO metrics (a row per point, columns APA, RPA, RP in
        mm), or None when that run has not been measured.
    limits : ``max_APA``, ``max_RPA``, ``max_RP`` in mm (:func:`acceptance_limits`); the
        defaults when None.

    Returns
    -------
    Verdict
        FAIL if a metric is over its limit; else PENDING if there is no table or a metric is
        not measured; else PASS.
    """
    lim = acceptance_limits(limits)
    if iso_after is None or iso_after.empty:
        return Verdict(PENDING, ())
    values = worst(iso_after)
    checks = []
    for metric in METRICS:
        value, limit = values[metric], lim[f"max_{metric}"]
        checks.append(MetricCheck(metric, value, limit, bool(value <= limit) if math.isfinite(value) else None))
    if any(c.ok is False for c in checks):
        status = FAIL
    elif any(c.ok is None for c in checks):
        status = PENDING
    else:
        status = PASS
    return Verdict(status, tuple(checks))
