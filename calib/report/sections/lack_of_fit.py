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
#: each map's colour: the palette's, but its grey (the data before the maps are grey)
COLOURS = tuple(c for c in PALETTE if c != "#7f7f7f")
#: the figure's panels per row
COLUMNS = 2
#: what each map's abscissa is
ABSCISSA = {"deg": "commanded angle (deg)", "mm": "q1 (mm)"}


def _title(name: str) -> str:
    session, _, joint = name.partition(" vs ")
    if session.startswith("links/"):
        return f"{session}: nests' |residual| against {joint}" if joint else f"{session}: nests' residual"
    if session == "tool" and joint:
        return f"tool SMR |residual| against {joint}"
    if name.startswith("tool "):
        return f"tool SMR residual along {name[-1]}_W"
    if name.startswith("guide "):
        return f"guide SMR residual along {name[-1]}₀"
    if name.startswith("carriage "):
        return f"carriage shift along {name[-1]}₀"
    return f"{name}'s transmission error"


def summary_lines(table: pd.DataFrame) -> list[str]:
    """One line per map: its RMS before the map and after it, in µm or mdeg."""
    lines = []
    for r in table[table["row"] == "summary"].itertuples(index=False):
        scale, unit = SHOWN[str(r.unit)]
        lines.append(f"{_title(str(r.map))} RMS {fmt(scale * r.value, 1)} → {fmt(scale * r.residual, 1)} {unit}")
    return lines


def lack_of_fit_figure(table: pd.DataFrame) -> go.Figure | None:
    """Per map: its data before (grey) and after it (coloured), the map (line) and its band (k = 2)."""
    names = list(dict.fromkeys(table.loc[table["row"].isin(["data", "map"]), "map"].astype(str)))
    if not names:
        return None
    titles = [_title(n) for n in names]
    n_rows = (len(names) + COLUMNS - 1) // COLUMNS
    fig = make_subplots(
        rows=n_rows, cols=COLUMNS, vertical_spacing=0.45 / n_rows, horizontal_spacing=0.1, subplot_titles=titles
    )
    for k, name in enumerate(names, start=1):
        at = {"row": (k - 1) // COLUMNS + 1, "col": (k - 1) % COLUMNS + 1}
        rows = table[table["map"] == name]
        scale, shown = SHOWN[str(rows["unit"].iloc[0])]
        colour = COLOURS[(k - 1) % len(COLOURS)]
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
            fig.add_trace(trace, **at)
        x_unit = str((data if len(data) else curve)["x_unit"].iloc[0])
        fig.update_xaxes(title_text=ABSCISSA.get(x_unit, x_unit), **at)
        fig.update_yaxes(title_text=shown, **at)
    return layout(fig, "Lack of fit: each map's data before and after it, the map and its band", 230 * n_rows + 90)


def lack_of_fit_data(table: pd.DataFrame | None) -> dict[str, Any] | None:
    """What the template shows: the lines, and the figure where a map was identified (without one,
    before and after are the same, and the tool's residuals are plotted above); None without the
    table."""
    if table is None or table.empty:
        return None
    curves = table.loc[table["row"] == "map", "value"].to_numpy(dtype=float)
    fig = lack_of_fit_figure(table) if bool((curves != 0).any()) else None
    return {
        "lines": summary_lines(table),
        "figure": figure(fig, "fig-lack-of-fit") if fig is not None else None,
        "mapped": fig is not None,
    }
