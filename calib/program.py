"""Controller programs computed with a model: the ISO 9283 validation path."""

from __future__ import annotations

from typing import Any, Mapping

import pandas as pd

from calib.iso9283 import iso_targets
from calib.kinematics import inverse
from calib.model import JOINTS, Model

PROGRAM_COLUMNS = ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z", *JOINTS]


def iso_program(model: Model, iso_cfg: Mapping[str, Any]) -> pd.DataFrame:
    """The ISO path of ``iso_cfg`` (``calib.campaign.iso_settings``: lengths in mm) as a controller log.

    Returns
    -------
    DataFrame with ``pose, cycle, point, cmd_x, cmd_y, cmd_z, q1 … q6`` (mm, deg): the joint
    values that put the SMR on each commanded point according to ``model``, wrist at Rx(γ).
    """
    targets = iso_targets(dict(iso_cfg))
    labels = [f"{p} (cycle {c}, pose {n})" for n, c, p in targets[["pose", "cycle", "point"]].itertuples(index=False)]
    q = inverse(model, targets[["cmd_x", "cmd_y", "cmd_z"]].to_numpy(), float(iso_cfg.get("gamma", 180.0)), labels)
    out = targets[["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z"]].copy()
    out[list(JOINTS)] = q
    return out[PROGRAM_COLUMNS]
