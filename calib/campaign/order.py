"""A controller log's rows in the order the robot visited the poses, judged by the tracker's times.

The order of a log's rows is the order the robot ran the poses (docs/CAMPAIGN.md): the guide's
and the tool sessions' backlash is identified from it, and a hold-out run's program is made again
in it (:data:`ORDERED_KINDS`).
A log sorted or merged after the run keeps every pose and loses that order, silently. When the
tracker export has a time for every shot at a robot pose, each pose's first shot tells when it
was visited. The poses that keep their place are the longest run of log rows whose times go
forward (not necessarily adjacent rows: the longest increasing subsequence); the others are out
of the visiting order. More than :data:`MAX_OUT_OF_ORDER` of the poses out of order (and at least
two) is a log that is not in the visiting order: a log sorted by ISO point has nine of ten of its
poses out of order, a shuffled one nearly all. A pose shot again at the end (a beam break
re-shot) is one pose out of order, which is allowed.
"""

from __future__ import annotations

import bisect
import datetime as dt

import numpy as np
import pandas as pd

from calib.campaign.errors import _Problems

__all__ = ["MAX_OUT_OF_ORDER", "MIN_POSES", "ORDERED_KINDS", "check_visiting_order", "in_order"]

#: the session kinds whose rows' order is read: the guide's and the tool sessions' backlash goes by
#: each pose's last move, and a hold-out run's program is made again in its order to tell whether
#: it is the current model's. (The ISO assessment pairs points by pose number, and a sweep or a link
#: session does not depend on the order at all: a log of theirs sorted after the run loses nothing.)
ORDERED_KINDS = ("guide", "tool", "validate")

#: the share of a log's poses that may be out of the order their shots were taken in
MAX_OUT_OF_ORDER = 0.1
#: poses a log needs before its order is judged
MIN_POSES = 10


def _seconds(text: str) -> float:
    """An ISO 8601 time as seconds (a time without a zone is taken as UTC)."""
    t = dt.datetime.fromisoformat(text)
    return (t if t.tzinfo else t.replace(tzinfo=dt.UTC)).timestamp()


def in_order(t: np.ndarray) -> np.ndarray:
    """``(n,)`` bool: the elements of the longest non-decreasing subsequence of ``t`` (the
    earliest such one), by patience sorting.

    >>> in_order(np.array([1.0, 2.0, 9.0, 3.0, 4.0])).tolist()
    [True, True, False, True, True]
    """
    tails: list[float] = []  # the smallest last value of a run of each length
    ends: list[int] = []  # its index
    before = np.full(len(t), -1)
    for i, value in enumerate(t):
        k = bisect.bisect_right(tails, value)
        before[i] = ends[k - 1] if k else -1
        if k == len(tails):
            tails.append(value)
            ends.append(i)
        else:
            tails[k], ends[k] = value, i
    keep = np.zeros(len(t), dtype=bool)
    i = ends[-1] if ends else -1
    while i >= 0:
        keep[i] = True
        i = before[i]
    return keep


def check_visiting_order(log_name: str, tracker_name: str, shots: pd.DataFrame, problems: _Problems) -> None:
    """Add a problem when ``shots`` (a session's shots at robot poses, joined to their log:
    ``pose``, ``log_line``, ``time``) say that the log's rows are not the visiting order.

    Nothing is judged without a time for every shot, or with fewer than :data:`MIN_POSES` poses.
    """
    times = shots["time"].astype(str)
    if not len(shots) or (times == "").any():
        return
    try:
        seconds = np.array([_seconds(t) for t in times], dtype=float)
    except ValueError:  # (the reader has named a time that is not ISO 8601 already)
        return
    poses = (
        shots.assign(t=seconds)
        .groupby("pose", sort=False)
        .agg(t=("t", "min"), log_line=("log_line", "first"))
        .sort_values("log_line")
    )
    if len(poses) < MIN_POSES:
        return
    keep = in_order(poses["t"].to_numpy())
    out = np.flatnonzero(~keep)
    if len(out) < 2 or len(out) <= MAX_OUT_OF_ORDER * len(poses):
        return
    k = int(out[0])
    problems.add(
        log_name,
        int(poses["log_line"].iloc[k]),
        f"the rows are not in the order the poses were shot: by the tracker's times ({tracker_name}), "
        f"{len(out)} of {len(poses)} poses are out of it, the first here (pose {int(poses.index[k])}). Was the log "
        "sorted or merged after the run? Its rows must stay in the order the robot visited the poses",
    )
