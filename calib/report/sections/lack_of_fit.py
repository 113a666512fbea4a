"""Lack of fit (part of ``endeffector.html.j2``): what the error maps explain and what they leave,
read from the end-effector stage's ``endeffector/lack_of_fit.parquet``
(:mod:`calib.identify.lack_of_fit`): a line per map, and one figure of every map's data before
and after it, with the map and its band."""

from __future__ import annotations

from typing import Any

import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from calib.campaign.units import MDEG_PER_DEG, UM_PER_MM
from calib.report.figures import PALETTE, layout
from calib.report.formatting import figure, fmt

#: how each unit of the table is shown
SHOWN = {"deg": (MDEG_PER_DEG, "mdeg"), "mm": (UM_PER_MM, "µm")}
#: what each map's abscissa is
ABSCISSA = {"deg": "commanded angle (deg)", "mm": "q1 (mm)"}


def _title(name: str) -> str:
    if name.startswith("tool "):
        return f"tool SMR residual along {name[-1]}_W"
    if name.startswith("carriage "):
        return f"carriage shift along {name[-1]}₀"
    return f"{name}: transmission error"


def summary_lines(table: pd.DataFrame) -> list[str]:
    """One line per map: its RMS before the map and after it, in µm or mdeg."""
    lines = []
    for r in table[table["row"] == "summary"].itertuples(index=False):
        scale, unit = SHOWN[str(r.unit)]
        lines.append(f"{_title(str(r.map))}: RMS {fmt(scale * r.value, 1)} → {fmt(scale * r.residual, 1)} {unit}")
    return lines


def lack_of_fit_figure(table: pd.DataFrame) -> go.Figure | None:
    """Per map: its data before (grey) and after it (coloured), the map (line) and its band (k = 2)."""
    names = list(dict.fromkeys(table.loc[table["row"].isin(["data", "map"]), "map"].astype(str)))
    if not names:
        return None
    titles = [_title(n) for n in names]
    fig = make_subplots(rows=len(names), cols=1, vertical_spacing=0.25 / len(names), subplot_titles=titles)
    for k, name in enumerate(names, start=1):
        rows = table[table["map"] == name]
        scale, shown = SHOWN[str(rows["unit"].iloc[0])]
        colour = PALETTE[(k - 1) % len(PALETTE)]
        data, curve = rows[rows["row"] == "data"], rows[rows["row"] == "map"]
        traces = []
        if len(curve):
            x, y, u = list(curve["x"]), scale * curve["value"], scale * curve["U"]
            band = {"fill": "toself", "fillcolor": "rgba(31,119,180,0.15)", "line": {"width": 0}, "hoverinfo": "skip"}
            traces.append(
                go.Scatter(x=x + x[::-1], y=list(y + u) + list(y - u)[::-1], name="the map ± U (k = 2)", **band)
            )
            traces.append(go.Scatter(x=x, y=y, mode="lines", line={"color": colour}, name="the map"))
        if len(data):
            for column, label, marker in (
                ("value", "before the maps", "#bbbbbb"),
                ("residual", "after the maps", colour),
            ):
                points = {"mode": "markers", "marker": {"color": marker, "size": 5}}
                traces.append(go.Scatter(x=data["x"], y=scale * data[column], name=label, **points))
        for trace in traces:
            trace.showlegend = k == 1
            fig.add_trace(trace, row=k, col=1)
        x_unit = str((data if len(data) else curve)["x_unit"].iloc[0])
        fig.update_xaxes(title_text=ABSCISSA.get(x_unit, x_unit), row=k, col=1)
        fig.update_yaxes(title_text=shown, row=k, col=1)
    return layout(fig, "Lack of fit: each map's data before and after it, the map and its band", 260 * len(names) + 80)


def lack_of_fit_data(table: pd.DataFrame | None) -> dict[str, Any] | None:
    """What the template shows: the lines and the figure; None without the table."""
    if table is None or table.empty:
        return None
    fig = lack_of_fit_figure(table)
    return {"lines": summary_lines(table), "figure": figure(fig, "fig-lack-of-fit") if fig is not None else None}
