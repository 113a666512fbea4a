"""The true robot executing a controller program: backlash, encoder noise, nest positions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.kinematics import Kinematics, forward, perp, with_backlash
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
    q_true : (n, 6) joint values actually reached (q1 with the backlash lag, then jitter).
    kin : forward kinematics of the true model at ``q_true``.
    """

    q_true: Array
    kin: Kinematics


def execute(scenario: Scenario, q_cmd: ArrayLike, rng: np.random.Generator, q1_start: float) -> Execution:
    """Run commanded poses ``q_cmd : (n, 6)``, in visiting order, on the true robot.

    ``q1_start`` is the commanded q1 the robot comes from (home q1, or P1's for an ISO path).
    The carriage lags per :func:`calib.kinematics.with_backlash` with the truth's ``b_q1``;
    then q1 and the encoders jitter (``q1_std``, ``encoder_std``).
    """
    q_cmd = np.round(np.atleast_2d(np.asarray(q_cmd, dtype=float)), LOG_DECIMALS)
    q = with_backlash(scenario.truth, q_cmd, float(np.round(q1_start, LOG_DECIMALS)))
    q[:, 0] += rng.normal(0.0, scenario.q1_std, len(q))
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
