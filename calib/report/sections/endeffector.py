"""Groups 5 and 6 (``endeffector.html.j2``): the observable combinations, the
identifiability, the tool fit's residuals."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from markupsafe import Markup

from calib.campaign import key_folder
from calib.campaign.units import MDEG_PER_DEG, UM_PER_MM
from calib.identify.endeffector import MAX_CONDITION, OUTLIER_CHI2
from calib.identify.error_maps import CARRIAGE_MAPS, HARMONIC_PRIOR
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import DECIMALS, figure, finite, fmt, fmt_g, fmt_std, render
from calib.report.sections.lack_of_fit import lack_of_fit_data


def has_endeffector_section(res: CampaignResults) -> bool:
    """A campaign with tool/ sessions (or end-effector tables) gets the end-effector section."""
    return bool(res.endeffector) or any(key_folder(k) == "tool" for k in res.sessions)


def _held_parameter(note: str, parameters: pd.DataFrame | None) -> str | None:
    """The parameter a convention note holds: the group 5–6 row whose method starts with it."""
    if parameters is None or not note or "method" not in parameters.columns:
        return None
    hit = parameters[parameters["method"].astype(str).str.startswith(note)]
    return str(hit["parameter"].iloc[0]) if len(hit) else None


def tool_rms(residuals: pd.DataFrame) -> float:
    """RMS (mm) of the residual norms of the shots in the fit (outliers left out)."""
    keep = ~residuals["outlier"].astype(bool) if "outlier" in residuals.columns else np.ones(len(residuals), bool)
    r = residuals.loc[keep, "r"].to_numpy(dtype=float)
    return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def combination_rows(comb: pd.DataFrame) -> list[dict[str, str]]:
    """The observable combinations: combination, unit, "value ± u"."""
    rows = []
    for r in comb.itertuples(index=False):
        dec = DECIMALS.get(str(r.unit), 4)
        rows.append(
            {
                "combination": str(r.combination),
                "unit": str(r.unit),
                "value": f"{fmt(r.value, dec)} ± {fmt_std(r.std, dec)}",
            }
        )
    return rows


def identifiability_groups(ident: pd.DataFrame, params: pd.DataFrame | None) -> list[dict[str, Any]]:
    """The SVD table by problem (all of groups 5–6; after the convention), with its rows.

    A null direction's row names the parameter the convention holds for it (``held``, from
    the end-effector parameter table) and why (``note``).
    """
    titles = {"all groups 5-6": "All of groups 5–6", "after the convention": "After the convention"}
    groups = []
    for problem, g in ident.groupby("problem", sort=False):
        rows = []
        for r in g.itertuples(index=False):
            note = str(r.note) if isinstance(r.note, str) else ""
            rows.append(
                {
                    "index": str(int(r.index)),
                    "singular_value": fmt_g(r.singular_value),
                    "relative": fmt_g(r.relative),
                    "status": str(r.status),
                    "null": str(r.status) == "null",
                    "direction": str(r.direction),
                    "held": _held_parameter(note, params),
                    "note": note,
                }
            )
        groups.append(
            {
                "problem": str(problem),
                "title": titles.get(str(problem), str(problem)),
                "n": len(g),
                "condition": fmt_g(g["condition"].iloc[0]),
                "n_null": int((g["status"] == "null").sum()),
                "rows": rows,
            }
        )
    return groups


def tool_outlier_rows(resid: pd.DataFrame) -> list[dict[str, str]]:
    """The tool shots the end-effector fit left out, by session and line."""
    bad = resid[resid["outlier"].astype(bool)].sort_values(["session", "line"], kind="stable")
    return [
        {
            "file": f"{r.session}.tracker.csv",
            "line": str(int(r.line)),
            "pose": str(int(r.pose)),
            "r": fmt(r.r, 3),
            "r_x": fmt(r.rx, 3),
            "r_y": fmt(r.ry, 3),
            "r_z": fmt(r.rz, 3),
        }
        for r in bad.itertuples(index=False)
    ]


#: how the report names each map of ``endeffector/maps.parquet``
MAP_TITLES = {
    "carriage x": "carriage along x₀ (its degree-1 term: q1's scale)",
    "carriage y": "carriage straightness along y₀",
    "carriage z": "carriage straightness along z₀",
    "carriage roll": "carriage roll",
    "carriage pitch": "carriage pitch",
    "carriage yaw": "carriage yaw",
}


def map_rows(maps: pd.DataFrame) -> dict[str, Any]:
    """The error maps' coefficients by map (rows with a standard uncertainty), and the maps
    the data did not support (order 0)."""
    rows, zero = [], []
    coef = maps[maps["std"].map(finite)]
    for name, g in maps.groupby("map", sort=False):
        kept = coef[coef["map"] == name]
        title = MAP_TITLES.get(str(name), f"transmission error of {name}")
        if name == "carriage" or (len(kept) == 0 and name in CARRIAGE_MAPS):
            continue
        if len(kept) == 0:
            zero.append(title)
            continue
        unit = str(kept["unit"].iloc[0])
        scale, shown = (UM_PER_MM, "µm") if unit == "mm" else (MDEG_PER_DEG, "mdeg")
        determined = g.loc[g["term"] == "determined", "value"]
        if len(determined):
            title += (
                f" (refined with the tool shots: the data determine {int(determined.iloc[0])} of its"
                f" {len(kept)} coefficients' directions, the rest is their prior of"
                f" ±{fmt(MDEG_PER_DEG * HARMONIC_PRIOR, 0)} mdeg)"
            )
        rows.append(
            {
                "map": title,
                "order": str(int(g["order"].iloc[0])),
                "terms": ", ".join(
                    f"{r.term} {fmt(scale * r.value, 2)} ± {fmt(scale * r.std, 2)}"
                    for r in kept.itertuples(index=False)
                ),
                "unit": shown,
            }
        )
    carriage_order = maps.loc[maps["map"] == "carriage", "order"]
    if len(carriage_order) and int(carriage_order.iloc[0]) == 0:
        zero.append("the carriage's path")
    return {"rows": rows, "zero": zero}


def endeffector_data(res: CampaignResults) -> dict[str, Any] | None:
    """What ``endeffector.html.j2`` shows; None (no section) for a campaign without tool/ sessions."""
    if not has_endeffector_section(res):
        return None
    ee = res.endeffector
    if not ee:
        return {"given": False}
    resid = ee.get("residuals")
    ident = ee.get("identifiability")
    comb = ee.get("combinations")
    params = ee.get("parameters")
    maps = ee.get("maps")
    shots = None
    if resid is not None and len(resid):
        shots = {
            "sessions": ", ".join(dict.fromkeys(resid["session"].astype(str))),
            "n": len(resid),
            "n_outliers": int(resid["outlier"].astype(bool).sum()),
            "rms": fmt(UM_PER_MM * tool_rms(resid), 1),
        }
    condition = None
    if ident is not None and len(ident):
        after = ident[ident["problem"] == "after the convention"]
        if len(after):
            condition = fmt_g(after["condition"].iloc[0])
    residuals = None
    if resid is not None and not resid.empty:
        residuals = {
            "figure": figure(F.tool_residual_figure(resid, tool_rms(resid)), "fig-ee-residuals"),
            "outliers": tool_outlier_rows(resid),
        }
    return {
        "given": True,
        "shots": shots,
        "condition": condition,
        "refined": params is not None and "direct" in params.columns and bool(params["direct"].map(finite).any()),
        "combinations": None if comb is None or comb.empty else combination_rows(comb),
        "identifiability": None if ident is None or ident.empty else identifiability_groups(ident, params),
        "max_condition": f"{MAX_CONDITION:g}",
        "residuals": residuals,
        "outlier_chi2": f"{OUTLIER_CHI2:.1f}",
        "maps": None if maps is None or maps.empty else map_rows(maps),
        "lack": lack_of_fit_data(ee.get("lack_of_fit")),
    }


def endeffector_section(res: CampaignResults) -> Markup:
    """Groups 5 and 6: the observable combinations, the identifiability, the tool fit's residuals.

    Empty (no section) for a campaign without tool/ sessions.
    """
    return render("endeffector.html.j2", endeffector=endeffector_data(res))
