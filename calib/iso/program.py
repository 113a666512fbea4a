"""Controller programs computed with a model: the ISO 9283 validation path, and any list of targets.

Both use the calibrated model's inverse kinematics and compensate the guide's backlash for
the order the poses are visited in (docs/MODEL.md): the command overshoots by b_q1/2 in the
direction of the move into each pose, so that the carriage comes to rest where the inverse
kinematics wants it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from calib.backlash import backlash_direction, compensate_backlash
from calib.iso.metrics import iso_targets
from calib.kinematics import inverse
from calib.model import JOINTS, Model

PROGRAM_COLUMNS = ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z", *JOINTS]
#: the ISO path starts with the robot at P1, so its first move is P1 → P9 (docs/MODEL.md)
START_POINT = "P1"


def iso_start_q1(program: pd.DataFrame) -> float:
    """The commanded q1 an ISO program starts from: that of its first P1 row (mm).

    The path starts at P1, so the backlash direction of the first pose comes from the move
    P1 → P9 (:func:`calib.backlash.backlash_direction`).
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


#: the columns of a program of targets (``medrue compensate``, docs/CAMPAIGN.md "Programs")
COMPENSATED_COLUMNS = ["pose", "cmd_x", "cmd_y", "cmd_z", *JOINTS]


@dataclass(frozen=True)
class TargetProgram:
    """A program of targets (:func:`target_program`).

    Attributes
    ----------
    table : ``pose, cmd_x, cmd_y, cmd_z, q1 … q6`` (mm, deg), q1 compensated for the backlash.
    s : (n,) the direction of the move into each pose (+1, −1), which the uncertainty needs.
    q_ik : (n, 6) the inverse kinematics' joints, before the compensation.
    """

    table: pd.DataFrame
    s: NDArray[np.float64]
    q_ik: NDArray[np.float64]


def target_program(
    model: Model, p_W: ArrayLike, gamma: ArrayLike, labels: Sequence[str], q1_start: float, pose: ArrayLike
) -> TargetProgram:
    """Commands that put the SMR on each target ``p_W : (n, 3)`` (Φ_W, mm), in the order given.

    Parameters
    ----------
    model : the calibrated model.
    p_W : (n, 3) targets; gamma : (n,) the wrist roll of each (deg).
    labels : (n,) how a message names each target (``TARGETS.csv line 5 (pose 3)``).
    q1_start : the commanded q1 the robot starts from (home's), for the first move's direction.
    pose : (n,) the targets' pose numbers, for the program.

    Raises
    ------
    calib.kinematics.UnreachableError
        Naming the first target (by its label) the model cannot reach.
    """
    p = np.atleast_2d(np.asarray(p_W, dtype=float))
    g = np.broadcast_to(np.asarray(gamma, dtype=float), (len(p),))
    q = np.empty((len(p), 6))
    for value in np.unique(g):  # the closed-form inverse is for one wrist roll at a time
        rows = np.flatnonzero(g == value)
        q[rows] = inverse(model, p[rows], float(value), [labels[int(k)] for k in rows])
    s = backlash_direction(q[:, 0], q1_start)
    q_ik = q.copy()
    if model["b_q1"] > 0:
        q[:, 0] = compensate_backlash(model, q[:, 0], q1_start)
    out = pd.DataFrame({"pose": np.asarray(pose, dtype=np.int64), "cmd_x": p[:, 0], "cmd_y": p[:, 1], "cmd_z": p[:, 2]})
    out[list(JOINTS)] = q
    return TargetProgram(out[COMPENSATED_COLUMNS], s, q_ik)
