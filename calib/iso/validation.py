"""The hold-out check: validation sessions (``validate/<name>``) against the U the budget predicts.

A validation session is a program of ``medrue compensate`` (random targets over the working
volume, the calibrated model) run by the robot, with the tool SMR shot at every pose; it is
never used in the fit. Per pose: the measured SMR centre (Φ_W) against its target. The error is
measured by the tracker, so it is judged against the program's U with the measurement's own
uncertainty added: the shot's noise, the world frame's and the session's registration
(``U_check``: the radius holding the *measured* error with 95 % probability). A run whose
commanded joints are not those the current calibrated model gives its targets validated another
model (``current`` False): its poses are shown, not counted.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from calib.campaign import pose_rows
from calib.identify.stations import Station
from calib.identify.world import WorldFrame
from calib.iso.assess import frame_covariance
from calib.iso.program import target_program
from calib.kinematics import UnreachableError, forward
from calib.model import JOINTS, Model
from calib.rotations import apply
from calib.uncertainty.budget import Budget, position_covariance_parts
from calib.uncertainty.radius import coverage_radius

__all__ = ["VALIDATION_COLUMNS", "validate_runs", "wrist_roll"]

#: the columns of ``results/<c>/validation.parquet``
VALIDATION_COLUMNS = (
    "session", "pose", "line", "cmd_x", "cmd_y", "cmd_z", "x", "y", "z",
    "error", "U", "U_check", "within", "extrapolated", "current",
)  # fmt: skip
#: logged joints further than this from the current program's (mm, deg): another program. A
#: program's targets are written to 0.1 µm (calib.iso.compensate), which moves the joints the current
#: model gives them by up to ~5e-5; another model's program differs by far more (µm to mm)
PROGRAM_TOLERANCE = 2e-4


def wrist_roll(model: Model, q: np.ndarray) -> np.ndarray:
    """γ (deg) of the wrist at joints ``q : (n, 6)``: the inverse kinematics' roll of a program made for ``model``."""
    kin = forward(model, q)
    return np.asarray(np.degrees(np.arctan2(kin.R_0w[:, 2, 1], kin.R_0w[:, 1, 1])) % 360.0, dtype=np.float64)


def _one(
    key: str, run: pd.DataFrame, world: WorldFrame, station: Station | None, model: Model, budget: Budget
) -> pd.DataFrame:
    rows = pose_rows(run).sort_values(["log_line", "line"], kind="stable").drop_duplicates("pose")
    p_L = rows[["x", "y", "z"]].to_numpy(dtype=float)
    p_W = apply(world.T_W_L, p_L)
    cmd = rows[["cmd_x", "cmd_y", "cmd_z"]].to_numpy(dtype=float)
    logged = rows[list(JOINTS)].to_numpy(dtype=float)
    home = float(model.home["q1"])
    pose = rows["pose"].to_numpy(dtype=np.int64)
    current = True
    try:
        gamma = wrist_roll(model, logged)
        made = target_program(model, cmd, gamma, [f"{key} pose {p}" for p in pose], home, pose)
        q, s = made.q_ik, made.s
        again = made.table[list(JOINTS)].to_numpy(dtype=float)
        current = bool(np.nanmax(np.abs(again - logged)) <= PROGRAM_TOLERANCE)
    except UnreachableError:
        # the current model cannot reach a target of the run: a program of another model
        current = False
        q, s = logged, np.ones(len(logged))
    parts = position_covariance_parts(budget, model, q, cmd, s)
    C = sum(parts.values())
    U = coverage_radius(C)
    frame = frame_covariance(world, [station] if station is not None else [])
    U_check = coverage_radius(C + budget.noise + frame(p_W))
    error = np.linalg.norm(p_W - cmd, axis=1)
    return pd.DataFrame(
        {
            "session": key,
            "pose": pose,
            "line": rows["line"].to_numpy(dtype=np.int64),
            "cmd_x": cmd[:, 0],
            "cmd_y": cmd[:, 1],
            "cmd_z": cmd[:, 2],
            "x": p_W[:, 0],
            "y": p_W[:, 1],
            "z": p_W[:, 2],
            "error": error,
            "U": U,
            "U_check": U_check,
            "within": error <= U_check,
            "extrapolated": budget.extrapolated(cmd),
            "current": current,
        }
    )


def validate_runs(
    world: WorldFrame,
    runs: Mapping[str, pd.DataFrame],
    stations: Mapping[str, Station],
    model: Model,
    budget: Budget,
) -> pd.DataFrame:
    """One row per pose of every validation session (:data:`VALIDATION_COLUMNS`; mm, Φ_W).

    ``runs``: session key -> its ingested table (shots registered to the frame of world/nests);
    ``model``, ``budget``: the current calibrated model and its uncertainty budget.
    """
    parts = [_one(key, run, world, stations.get(key), model, budget) for key, run in sorted(runs.items())]
    if not parts:
        return pd.DataFrame(columns=list(VALIDATION_COLUMNS))
    return pd.concat(parts, ignore_index=True)[list(VALIDATION_COLUMNS)]
