"""The predicted position uncertainty of the SMR after calibration (``uncertainty.html.j2``): the
uncertainty stage's budget and map (``results/<c>/uncertainty/``), shown as they are."""

from __future__ import annotations

from typing import Any

import numpy as np
from markupsafe import Markup

from calib.campaign.units import UM_PER_MM
from calib.limits import COVERAGE
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import figure, render
from calib.uncertainty.map import GRID, REGIONS

#: the rows of the budget shown, their labels
BUDGET_ROWS = {
    "unmodelled": "what the model does not capture (errors outside the 37 parameters, the backlash's own variation)",
    "carriage beyond": "the carriage beyond the tool poses' q1 range, where its map is held (the largest)",
    "repeatability": "the robot's repeatability",
    "tool shot noise": "the tracker's noise at the tool shots (removed from the two above; not in a program's U)",
}


def _um(value: float) -> str:
    return f"{UM_PER_MM * float(value):.1f}"


def _beyond_max(rows: Any) -> str | None:
    """The largest U of the carriage beyond the tool poses' travel (µm), None where it is zero
    (within that travel) or not in the map."""
    beyond = rows.get("U_beyond")
    return _um(beyond.max()) if beyond is not None and beyond.max() > 0 else None


def uncertainty_data(res: CampaignResults) -> dict[str, Any] | None:
    """What ``uncertainty.html.j2`` shows: U (95 %) over the ISO box and twice its size, each
    term's share, and the budget's terms; None without the uncertainty stage's tables."""
    grid, budget = res.uncertainty_map, res.budget
    if grid is None or budget is None or grid.empty:
        return None
    regions = []
    for name in REGIONS:
        rows = grid[grid["region"] == name]
        if rows.empty:
            continue
        regions.append(
            {
                "name": name,
                "range": (_um(rows["U"].min()), _um(rows["U"].max())),
                "median": _um(rows["U"].median()),
                "points": (len(rows), int(np.prod(GRID))),
                "extrapolated": int(rows["extrapolated"].sum()),
                "terms": {c.removeprefix("U_"): _um(rows[c].median()) for c in grid.columns if c.startswith("U_")},
                "beyond_max": _beyond_max(rows),
            }
        )
    b = budget.set_index("term")
    terms = [
        {"term": label, "u": _um(b.loc[key, "value"]), "source": str(b.loc[key, "source"])}
        for key, label in BUDGET_ROWS.items()
        if key in b.index
    ]
    scale = b.loc["tracker scale"] if "tracker scale" in b.index else None
    box = grid[grid["region"] == next(iter(REGIONS))]
    return {
        "figure": figure(F.uncertainty_map_figure(box), "fig-uncertainty"),
        "regions": regions,
        "terms": terms,
        "scale": None if scale is None else (f"{float(scale['value']) * 1e6:.1f}", str(scale["source"])),
        "noise": tuple(_um(b.loc[k, "value"]) for k in ("sigma_r", "sigma_t")) if "sigma_r" in b.index else None,
        "n_parameters": int(b.loc["parameters", "value"]) if "parameters" in b.index else None,
        "coverage": f"{COVERAGE:.0%}",
    }


def uncertainty_section(res: CampaignResults) -> Markup:
    """The uncertainty map, its terms and ranges, as HTML (empty without the uncertainty stage)."""
    return render("uncertainty.html.j2", uncertainty=uncertainty_data(res))
