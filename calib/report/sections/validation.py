"""The hold-out validation (``validation.html.j2``): the validation stage's table, shown as it is."""

from __future__ import annotations

from typing import Any

import plotly.graph_objects as go
from markupsafe import Markup

from calib.campaign.units import UM_PER_MM
from calib.limits import COVERAGE
from calib.report import CampaignResults
from calib.report.formatting import figure, render

#: the worst poses listed in the table (all of them are in the figure)
WORST_SHOWN = 5


def _um(value: float) -> str:
    return f"{UM_PER_MM * float(value):.1f}"


def validation_figure(table) -> go.Figure:
    """Each pose's measured error against its U_check (µm), in the order measured."""
    fig = go.Figure()
    for current, name in ((True, "current program"), (False, "another program (not counted)")):
        rows = table[table["current"] == current]
        if rows.empty:
            continue
        label = [f"{s} pose {p}" for s, p in zip(rows["session"], rows["pose"])]
        fig.add_bar(
            x=label, y=UM_PER_MM * rows["U_check"], name=f"U_check, {name}", marker_color="#c7d7ea", opacity=0.9
        )
        fig.add_scatter(x=label, y=UM_PER_MM * rows["error"], mode="markers", name=f"measured error, {name}",
                        marker={"color": "#1f4e79" if current else "#999999", "size": 7})  # fmt: skip
    fig.update_layout(
        height=300, margin={"l": 60, "r": 10, "t": 30, "b": 60}, barmode="overlay",
        yaxis_title="µm", xaxis={"showticklabels": False, "title": "pose (in the order measured)"},
        legend={"orientation": "h", "y": 1.15}, title={"text": "Hold-out poses: measured error and U_check", "x": 0},
    )  # fmt: skip
    return fig


def validation_data(res: CampaignResults) -> dict[str, Any]:
    """What ``validation.html.j2`` shows: the share within U, the largest error, the worst poses;
    ``made`` False when the campaign has no validate/ session (the report says so)."""
    t = res.validation
    if t is None or t.empty:
        return {"made": False}
    counted = t[t["current"]]
    worst = counted.sort_values("error", ascending=False).head(WORST_SHOWN)
    return {
        "made": True,
        "sessions": sorted(set(t["session"])),
        "n": len(counted),
        "n_other": int((~t["current"]).sum()),
        "within": int(counted["within"].sum()),
        "share": f"{counted['within'].mean():.0%}" if len(counted) else "—",
        "largest": _um(counted["error"].max()) if len(counted) else "—",
        "median_U": _um(counted["U_check"].median()) if len(counted) else "—",
        "extrapolated": int(counted["extrapolated"].sum()),
        "coverage": f"{COVERAGE:.0%}",
        "worst": [
            {
                "where": f"{r.session} pose {r.pose}",
                "error": _um(r.error),
                "U": _um(r.U_check),
                "within": bool(r.within),
                "extrapolated": bool(r.extrapolated),
            }
            for r in worst.itertuples(index=False)
        ],
        "figure": figure(validation_figure(t), "fig-validation"),
    }


def validation_section(res: CampaignResults) -> Markup:
    return render("validation.html.j2", validation=validation_data(res))
