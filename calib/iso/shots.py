"""What an ISO run shows beside its metrics: its shots in Φ_W, the point each pose was
approached from, and the multi-directional pose accuracy variation vAP per point.

The ISO stage writes both (``iso/<model>.shots.parquet``, ``iso/<model>.directions.parquet``)
so that the report and the recording only read and draw them.

Examples
--------
>>> shots = pd.DataFrame({"session": "s", "pose": [1, 2, 3, 4], "point": ["P1", "P2", "P1", "P3"],
...                       "x": [0.0, 5.0, 0.003, 9.0], "y": 0.0, "z": 0.0})
>>> labelled = approach_labels(shots)
>>> list(labelled["approach"].fillna("-"))
['-', 'P1', 'P2', 'P1']
>>> d = directions(labelled, "nominal")
>>> float(d.loc[d["point"] == "P1", "vAP"].iloc[0]), int(d.loc[d["point"] == "P1", "directions"].iloc[0])
(0.0, 1)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from calib.identify.world import WorldFrame
from calib.iso.assess import iso_shots_world
from calib.iso.metrics import POINTS, XYZ, approach_labels, cluster_spread

__all__ = ["DIRECTION_COLUMNS", "SHOT_COLUMNS", "approach_labels", "directions", "iso_shots"]

#: the ``iso/<model>.shots.parquet`` columns: one row per pose, Φ_W, mm; ``model`` the ISO model
#: folder, ``approach`` the point of the session's previous pose (empty for its first)
SHOT_COLUMNS = (
    "model", "session", "pose", "line", "cycle", "point", "cmd_x", "cmd_y", "cmd_z", "x", "y", "z", "approach",
)  # fmt: skip
#: the ``iso/<model>.directions.parquet`` columns: per point, how many approach directions its
#: shots have and vAP (mm: the largest distance between two directions' barycentres; 0 with one
#: direction, NaN without a shot that has a predecessor)
DIRECTION_COLUMNS = ("model", "point", "directions", "vAP")


def iso_shots(world: WorldFrame, sessions: Mapping[str, pd.DataFrame], model: str) -> pd.DataFrame:
    """The pose rows of one model's ISO sessions in Φ_W, by session then pose, each with the
    point it was approached from (:data:`SHOT_COLUMNS`)."""
    labelled = approach_labels(iso_shots_world(world, sessions))
    labelled["approach"] = labelled["approach"].fillna("").astype(str)
    labelled.insert(0, "model", str(model))
    return labelled[list(SHOT_COLUMNS)].reset_index(drop=True)


def directions(shots: pd.DataFrame, model: str) -> pd.DataFrame:
    """vAP and the number of approach directions of every point P1 … P9 (:data:`DIRECTION_COLUMNS`).

    ``shots``: one model's shots with ``point``, ``approach`` (empty or NaN for a session's first
    pose) and ``x, y, z`` (mm, Φ_W), as :func:`iso_shots` writes them.
    """
    approach = shots["approach"].replace("", np.nan)
    rows = []
    for point in POINTS:
        mask = ((shots["point"] == point) & approach.notna()).to_numpy()
        if not mask.any():
            rows.append((model, point, 0, float("nan")))
            continue
        clusters = shots.loc[mask, XYZ].assign(approach=approach[mask].to_numpy())
        rows.append((model, point, int(clusters["approach"].nunique()), cluster_spread(clusters)))
    return pd.DataFrame(rows, columns=list(DIRECTION_COLUMNS)).astype({"directions": np.int64})
