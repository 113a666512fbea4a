"""The guide's backlash (docs/MODEL.md, "Backlash"): where the carriage is against its command.

The carriage lags its command by half the lost motion ``b_q1``, in the direction of the last
non-zero move of q1; a program compensates by commanding that much further. Batched over the
poses of a program, in the order they are visited.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.model import Model

__all__ = ["backlash_direction", "backlash_lag", "carriage_q1", "compensate_backlash", "with_backlash"]

Array = NDArray[np.float64]


def backlash_direction(q1_cmd: ArrayLike, q1_start: float, initial: float = 1.0) -> Array:
    """Sign s of the last non-zero change of the commanded q1 at each pose (docs/MODEL.md).

    Parameters
    ----------
    q1_cmd : (n,) commanded q1 in the order the poses are visited (mm).
    q1_start : the commanded q1 the sequence starts from (home for a tool session, P1 for
        an ISO path), so that the first pose's move is ``q1_cmd[0] − q1_start``.
    initial : the direction taken for poses reached before q1 has moved at all. The carriage
        homes from below, so the project takes +1.

    Returns
    -------
    s : (n,) of +1.0 or −1.0.

    Examples
    --------
    >>> backlash_direction([10.0, 10.0, 5.0, 5.0, 8.0], 0.0).tolist()
    [1.0, 1.0, -1.0, -1.0, 1.0]
    """
    q1 = np.asarray(q1_cmd, dtype=float).ravel()
    step = np.sign(np.diff(q1, prepend=float(q1_start)))
    moved = step != 0
    # index of the last pose (so far) whose move was non-zero; −1 before the first one
    last = np.maximum.accumulate(np.where(moved, np.arange(len(q1)), -1))
    return np.where(last >= 0, step[np.maximum(last, 0)], float(np.sign(initial) or 1.0))


def backlash_lag(backlash: ArrayLike, s: ArrayLike) -> Array:
    """Where the carriage is against its command: ``−s·b_q1/2`` (mm), ``s`` from :func:`backlash_direction`."""
    return -0.5 * np.asarray(backlash, dtype=float) * np.asarray(s, dtype=float)


def carriage_q1(model: Model, q1_cmd: ArrayLike, q1_start: float) -> Array:
    """The q1 the guide really reaches, without the offset: ``q1_cmd − s·b_q1/2`` (mm).

    The carriage lags its command by half the lost motion, in the direction of the last move
    (:func:`backlash_direction`); :func:`calib.kinematics.forward` then adds q̃1 as for any q1.
    """
    q1 = np.asarray(q1_cmd, dtype=float).ravel()
    return q1 + backlash_lag(model["b_q1"], backlash_direction(q1, q1_start))


def with_backlash(model: Model, q: ArrayLike, q1_start: float) -> Array:
    """Commanded joints ``q : (n, 6)`` in visiting order with q1 replaced by :func:`carriage_q1`."""
    q = np.array(np.atleast_2d(q), dtype=float)
    q[:, 0] = carriage_q1(model, q[:, 0], q1_start)
    return q


def compensate_backlash(model: Model, q1_target: ArrayLike, q1_start: float) -> Array:
    """Commands that put the carriage on ``q1_target : (n,)``: ``q1_IK + s·b_q1/2`` (docs/MODEL.md).

    ``s`` is the direction of the move into each pose, from the targets themselves (the
    compensation is smaller than any move between distinct poses).
    """
    q1 = np.asarray(q1_target, dtype=float).ravel()
    return q1 - backlash_lag(model["b_q1"], backlash_direction(q1, q1_start))
