"""ISO 9283 assessment of measured ISO sessions, in the world frame."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from calib.campaign import pose_rows
from calib.identify.world import WorldFrame
from calib.iso.metrics import iso_metrics
from calib.rotations import apply


def iso_shots_world(world: WorldFrame, sessions: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """ISO sessions' shots with x, y, z carried from Φ_L to Φ_W (one table, all sessions)."""
    if not sessions:
        raise ValueError("no ISO sessions to assess")
    df = pd.concat([pose_rows(s).assign(session=k) for k, s in sessions.items()], ignore_index=True)
    xyz = apply(world.T_W_L, df[["x", "y", "z"]].to_numpy(dtype=float))
    return df.assign(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])


def assess(world: WorldFrame, sessions: Mapping[str, pd.DataFrame], model: str) -> pd.DataFrame:
    """Per-point APA, RP, RPA (docs/CAMPAIGN.md's ``iso/<model>.parquet``) of one model's ISO sessions."""
    return iso_metrics(iso_shots_world(world, sessions), model)


def summary(metrics: pd.DataFrame) -> dict[str, float]:
    """The figures a person quotes: max APA, max RP, max RPA (mm)."""
    return {
        "max_APA": float(metrics["APA"].max()),
        "max_RP": float(metrics["RP"].max()),
        "max_RPA": float(np.nanmax(metrics["RPA"].to_numpy(dtype=float))),
    }
