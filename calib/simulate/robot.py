"""The true robot executing a controller program: backlash, encoder noise, nest positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.kinematics import Kinematics, forward, perp
from calib.simulate.scenario import NestSpec, Scenario

Array = NDArray[np.float64]

#: decimals of the controller log; the controller executes what it logs
LOG_DECIMALS = 6
#: link -> (proximal joint point, distal joint point) in FK point names, i = mechanism digit
LINK_ENDS = {"1": ("A", "B"), "2": ("B", "E"), "3": ("C", "D"), "4": ("D", "E")}


@dataclass(frozen=True)
class Execution:
    """The true robot's state for n commanded poses.

    Attributes
    ----------
    q_true : (n, 6) joint values actually reached (commanded + jitter, q1 with the backlash lag).
    kin : forward kinematics of the true model at ``q_true``.
    """

    q_true: Array
    kin: Kinematics


def carriage_lag(q1: ArrayLike, backlash: float, start_direction: float = 1.0) -> Array:
    """Carriage position error (mm) per pose: it lags by half the backlash behind its last motion.

    ``q1 : (n,)`` commanded positions in pose order; each program starts as if the carriage
    had last moved in +x (it homes from below).
    """
    q1 = np.asarray(q1, dtype=float)
    step = np.sign(np.diff(q1, prepend=q1[:1]))
    step[0] = start_direction
    # carry the last non-zero direction forward over poses where q1 does not move
    idx = np.maximum.accumulate(np.where(step != 0, np.arange(len(step)), 0))
    return -0.5 * backlash * step[idx]


def execute(scenario: Scenario, q_cmd: ArrayLike, rng: np.random.Generator) -> Execution:
    """Run commanded poses ``q_cmd : (n, 6)`` on the true robot."""
    q_cmd = np.round(np.atleast_2d(np.asarray(q_cmd, dtype=float)), LOG_DECIMALS)
    q = q_cmd.copy()
    q[:, 0] += carriage_lag(q_cmd[:, 0], scenario.backlash) + rng.normal(0.0, scenario.q1_std, len(q))
    q[:, 1:] += rng.normal(0.0, scenario.encoder_std, (len(q), 5))
    return Execution(q, forward(scenario.truth, q))


def nest_position(kin: Kinematics, nest: NestSpec) -> Array:
    """Centre of the SMR in ``nest`` for every pose of ``kin``, (n, 3) in Φ_0."""
    i, j = nest.link[1], nest.link[2]
    start, end = LINK_ENDS[j]
    P, Q = kin.points[f"{start}{i}"], kin.points[f"{end}{i}"]
    e = Q - P
    e[:, 0] = 0.0  # the link direction lies in the mechanism's plane
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return P + nest.s * e + nest.t * perp(e) + np.array([nest.dx, 0.0, 0.0])
