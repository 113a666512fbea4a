"""The true robot executing a controller program: backlash, errors outside the model, encoder
noise, nest positions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.backlash import with_backlash
from calib.kinematics import Kinematics, forward, perp, to_world
from calib.plan.programs import LOG_DECIMALS  # the controller executes what it logs
from calib.simulate.nonideal import carriage_transform, carried_kinematics, carry, reached_joints
from calib.simulate.scenario import NestSpec, Scenario

Array = NDArray[np.float64]

#: link -> (proximal joint point, distal joint point) in FK point names, i = mechanism digit
LINK_ENDS = {"1": ("A", "B"), "2": ("B", "E"), "3": ("C", "D"), "4": ("D", "E")}


@dataclass(frozen=True)
class Execution:
    """The true robot's state for n commanded poses.

    Attributes
    ----------
    q_true : (n, 6) joint values actually reached (q1 with the backlash lag and the scale
        error, q2 … q6 with their cyclic errors, then jitter).
    kin_c : forward kinematics of the true geometric model at ``q_true``: where the points
        would be on a perfect guide (the carriage's frame; Φ_0 without errors outside the model).
    T_0_c : (n, 4, 4) the carriage's rigid displacement, ``p_0 = T_0_c p_c``
        (:func:`calib.simulate.nonideal.carriage_transform`); None for the identity, a robot
        without errors outside the model, whose points are then left untouched to the bit.
    """

    q_true: Array
    kin_c: Kinematics
    T_0_c: Array | None = None

    def carry(self, p_c: ArrayLike) -> Array:
        """Points on the carriage, ``(n, 3)`` or ``(n, k, 3)`` as the geometric model puts them, to Φ_0."""
        p = np.asarray(p_c, dtype=float)
        return p.copy() if self.T_0_c is None else carry(self.T_0_c, p)

    @property
    def kin(self) -> Kinematics:
        """Every point of the true robot where it really is, in Φ_0."""
        return self.kin_c if self.T_0_c is None else carried_kinematics(self.kin_c, self.T_0_c)

    @property
    def p_S(self) -> Array:
        """(n, 3) the tool SMR's true centre, Φ_0."""
        return self.carry(self.kin_c.p_S)

    def nest(self, nest: NestSpec) -> Array:
        """(n, 3) the true centre of the SMR in ``nest``, Φ_0."""
        return self.carry(nest_position(self.kin_c, nest))


def execute(scenario: Scenario, q_cmd: ArrayLike, rng: np.random.Generator, q1_start: float) -> Execution:
    """Run commanded poses ``q_cmd : (n, 6)``, in visiting order, on the true robot.

    ``q1_start`` is the commanded q1 the robot comes from (home q1, or P1's for an ISO path).
    The carriage lags per :func:`calib.backlash.with_backlash` with the truth's ``b_q1``;
    the errors outside the model (``scenario.outside``) scale q1 and add the revolute joints'
    cyclic errors; then q1 and the encoders jitter (``q1_std``, ``encoder_std``). The
    carriage's displacement is taken where it then really is, q1 + q̃1.
    """
    q_cmd = np.round(np.atleast_2d(np.asarray(q_cmd, dtype=float)), LOG_DECIMALS)
    q = with_backlash(scenario.truth, q_cmd, float(np.round(q1_start, LOG_DECIMALS)))
    if scenario.outside is not None:
        q = reached_joints(scenario.outside, scenario.truth, q)
    q[:, 0] += rng.normal(0.0, scenario.q1_std, len(q))
    q[:, 1:] += rng.normal(0.0, scenario.encoder_std, (len(q), 5))
    outside = scenario.outside
    T_0_c = None if outside is None else carriage_transform(outside, q[:, 0] + scenario.truth["dq1"])
    return Execution(q, forward(scenario.truth, q), T_0_c)


def true_smr_positions(
    scenario: Scenario, q_cmd: ArrayLike, rng: np.random.Generator, q1_start: float, noise: bool = True
) -> Array:
    """Where the tool SMR really is, (n, 3) in Φ_W, for a program ``q_cmd : (n, 6)`` in visiting order.

    As :func:`execute` (from ``q1_start``), without the tracker; ``noise=False`` also
    switches off the joints' jitter, so that only the truth (geometry, backlash, errors
    outside the model) moves the SMR.
    """
    if not noise:
        scenario = dataclasses.replace(scenario, encoder_std=0.0, q1_std=0.0)
    return to_world(scenario.truth, execute(scenario, q_cmd, rng, q1_start).p_S)


def nest_position(kin: Kinematics, nest: NestSpec) -> Array:
    """Centre of the SMR in ``nest`` for every pose of ``kin``, (n, 3), in ``kin``'s frame.

    ``kin`` must be the geometric model's (:attr:`Execution.kin_c`): the nest is placed in
    the mechanism's plane, normal to x_0; :meth:`Execution.nest` carries it to Φ_0.
    """
    i, j = nest.link[1], nest.link[2]
    start, end = LINK_ENDS[j]
    P, Q = kin.points[f"{start}{i}"], kin.points[f"{end}{i}"]
    e = Q - P
    e[:, 0] = 0.0  # the link direction lies in the mechanism's plane
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    return P + nest.s * e + nest.t * perp(e) + np.array([nest.dx, 0.0, 0.0])
