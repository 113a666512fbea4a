"""ISO 9283 assessment of measured ISO sessions, in the world frame."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import pose_rows
from calib.identify.stations import Station
from calib.identify.world import WorldFrame
from calib.iso.metrics import iso_metrics
from calib.rotations import apply, invert

Array = NDArray[np.float64]


def iso_shots_world(world: WorldFrame, sessions: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """ISO sessions' shots with x, y, z carried from Φ_L to Φ_W (one table, all sessions)."""
    if not sessions:
        raise ValueError("no ISO sessions to assess")
    df = pd.concat([pose_rows(s).assign(session=k) for k, s in sessions.items()], ignore_index=True)
    xyz = apply(world.T_W_L, df[["x", "y", "z"]].to_numpy(dtype=float))
    return df.assign(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2])


def frame_covariance(world: WorldFrame, stations: Sequence[Station] = ()) -> Callable[[Array], Array]:
    """``p_W (m, 3) -> (m, 3, 3)``: what the world frame's uncertainty (its T_W_L part) and the
    sessions' registrations (their mean) put into a point measured at ``p_W`` (Φ_W, mm²)."""
    from calib.iso.uncertainty import skew

    C_world = np.asarray(world.cov, dtype=float)[6:12, 6:12]
    T_L_W = invert(world.T_W_L)
    R_W_L = np.asarray(world.T_W_L, dtype=float)[:3, :3]
    moved = [st for st in stations if np.any(st.cov)]

    def cov(p_W: Array) -> Array:
        p = np.atleast_2d(np.asarray(p_W, dtype=float))
        J = np.concatenate([np.broadcast_to(np.eye(3), (len(p), 3, 3)), -skew(p)], axis=2)
        C = np.einsum("nik,kl,njl->nij", J, C_world, J)
        if moved:
            p_L = apply(T_L_W, p)
            parts = []
            for st in moved:
                J_L = np.concatenate(
                    [np.broadcast_to(np.eye(3), (len(p), 3, 3)), -skew(p_L - st.T_L0_Ls[:3, 3])], axis=2
                )
                J_W = np.einsum("ij,njk->nik", R_W_L, J_L)
                parts.append(np.einsum("nik,kl,njl->nij", J_W, np.asarray(st.cov, dtype=float), J_W))
            C = C + np.mean(parts, axis=0)
        return np.asarray(C, dtype=np.float64)

    return cov


def assess(
    world: WorldFrame,
    sessions: Mapping[str, pd.DataFrame],
    model: str,
    stations: Mapping[str, Station] | None = None,
    mpe: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Per-point APA, RP, RPA (docs/CAMPAIGN.md's ``iso/<model>.parquet``) of one model's ISO sessions.

    With their ``U_APA, U_RPA, U_RP`` (k = 2, :mod:`calib.iso.uncertainty`): from the shots, the
    tracker's MPE at each point (``mpe``: ±(a + b·d), a in mm, b per mm; None: the default's),
    the world frame's uncertainty and, with ``stations`` (session -> its registration), the
    sessions'.
    """
    from calib.iso.uncertainty import UNCERTAINTY_COLUMNS, iso_uncertainty
    from calib.limits import tracker_mpe

    shots = iso_shots_world(world, sessions)
    metrics = iso_metrics(shots, model)
    if mpe is None:
        mpe = tracker_mpe(None)[:2]

    stations = dict(stations or {})
    trackers = {k: apply(world.T_W_L, st.T_L0_Ls[:3, 3][None])[0] for k, st in stations.items()}
    for k in sessions:
        trackers.setdefault(k, apply(world.T_W_L, np.zeros((1, 3)))[0])
    frame = frame_covariance(world, [stations[k] for k in sessions if k in stations])
    U = iso_uncertainty(shots, frame, np.asarray(world.cov, dtype=float)[9:12, 9:12], trackers, mpe)
    return metrics.merge(U, on="point", how="left")[[*metrics.columns, *UNCERTAINTY_COLUMNS]]


def summary(metrics: pd.DataFrame) -> dict[str, float]:
    """The figures a person quotes: max APA, max RP, max RPA (mm)."""
    return {
        "max_APA": float(metrics["APA"].max()),
        "max_RP": float(metrics["RP"].max()),
        "max_RPA": float(np.nanmax(metrics["RPA"].to_numpy(dtype=float))),
    }
