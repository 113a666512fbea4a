"""The sweeps' angles judged against their noise: a pose whose nests are not where its controller
log puts them on their circles stops the run.

A joint's map (:func:`calib.identify.error_maps.joint_map`) takes, pose by pose, the angle the
nests turned on their circles less the commanded travel. The circle fits do not use the
commanded angles, so nothing else sees a log that does not describe its shots: two poses
numbered the other way round in the tracker export, or a joint that did not reach its command.
Their deviation is degrees where the noise is a few mdeg, and without this check the map's
criterion quietly rejects a map, or fits one to them.

A pose is off when its angle's deviation from what the map leaves elsewhere is both

- beyond the outlier rule's quantile for one degree of freedom
  (:func:`calib.fit.robust.chi2_threshold`) in units of its session's robust scale
  (1.4826 · median absolute deviation, at least that of all the map's poses: the link sessions'
  poses are noisier than the sweep's), and
- a gross error at the nests (:data:`calib.fit.robust.GROSS_ERROR` or more along the circle of
  the largest one): a transmission error that the map's harmonics do not follow is a few
  hundredths of a millimetre there.

Either alone is not enough: the robust scale of a clean map comes out small enough that its
noise reaches 5.6 of it (the poses' jitter and the link sessions' heavier tails), and the
gross size alone would not be a judgement against the noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.fit.robust import GROSS_ERROR, MAD_TO_SIGMA, chi2_threshold

Array = NDArray[np.float64]

__all__ = ["SweepLogError", "check_pose_angles", "off_poses"]

#: poses listed in the message at most
LISTED = 5


class SweepLogError(ValueError):
    """A sweep or link session whose shots do not turn as its controller log says."""


def _scale(r: Array) -> float:
    return float(MAD_TO_SIGMA * np.median(np.abs(r - np.median(r))))


def off_poses(residual: Array, sessions: Sequence[str], radius: float) -> tuple[NDArray[np.bool_], Array]:
    """Which poses are off (module docstring), and each pose's deviation from its session's median.

    Parameters
    ----------
    residual : (n,)
        Each pose's angle less the commanded travel, less the map (deg).
    sessions : (n,)
        The session each pose belongs to (the sweep, or a link session joining it).
    radius : float
        The largest radius of the nests the angles are from (mm).

    Returns
    -------
    off : (n,) bool
    deviation : (n,) deg

    Examples
    --------
    >>> r = np.array([0.001, -0.002, 0.0, 0.001, -0.001, 2.0, -0.001, 0.002, 0.0, -2.0])
    >>> off, _ = off_poses(r, ["joints/m1_q2"] * 10, 300.0)
    >>> np.flatnonzero(off).tolist()
    [5, 9]
    """
    r = np.asarray(residual, dtype=float)
    codes = pd.factorize(pd.Series(list(sessions), dtype=object))[0]
    floor = _scale(r)
    deviation = np.zeros_like(r)
    z = np.zeros_like(r)
    for code in np.unique(codes):
        own = codes == code
        deviation[own] = r[own] - np.median(r[own])
        z[own] = np.abs(deviation[own]) / max(_scale(r[own]), floor, 1e-12)
    gross = np.radians(np.abs(deviation)) * radius >= GROSS_ERROR
    return (z > np.sqrt(chi2_threshold(1))) & gross, deviation


def check_pose_angles(
    residual: Array,
    sessions: Sequence[str],
    poses: Sequence[int],
    lines: Sequence[int],
    radius: float,
    sweep: str,
) -> None:
    """Stop on the poses :func:`off_poses` finds, naming each one's controller log line.

    ``poses`` and ``lines``: each pose's number and its line in ``<session>.robot.csv``;
    ``sweep``: the sweep session whose joint's map the angles are (``joints/m1_q2``).

    Raises
    ------
    SweepLogError
        When any pose is off.
    """
    pose, line = np.asarray(poses), np.asarray(lines)
    off, deviation = off_poses(residual, sessions, radius)
    if not off.any():
        return
    worst = np.flatnonzero(off)[np.argsort(-np.abs(deviation[off]))][:LISTED]
    listed = "; ".join(
        f"{sessions[i]}.robot.csv line {int(line[i])} (pose {int(pose[i])}): {deviation[i]:+.3f}°, "
        f"{np.radians(abs(deviation[i])) * radius:.2f} mm along the circle"
        for i in sorted(worst)
    )
    rest = float(np.max(np.abs(deviation[~off]))) if (~off).any() else float("nan")
    raise SweepLogError(
        f"{sweep}: at {int(off.sum())} of the {len(off)} poses of {', '.join(dict.fromkeys(sessions))} "
        "the nests are not where the controller log puts "
        f"them on their circles (their angle less the commanded travel; every other pose within "
        f"{rest:.3f}°): {listed}. Are the poses numbered alike in the tracker export and the "
        f"controller log, and did the joint reach each commanded angle?"
    )
