"""Controller programs computed with a model: the ISO 9283 validation path."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from calib.iso9283 import iso_targets
from calib.kinematics import compensate_backlash, inverse
from calib.model import JOINTS, Model

PROGRAM_COLUMNS = ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z", *JOINTS]
#: the ISO path starts with the robot at P1, so its first move is P1 → P9 (docs/MODEL.md)
START_POINT = "P1"


def iso_start_q1(program: pd.DataFrame) -> float:
    """The commanded q1 an ISO program starts from: that of its first P1 row (mm).

    The path starts at P1, so the backlash direction of the first pose comes from the move
    P1 → P9 (:func:`calib.kinematics.backlash_direction`).
    """
    start = program.loc[program["point"] == START_POINT, "q1"]
    if start.empty:
        raise ValueError(f"ISO program has no {START_POINT} row to start from")
    return float(start.iloc[0])


def iso_program(model: Model, iso_cfg: Mapping[str, Any]) -> pd.DataFrame:
    """The ISO path of ``iso_cfg`` (``calib.campaign.iso_settings``: lengths in mm) as a controller log.

    The joints put the SMR on each commanded point according to ``model``, wrist at Rx(γ);
    when the model has a backlash (b_q1 > 0), q1 is then compensated for it: the command
    overshoots by b_q1/2 in the direction of the move into each pose, so that the carriage
    comes to rest where the inverse kinematics wants it.

    Returns
    -------
    DataFrame with ``pose, cycle, point, cmd_x, cmd_y, cmd_z, q1 … q6`` (mm, deg).
    """
    targets = iso_targets(dict(iso_cfg))
    labels = [f"{p} (cycle {c}, pose {n})" for n, c, p in targets[["pose", "cycle", "point"]].itertuples(index=False)]
    q = inverse(model, targets[["cmd_x", "cmd_y", "cmd_z"]].to_numpy(), float(iso_cfg.get("gamma", 180.0)), labels)
    out = targets[["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z"]].copy()
    out[list(JOINTS)] = q
    if model["b_q1"] > 0:
        out["q1"] = compensate_backlash(model, out["q1"].to_numpy(dtype=float), iso_start_q1(out))
    return out[PROGRAM_COLUMNS]
