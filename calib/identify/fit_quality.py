"""The circle fits' quality, judged over the whole campaign: what the report's fit table flags.

The workflow's own gates (:mod:`calib.identify.circle_fits`, :mod:`calib.identify.joints`) stop a
run on a fit the noise cannot explain. These thresholds are stricter and only draw the reader's
eye to a fit: an arc of 20–30° or a χ² of 9–40 passes the workflow and is flagged here. The
``quality`` stage writes the table (``results/<c>/fit_quality.parquet``), the report shows it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from calib.campaign import key_folder
from calib.campaign.units import UM_PER_MM

__all__ = [
    "QUALITY_COLUMNS",
    "RMS_FACTOR",
    "SHORT_ARC_WEIGHT",
    "WARN_ARC_DEG",
    "WARN_CHI2",
    "fit_quality",
    "from_table",
    "to_table",
]

#: an arc shorter than this (deg) is flagged (the workflow stops under ``min_arc_deg`` = 20°)
WARN_ARC_DEG = 30.0
#: χ² of an estimate against its combined joint point (2 dof): p ≈ 0.011 above 9 (the workflow
#: stops over ``max_chi2`` = 40)
WARN_CHI2 = 9.0
#: a short arc is a WARNING only if it carries at least this share of its joint point's
#: information; below, the covariance weighting already discounts it and it is only noted
#: (the ~22° arcs of D_i in the q_a sweeps)
SHORT_ARC_WEIGHT = 0.25
#: an RMS this many times the median RMS of its kind (sweeps, link sessions) is a WARNING
RMS_FACTOR = 3.0

#: the table's columns; ``warnings`` and ``notes`` are lists of text (one text, lines joined by
#: :data:`SEPARATOR`, in the artifact)
QUALITY_COLUMNS = (
    "session",
    "joint",
    "nest",
    "frame",
    "n_points",
    "rms",
    "arc_deg",
    "radius",
    "weight",
    "chi2",
    "warnings",
    "notes",
)
#: joins a row's warnings (or notes) in the artifact: no message has a line break
SEPARATOR = "\n"


def _finite(v: object) -> bool:
    try:
        return bool(np.isfinite(float(v)))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def fit_quality(axes: Mapping[str, pd.DataFrame], estimates: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """One row per axis estimate with its weight and χ² in the combination and its warnings.

    Parameters
    ----------
    axes : session key -> its axes table (``axes/<key>.parquet``: one row per nest estimate).
    estimates : each mechanism's joint estimates (``joints/<m>.estimates.parquet``: ``session,
        joint, nest, frame, weight, chi2``).

    Returns
    -------
    pd.DataFrame
        :data:`QUALITY_COLUMNS`; ``warnings`` (list of str, empty when the fit looks fine) and
        ``notes`` (list of str: a short arc the combination down-weights).

    A short arc (< :data:`WARN_ARC_DEG`) is a warning when its weight is at least
    :data:`SHORT_ARC_WEIGHT` of its joint point's information, or unknown; otherwise a note.
    An RMS over :data:`RMS_FACTOR` × the median of its kind, or a χ² over :data:`WARN_CHI2`,
    is always a warning.
    """
    rows = []
    for key, t in axes.items():
        for r in t.itertuples(index=False):
            rows.append(
                {
                    "kind": key_folder(key),
                    "session": str(r.session),
                    "joint": str(r.joint),
                    "nest": str(r.nest),
                    "frame": str(r.frame),
                    "n_points": int(r.n_points),
                    "rms": float(r.rms),
                    "arc_deg": float(r.arc_deg),
                    "radius": float(r.radius),
                }
            )
    df = pd.DataFrame(
        rows, columns=["kind", "session", "joint", "nest", "frame", "n_points", "rms", "arc_deg", "radius"]
    )
    est = [e for e in estimates if e is not None and not e.empty]
    if est and not df.empty:
        e = pd.concat(est, ignore_index=True)[["session", "joint", "nest", "frame", "weight", "chi2"]]
        e = e.astype({"session": str, "joint": str, "nest": str, "frame": str})
        df = df.merge(e, on=["session", "joint", "nest", "frame"], how="left")
    else:
        df["weight"] = np.nan
        df["chi2"] = np.nan
    median = df.groupby("kind")["rms"].transform("median") if not df.empty else pd.Series(dtype=float)
    warnings, notes = [], []
    for k, r in enumerate(df.itertuples(index=False)):
        w, n = [], []
        if r.arc_deg < WARN_ARC_DEG:
            if not _finite(r.weight):
                w.append(f"short arc ({r.arc_deg:.1f}° < {WARN_ARC_DEG:.0f}°)")
            elif r.weight >= SHORT_ARC_WEIGHT:
                w.append(
                    f"short arc ({r.arc_deg:.1f}° < {WARN_ARC_DEG:.0f}°) with weight {100 * r.weight:.1f} % "
                    f"≥ {100 * SHORT_ARC_WEIGHT:.0f} % of its joint point's information"
                )
            else:
                n.append(f"short arc, down-weighted (weight {100 * r.weight:.1f} %)")
        m = float(median.iloc[k])
        if m > 0 and r.rms > RMS_FACTOR * m:
            w.append(
                f"RMS {UM_PER_MM * r.rms:.1f} µm > {RMS_FACTOR:.0f}× the median of its kind ({UM_PER_MM * m:.1f} µm)"
            )
        if _finite(r.chi2) and r.chi2 > WARN_CHI2:
            w.append(f"χ² {r.chi2:.1f} > {WARN_CHI2:.0f}: disagrees with the combined point")
        warnings.append(w)
        notes.append(n)
    df["warnings"] = warnings
    df["notes"] = notes
    return df.drop(columns="kind")[list(QUALITY_COLUMNS)].reset_index(drop=True)


def to_table(quality: pd.DataFrame) -> pd.DataFrame:
    """:func:`fit_quality`'s table as the artifact holds it: each list joined by :data:`SEPARATOR`."""
    return quality.assign(**{c: [SEPARATOR.join(v) for v in quality[c]] for c in ("warnings", "notes")})


def from_table(table: pd.DataFrame) -> pd.DataFrame:
    """Inverse of :func:`to_table`.

    >>> q = pd.DataFrame({"warnings": [["a", "b"], []], "notes": [[], ["c"]]})
    >>> from_table(to_table(q)).equals(q)
    True
    """
    return table.assign(**{c: [str(v).split(SEPARATOR) if v else [] for v in table[c]] for c in ("warnings", "notes")})
