"""Fit quality (``fits.html.j2``): the world frame's fits, every circle fit with its warnings,
the combined joint points, the residual plots."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from markupsafe import Markup

from calib.campaign import key_folder
from calib.campaign.units import UM_PER_MM
from calib.identify.joints import POINTS as JOINT_POINTS
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import figure, finite, fmt, fmt_std, render

#: The fit-quality table's warning thresholds (issue #3). They only draw the reader's eye to
#: a fit, and are stricter than the workflow's stopping limits of the same quantities
#: (config/config.yaml: a circle on an arc under ``min_arc_deg`` = 20° is an error; a joint
#: estimate with χ² over ``max_chi2`` = 40 stops the run): an arc of 20–30° or a χ² of 9–40
#: passes the workflow and is flagged here.
WARN_ARC_DEG = 30.0

#: χ² of an estimate against its combined joint point (2 dof): p ≈ 0.011 above 9
WARN_CHI2 = 9.0

#: a short arc is a WARNING only if it carries at least this share of its joint point's
#: information; below, the covariance weighting already discounts it and it is only noted
#: (the ~22° arcs of D_i in the q_a sweeps)
SHORT_ARC_WEIGHT = 0.25

#: an RMS this many times the median RMS of its kind (sweeps, link sessions) is a WARNING
RMS_FACTOR = 3.0


def fit_quality(res: CampaignResults) -> pd.DataFrame:
    """One row per axis estimate with its weight and χ² in the combination and its warnings.

    Columns: session, joint, nest, frame, n_points, rms, arc_deg, radius, weight, chi2,
    warnings (list of str; empty when the fit looks fine), notes (list of str: a short arc
    that the combination down-weights, weight < :data:`SHORT_ARC_WEIGHT`).

    A short arc (< :data:`WARN_ARC_DEG`) is a warning when its weight is at least
    :data:`SHORT_ARC_WEIGHT` of its joint point's information, or unknown; otherwise a note.
    An RMS over :data:`RMS_FACTOR` × the median of its kind, or a χ² over :data:`WARN_CHI2`,
    is always a warning.
    """
    rows = []
    for key, t in res.axes_tables.items():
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
    est = [jp.estimates for jp in res.joints.values() if jp.estimates is not None and not jp.estimates.empty]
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
            if not finite(r.weight):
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
        if finite(r.chi2) and r.chi2 > WARN_CHI2:
            w.append(f"χ² {r.chi2:.1f} > {WARN_CHI2:.0f}: disagrees with the combined point")
        warnings.append(w)
        notes.append(n)
    df["warnings"] = warnings
    df["notes"] = notes
    return df.drop(columns="kind")


def world_rows(res: CampaignResults) -> list[tuple[str, str, str, str]] | None:
    """The world frame's fits: (fit, points, RMS in µm, note); None without a world frame."""
    if res.world is None:
        return None
    s = res.world.stats
    return [
        (
            "bottom plate: plane",
            str(int(s.get("plate_points", 0))),
            fmt(UM_PER_MM * s.get("plate_rms", np.nan), 1),
            "normal signed towards the guide SMR",
        ),
        (
            "linear guide: line",
            str(int(s.get("guide_points", 0))),
            fmt(UM_PER_MM * s.get("guide_rms", np.nan), 1),
            "direction signed by increasing q1",
        ),
        (
            "repeated shots (PW1–3, origin)",
            f"{int(s.get('noise_dof', 0))} dof",
            fmt(UM_PER_MM * s.get("shot_sigma", np.nan), 1),
            "σ per coordinate, pooled",
        ),
    ]


def circle_rows(q: pd.DataFrame) -> list[dict[str, Any]]:
    """The circle-fit table from :func:`fit_quality`: one row per axis estimate, as text."""
    return [
        {
            "session": r.session,
            "joint": r.joint,
            "nest": r.nest,
            "frame": "Φ_L" if r.frame == "L" else r.frame,
            "points": str(r.n_points),
            "rms": fmt(UM_PER_MM * r.rms, 1),
            "arc_deg": fmt(r.arc_deg, 1),
            "radius": fmt(r.radius, 3),
            "weight": fmt(100 * r.weight if finite(r.weight) else np.nan, 1),
            "chi2": fmt(r.chi2, 2),
            "warnings": "; ".join(r.warnings),
            "notes": "; ".join(r.notes),
        }
        for r in q.itertuples(index=False)
    ]


def joint_rows(res: CampaignResults) -> list[dict[str, str]]:
    """The combined joint points at home (Φ_0): one row per mechanism and point."""
    rows = []
    for m, jp in res.joints.items():
        sd = np.sqrt(np.diag(jp.cov)).reshape(5, 2)
        for k, p in enumerate(JOINT_POINTS):
            label = f"{p}{m[1:]}"
            n = int((jp.estimates["joint"] == label).sum()) if "joint" in jp.estimates else 0
            rows.append(
                {
                    "mechanism": m,
                    "point": label,
                    "x": fmt(jp.x_plane, 3),
                    "y": fmt(jp.yz[k, 0], 3),
                    "z": fmt(jp.yz[k, 1], 3),
                    "u_y": fmt_std(sd[k, 0], 3),
                    "u_z": fmt_std(sd[k, 1], 3),
                    "estimates": str(n),
                }
            )
    return rows


def fits_data(res: CampaignResults) -> dict[str, Any]:
    """What ``fits.html.j2`` shows: world fits, circle fits (None if none), joint points, plots."""
    q = fit_quality(res)
    circles = None
    if not q.empty:
        circles = {
            "rows": circle_rows(q),
            "sessions": q["session"].nunique(),
            "n_warnings": int(sum(bool(w) for w in q["warnings"])),
            "n_notes": int(sum(bool(n) for n in q["notes"])),
        }
    residuals = {
        key: axes.residuals for key, axes in res.axes.items() if axes.residuals is not None and not axes.residuals.empty
    }
    figures = [figure(F.residual_grid_figure(residuals), "fig-residuals")] if residuals else []
    return {
        "world": world_rows(res),
        "circles": circles,
        "limits": {
            "arc_deg": f"{WARN_ARC_DEG:.0f}",
            "short_arc_weight": f"{100 * SHORT_ARC_WEIGHT:.0f}",
            "rms_factor": f"{RMS_FACTOR:.0f}",
            "chi2": f"{WARN_CHI2:.0f}",
        },
        "joints": joint_rows(res),
        "figures": figures,
    }


def fits_section(res: CampaignResults) -> Markup:
    """World-frame fits, every axis estimate with its quality, the combined joint points, residual plots."""
    return render("fits.html.j2", fits=fits_data(res))
