"""What every stage shares: reading the artifacts back into calib's objects."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable

import pandas as pd

from calib import artifact

PathLike = str | os.PathLike[str]
log = logging.getLogger("calib.stages")


def _read_keyed(paths: Iterable[PathLike]) -> dict[str, pd.DataFrame]:
    """Ingested session tables by their session key (the ``session`` column)."""
    out = {}
    for path in paths:
        df = artifact.read_table(path)  # a session or ISO session table, by its provenance
        if df.empty:
            raise ValueError(f"{path}: empty session table")
        out[str(df["session"].iloc[0])] = df
    return dict(sorted(out.items()))


def _load_model(path: PathLike):
    from calib.model import load_model

    return load_model(path)


def _read_world(path: PathLike):
    from calib.identify import WorldFrame

    return WorldFrame.from_table(artifact.read_table(path, "world"))


def _read_joints(table: PathLike, estimates: PathLike):
    from calib.identify import JointPoints

    return JointPoints.from_tables(
        artifact.read_table(table, "joints"), artifact.read_table(estimates, "joint_estimates")
    )


def _read_stations(paths: Iterable[PathLike]):
    """Session key -> :class:`calib.identify.stations.Station`."""
    from calib.identify.stations import Station

    stations = [Station.from_table(artifact.read_table(p, "station")) for p in paths]
    return {st.session: st for st in stations}
