"""ISO 9283 (``iso.html.j2``): the tables (the paper's Tables 1, 2, 5), the before → after
summary, the plots."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from markupsafe import Markup

from calib.iso.acceptance import METRICS, acceptance_limits
from calib.iso.metrics import POINTS
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import figure, finite, fmt, render

#: ISO table rows, in the paper's order; the bold ones
ISO_ROWS = ("APA", "APAx", "APAy", "APAz", "RP", "RPx", "RPy", "RPz", "RPA", "RPAx", "RPAy", "RPAz")
ISO_MAIN = ("APA", "RP", "RPA")

#: the column of the ISO tables with a main metric's expanded uncertainty U (k = 2), where the
#: ISO assessment gives it (shown "—" where it does not)
ISO_U = {metric: f"U_{metric}" for metric in ISO_MAIN}
#: the paper's figures, for comparison
PAPER = {"APA": (5.770, 0.764), "RPA": (3.018, 0.489)}


def improvement_factor(before: float, after: float) -> str:
    """ "12.3× better", "2.0× worse" or "unchanged" (within 5 %)."""
    if not (finite(before) and finite(after)) or before <= 0 or after <= 0:
        return "—"
    f = before / after
    if f >= 1.05:
        return f"{f:.1f}× better"
    if f <= 1 / 1.05:
        return f"{1 / f:.1f}× worse"
    return "unchanged"


def uncertainty_cells(t: pd.DataFrame, metric: str) -> list[str]:
    """A main metric's U per point of an ISO table indexed by point, "—" without the column."""
    column = ISO_U[metric]
    return [fmt(v, 3) for v in t[column]] if column in t.columns else ["—"] * len(t)


def worst_uncertainty(df: pd.DataFrame, metric: str) -> float:
    """U (mm) of a metric at the point of its largest value (the one the verdict judges); NaN
    when the ISO table has no U column or no value."""
    column = ISO_U[metric]
    values = df[metric].to_numpy(dtype=float) if metric in df.columns else np.array([])
    if column not in df.columns or not np.isfinite(values).any():
        return float("nan")
    return float(df[column].to_numpy(dtype=float)[int(np.nanargmax(values))])


def has_uncertainty(iso: Mapping[str, pd.DataFrame]) -> bool:
    """Whether any ISO table gives a main metric's U (:data:`ISO_U`)."""
    return any(column in df.columns for df in iso.values() for column in ISO_U.values())


def iso_shots(res: CampaignResults) -> dict[str, pd.DataFrame]:
    """Model -> its ISO shots in Φ_W, as the ISO stage wrote them (``iso/<model>.shots.parquet``)."""
    return {model: res.iso_shots[model] for model in res.iso_models() if model in res.iso_shots}


def iso_vap(res: CampaignResults) -> dict[str, float]:
    """Model -> vAP at P1 (mm), as the ISO stage wrote it (``iso/<model>.directions.parquet``);
    NaN where it could not be computed."""
    out = {}
    for model, df in res.iso_directions.items():
        p1 = df.loc[df["point"] == POINTS[0], "vAP"]
        out[model] = float(p1.iloc[0]) if len(p1) else float("nan")
    return out


def p1_clusters(shots: pd.DataFrame) -> pd.DataFrame:
    """The P1 shots of one model's shots, ``approach`` NaN for a session's first pose (the figure's
    "no predecessor")."""
    p1 = shots[shots["point"] == POINTS[0]]
    return p1.assign(approach=p1["approach"].replace("", np.nan)).reset_index(drop=True)


def _backlash_text(b_q1: float | None) -> str:
    """What the after-calibration ISO program does about the guide's backlash."""
    if b_q1 is None or not finite(b_q1):
        return ""
    if b_q1 > 0:
        return (
            f" The after-calibration ISO program is compensated for the guide's backlash (calibrated "
            f"b_q1 = {fmt(b_q1, 3)} mm): each q1 command overshoots by b_q1/2 in the direction of its move."
        )
    return " The after-calibration ISO program has no backlash compensation: the calibrated model's b_q1 is 0."


def iso_summary(
    iso: Mapping[str, pd.DataFrame], vap: Mapping[str, float] | None = None, b_q1: float | None = None
) -> dict[str, Any]:
    """The before → after line; ``b_q1``: the calibrated model's backlash (mm), None if unknown.

    With both assessments, ``comparison`` holds (class, text) per metric and ``paper`` the
    paper's figures; otherwise ``comparison`` is None and ``models`` holds one text per model,
    ``missing`` saying which assessment is missing.
    """
    vap = vap or {}

    def mx(df: pd.DataFrame, col: str) -> float:
        v = df[col].to_numpy(dtype=float)
        return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")

    out: dict[str, Any] = {"backlash": _backlash_text(b_q1) if "calibrated" in iso else ""}
    if "nominal" in iso and "calibrated" in iso:
        comparison = []
        for metric in ("APA", "RPA", "RP"):
            b, a = mx(iso["nominal"], metric), mx(iso["calibrated"], metric)
            comparison.append(
                (f"iso-{metric.lower()}", f"max {metric} {fmt(b)} mm → {fmt(a)} mm ({improvement_factor(b, a)})")
            )
        b, a = vap.get("nominal", float("nan")), vap.get("calibrated", float("nan"))
        comparison.append(("iso-vap", f"vAP at P1 {fmt(b)} mm → {fmt(a)} mm ({improvement_factor(b, a)})"))
        paper = ", ".join(f"max {m} {b:.3f} → {a:.3f} mm" for m, (b, a) in PAPER.items())
        return {**out, "comparison": comparison, "paper": paper}
    models = [
        f"{F.model_label(model)}: max APA {fmt(mx(df, 'APA'))} mm, max RPA {fmt(mx(df, 'RPA'))} mm, "
        f"max RP {fmt(mx(df, 'RP'))} mm, vAP at P1 {fmt(vap.get(model, float('nan')))} mm"
        for model, df in iso.items()
    ]
    missing = [m for m in ("nominal", "calibrated") if m not in iso]
    note = f" (no {' and no '.join(missing)} ISO assessment, so no improvement factor)" if missing else ""
    return {**out, "comparison": None, "models": models, "missing": note}


def iso_table(model: str, df: pd.DataFrame, vap: float = float("nan")) -> dict[str, Any]:
    """One model's ISO table: shots per point, a row per metric (:data:`ISO_ROWS`), each main
    metric's U (:data:`ISO_U`, None for the others), vAP at P1."""
    t = df.set_index("point").reindex(list(POINTS))
    return {
        "model": model,
        "head": [("mm", False), *[(p, True) for p in POINTS]],
        "n": [str(int(v)) if finite(v) else "—" for v in t["n"]],
        "metrics": [
            (
                metric,
                metric in ISO_MAIN,
                [fmt(v, 3) for v in t[metric]],
                uncertainty_cells(t, metric) if metric in ISO_U else None,
            )
            for metric in ISO_ROWS
        ],
        "vap": [fmt(vap, 3)] + ["—"] * (len(POINTS) - 1),
    }


def before_after_rows(iso: Mapping[str, pd.DataFrame]) -> dict[str, Any] | None:
    """The before → after table per point: APA, RPA, RP (mm) of the nominal and the
    calibrated model side by side; None unless both were assessed."""
    if not ("nominal" in iso and "calibrated" in iso):
        return None
    b = iso["nominal"].set_index("point").reindex(list(POINTS))
    a = iso["calibrated"].set_index("point").reindex(list(POINTS))
    return {
        "head": [("Point", False), *[(f"{m} {when} (mm)", True) for m in METRICS for when in ("before", "after")]],
        "rows": [
            {"point": point, "cells": [fmt(t.loc[point, m], 3) for m in METRICS for t in (b, a)]} for point in POINTS
        ],
    }


def _commanded_and_barycentres(shots: Mapping[str, pd.DataFrame]) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """The commanded P1…P9 (9, 3), None if not in the shots, and each model's barycentres (9, 3)."""
    commanded = None
    bary = {}
    for model, df in shots.items():
        g = df.groupby("point")
        if commanded is None and {"cmd_x", "cmd_y", "cmd_z"} <= set(df.columns):
            commanded = g[["cmd_x", "cmd_y", "cmd_z"]].first().reindex(list(POINTS)).to_numpy(dtype=float)
        bary[model] = g[["x", "y", "z"]].mean().reindex(list(POINTS)).to_numpy(dtype=float)
    return commanded, bary


def iso_data(res: CampaignResults) -> dict[str, Any]:
    """What ``iso.html.j2`` shows: the ISO 9283 tables (paper Tables 1, 2, 5), the summary, the plots."""
    iso = {m: res.iso[m] for m in res.iso_models() if m in res.iso}
    shots = iso_shots(res)
    vap = iso_vap(res)
    out: dict[str, Any] = {
        "tables": [],
        "summary": None,
        "points": None,
        "per_point": None,
        "p1_figures": [],
        "box": None,
        "uncertainty": has_uncertainty(iso),
    }
    if iso:
        b_q1 = float(res.calibrated["b_q1"]) if res.calibrated is not None else None
        out["summary"] = iso_summary(iso, vap, b_q1)
        for model, df in iso.items():
            table = iso_table(model, df, vap.get(model, float("nan")))
            table["title"] = F.model_label(model).capitalize()
            table["sessions"] = sorted(res.iso_sessions(model))
            out["tables"].append(table)
        out["points"] = figure(
            F.iso_points_figure(iso, acceptance_limits(res.config.get("acceptance"))), "fig-iso-points"
        )
        out["per_point"] = before_after_rows(iso)
    for k, (model, df) in enumerate(shots.items()):
        clusters = p1_clusters(df)
        if len(clusters):
            out["p1_figures"].append(figure(F.p1_cluster_figure(model, clusters), f"fig-p1-{k}"))
    if shots:
        commanded, bary = _commanded_and_barycentres(shots)
        if commanded is not None and np.isfinite(commanded).all():
            out["box"] = figure(F.iso_box_figure(commanded, bary), "fig-iso-box")
    return out


def iso_section(res: CampaignResults) -> Markup:
    """The ISO 9283 tables, the summary, and the ISO plots, as HTML."""
    return render("iso.html.j2", iso=iso_data(res))
