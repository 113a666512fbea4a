"""The predicted position uncertainty of the SMR after calibration (``uncertainty.html.j2``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from markupsafe import Markup

from calib.campaign import iso_settings
from calib.identify.endeffector import COV_NAMES
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import COVERAGE_K, figure, render
from calib.uncertainty import parameter_covariance, uncertainty_map

#: the uncertainty map: the grid over the ISO box (x, y, z points), and the volume around it
#: (× the box's half sizes) that stands for the working volume the validation does not visit
UNCERTAINTY_GRID = (9, 5, 5)
UNCERTAINTY_VOLUME_SCALE = 2.0


def uncertainty_data(res: CampaignResults) -> dict[str, Any] | None:
    """What ``uncertainty.html.j2`` shows: U (k = 2) of the SMR over the ISO box and a volume
    twice its size, from the end-effector fit's joint parameter covariance; None without one."""
    table = res.endeffector.get("parameters")
    iso = iso_settings(res.config)
    if table is None or "cov" not in table.columns or res.calibrated is None or iso is None:
        return None
    names, cov = parameter_covariance(table, COV_NAMES)
    if not names:
        return None
    box = uncertainty_map(res.calibrated, names, cov, iso, counts=UNCERTAINTY_GRID)
    wide = uncertainty_map(res.calibrated, names, cov, iso, scale=UNCERTAINTY_VOLUME_SCALE, counts=UNCERTAINTY_GRID)
    um = lambda v: f"{1000.0 * float(v):.1f}"  # noqa: E731
    return {
        "figure": figure(F.uncertainty_map_figure(box), "fig-uncertainty"),
        "box_range": (um(box["U"].min()), um(box["U"].max())),
        "wide_range": (um(wide["U"].min()), um(wide["U"].max())) if len(wide) else None,
        "wide_points": (len(wide), int(np.prod(UNCERTAINTY_GRID))),
        "scale": f"{UNCERTAINTY_VOLUME_SCALE:g}",
        "n_parameters": len(names),
        "k": COVERAGE_K,
        "b_q1_half": um(0.5 * float(res.parameters.set_index("parameter").loc["b_q1", "std"]))
        if res.parameters is not None and "b_q1" in set(res.parameters["parameter"])
        else None,
    }


def uncertainty_section(res: CampaignResults) -> Markup:
    """The uncertainty map and its ranges, as HTML (empty without the joint covariance)."""
    return render("uncertainty.html.j2", uncertainty=uncertainty_data(res))
