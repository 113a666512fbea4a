"""The tool SMR's shots of the end-effector sessions, in the order the robot visited them.

Each shot carries its commanded joints and the direction of the last q1 move (the backlash
law's s, each session starting from home), so that the end-effector fit
(:mod:`calib.identify.endeffector`) and its reports name every shot by file, line and pose.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.backlash import backlash_direction
from calib.campaign import pose_rows
from calib.model import JOINTS

__all__ = ["EndEffectorError", "ToolShots", "tool_shots"]

Array = NDArray[np.float64]


class EndEffectorError(ValueError):
    """Tool sessions that cannot determine groups 5 and 6."""


@dataclass(frozen=True)
class ToolShots:
    """The tool SMR's shots of every end-effector session, in visiting order per session.

    Attributes
    ----------
    session : (n,) session key of each shot.
    pose : (n,) pose number; line : (n,) line of the shot in its tracker file.
    q : (n, 6) commanded joints (q1 mm, q2 … q6 deg).
    s : (n,) direction of the last q1 move (:func:`calib.backlash.backlash_direction`),
        each session starting from home.
    p_L : (n, 3) shot positions in Φ_L (mm).
    """

    session: NDArray[np.object_]
    pose: NDArray[np.int64]
    line: NDArray[np.int64]
    q: Array
    s: Array
    p_L: Array

    def __len__(self) -> int:
        return len(self.pose)

    def subset(self, keep: NDArray[np.bool_]) -> ToolShots:
        return ToolShots(
            self.session[keep], self.pose[keep], self.line[keep], self.q[keep], self.s[keep], self.p_L[keep]
        )

    def where(self, k: int) -> str:
        """``tool/ee1.tracker.csv line 57 (pose 12)``: how a message names shot ``k``."""
        return f"{self.session[k]}.tracker.csv line {self.line[k]} (pose {self.pose[k]})"

    @property
    def labels(self) -> _ShotLabels:
        """Every shot's :meth:`where`, made only when a message needs one."""
        return _ShotLabels(self)


class _ShotLabels(Sequence[str]):
    """The shots' names for the kinematics' error messages, built on demand: the residual of
    a fit calls the kinematics hundreds of times and names a shot only when one fails."""

    def __init__(self, shots: ToolShots) -> None:
        self._shots = shots

    def __len__(self) -> int:
        return len(self._shots)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self._shots.where(i) for i in range(len(self._shots))[k]]
        return self._shots.where(int(k))


def _visiting_order(rows: pd.DataFrame) -> pd.DataFrame:
    """The poses in the order the robot visited them: the controller log's order."""
    key = "log_line" if "log_line" in rows.columns else "pose"
    return rows.sort_values([key, "line"], kind="stable")


def tool_shots(sessions: Mapping[str, pd.DataFrame], target: str, home_q1: float) -> ToolShots:
    """Collect the shots of ``target`` (targets.tool) from the ``tool`` session tables.

    Reference shots are left out; the backlash direction is taken per session, each one
    starting from ``home_q1``.
    """
    parts = []
    for key in sorted(sessions):
        rows = pose_rows(sessions[key])
        rows = _visiting_order(rows[rows["target"] == target])
        if rows.empty:
            raise EndEffectorError(f"{key}.tracker.csv: no shot of the tool SMR {target!r}")
        q = rows[list(JOINTS)].to_numpy(dtype=float)
        parts.append(
            (
                np.full(len(rows), key, dtype=object),
                rows["pose"].to_numpy(dtype=np.int64),
                rows["line"].to_numpy(dtype=np.int64),
                q,
                backlash_direction(q[:, 0], home_q1),
                rows[["x", "y", "z"]].to_numpy(dtype=float),
            )
        )
    if not parts:
        raise EndEffectorError("no tool/ session: groups 5 and 6 need an end-effector session")
    return ToolShots(*(np.concatenate([p[k] for p in parts]) for k in range(6)))
