"""The ISO stage's shots and directions tables (calib.iso.shots), on hand-made runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from calib.iso.metrics import vap_p1
from calib.iso.shots import DIRECTION_COLUMNS, approach_labels, directions


def _run(points: list[str], x: list[float], session: str = "s01") -> pd.DataFrame:
    n = len(points)
    return pd.DataFrame({"session": session, "pose": np.arange(1, n + 1), "point": points, "x": x, "y": 0.0, "z": 0.0})


def test_approach_is_the_previous_pose_of_the_same_session() -> None:
    df = pd.concat([_run(["P1", "P2", "P1"], [0.0, 1.0, 0.0]), _run(["P3", "P1"], [2.0, 0.0], "s02")])
    labelled = approach_labels(df.iloc[::-1])  # any row order: sorted by session then pose
    assert list(labelled["session"]) == ["s01"] * 3 + ["s02"] * 2
    assert list(labelled["approach"].fillna("-")) == ["-", "P1", "P2", "-", "P3"]


@pytest.mark.parametrize(
    ("points", "x", "p1_directions", "p1_vap"),
    [
        # P1 from P2 at x 0.000, 0.002 (mean 0.001) and from P3 at x 0.006: 0.005 apart
        (["P2", "P1", "P2", "P1", "P3", "P1"], [5.0, 0.0, 5.0, 0.002, 9.0, 0.006], 2, 0.005),
        # one direction only: vAP 0
        (["P2", "P1", "P2", "P1"], [5.0, 0.0, 5.0, 0.004], 1, 0.0),
    ],
)
def test_vap_per_point_by_hand(points, x, p1_directions, p1_vap) -> None:
    shots = approach_labels(_run(points, x)).assign(approach=lambda d: d["approach"].fillna(""))
    table = directions(shots, "nominal").set_index("point")
    assert list(directions(shots, "nominal").columns) == list(DIRECTION_COLUMNS)
    assert table.loc["P1", "directions"] == p1_directions
    assert table.loc["P1", "vAP"] == pytest.approx(p1_vap, abs=1e-12)
    assert table.loc["P1", "vAP"] == pytest.approx(vap_p1(_run(points, x)), abs=1e-15)
    # P2 is first shot of the session, then approached from P1: one direction
    assert table.loc["P2", "directions"] == 1 and table.loc["P2", "vAP"] == 0.0
    # a point never shot, and one whose only shot has no predecessor: no vAP
    assert table.loc["P9", "directions"] == 0 and np.isnan(table.loc["P9", "vAP"])


def test_a_point_only_shot_first_has_no_vap() -> None:
    table = directions(approach_labels(_run(["P4", "P1"], [1.0, 0.0])).fillna({"approach": ""}), "m")
    row = table.set_index("point").loc["P4"]
    assert row["directions"] == 0 and np.isnan(row["vAP"])
    assert set(table["model"]) == {"m"} and list(table["point"]) == [f"P{i}" for i in range(1, 10)]
