"""Fit quality (``fits.html.j2``): the world frame's fits, every circle fit with its warnings,
the combined joint points, the residual plots."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from markupsafe import Markup

from calib.campaign.units import UM_PER_MM
from calib.identify.fit_quality import RMS_FACTOR, SHORT_ARC_WEIGHT, WARN_ARC_DEG, WARN_CHI2
from calib.identify.joints import POINTS as JOINT_POINTS
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import figure, finite, fmt, fmt_std, render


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
    """The circle-fit table (the quality stage's, :func:`calib.identify.fit_quality.fit_quality`):
    one row per axis estimate, as text."""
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
    q = res.fit_quality
    circles = None
    if q is not None and not q.empty:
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
