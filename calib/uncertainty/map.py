"""The uncertainty map: U (95 %) of the SMR over a grid of the ISO box and of a volume around it.

Each grid point is reached by the calibrated inverse kinematics with the ISO path's wrist roll;
points the model cannot reach are left out. The guide's backlash enters through its
compensation, whose direction depends on the move into the point: the map gives the larger U
of the two directions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from calib.model import Model
from calib.uncertainty.budget import MAP_TERMS, TERMS, Budget, position_covariance_parts
from calib.uncertainty.propagation import box_grid, reachable
from calib.uncertainty.radius import coverage_radius

__all__ = ["MAP_COLUMNS", "REGIONS", "uncertainty_map"]

#: the map's two grids: the ISO box, and the volume ``scale`` times its size
REGIONS: Mapping[str, float] = {"ISO box": 1.0, "twice the ISO box": 2.0}
#: points of each grid along x_W, y_W, z_W
GRID = (9, 5, 5)
MAP_COLUMNS = ["region", "x", "y", "z", "U", "extrapolated", *(f"U_{t}" for t in MAP_TERMS)]


def uncertainty_map(model: Model, budget: Budget, iso: Mapping[str, Any], counts: Sequence[int] = GRID) -> pd.DataFrame:
    """One row per reachable grid point of each of :data:`REGIONS` (:data:`MAP_COLUMNS`; mm, Φ_W).

    ``iso``: ``centre``, ``half_size`` (mm) and ``gamma`` (deg) of the ISO box.
    """
    parts_out = []
    for region, scale in REGIONS.items():
        p_W = box_grid(iso["centre"], iso["half_size"], counts, scale)
        p_W, q = reachable(model, p_W, float(iso.get("gamma", 180.0)))
        if not len(q):
            continue
        both = [position_covariance_parts(budget, model, q, p_W, np.full(len(q), s)) for s in (1.0, -1.0)]
        U_both = np.stack([coverage_radius(sum(parts.values())) for parts in both])
        worse = np.argmax(U_both, axis=0)
        table = pd.DataFrame({"region": region, "x": p_W[:, 0], "y": p_W[:, 1], "z": p_W[:, 2]})
        table["U"] = U_both.max(axis=0)
        table["extrapolated"] = budget.extrapolated(p_W)
        for term, column in zip(TERMS, MAP_TERMS):
            own = np.stack([coverage_radius(parts[term]) for parts in both])
            table[f"U_{column}"] = own[worse, np.arange(len(q))]
        parts_out.append(table)
    if not parts_out:
        return pd.DataFrame(columns=MAP_COLUMNS)
    return pd.concat(parts_out, ignore_index=True)[MAP_COLUMNS]
