"""The end-effector poses chosen for their information: an I-optimal design.

Each tool shot adds ``J_iᵀ J_i / σ²`` to the information about groups 1–6, ``J_i = ∂p_W/∂θ``
(3, p) at its pose; the direct sessions bring a prior on groups 1–4, their joint covariance (its correlations
matter: the world frame and the joint points are estimated together, and a diagonal prior
would put the SMR's uncertainty at a third of what the fit reports). What the design
minimises is the I-criterion: the mean, over a grid of the ISO box and both approach
directions of q1, of ``tr(J_g C Jᵀ_g)``, the SMR's variance there, ``C`` the inverse of the
information. The poses are picked one at a time from a large set of assemblable candidates
(greedy, by the rank-3 update of C, which is exact), in visiting order: the backlash column
of a candidate depends on the move into it from the pose before (:func:`calib.backlash`), so
the order is part of the design.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.backlash import backlash_direction
from calib.identify.tool_names import DIRECT_NAMES, FREE
from calib.model import Model
from calib.plan.programs import ToolPoses
from calib.uncertainty.propagation import box_grid, position_covariance, reachable, smr_jacobian
from calib.uncertainty.radius import coverage_radius

__all__ = [
    "DESIGN_NAMES",
    "Design",
    "box_covariances",
    "box_information",
    "design_covariance",
    "i_criterion",
    "predicted_u",
    "prior_information",
    "select_poses",
]

Array = NDArray[np.float64]

#: what the end-effector fit estimates: groups 1–4 (refined, with their direct prior) and the
#: free parameters of groups 5 and 6, the backlash among them
DESIGN_NAMES: tuple[str, ...] = (*DIRECT_NAMES, *FREE)
#: the prior standard deviation of a parameter the direct sessions do not measure (mm or deg):
#: large enough to add no information, small enough to keep C finite before the first shots
VAGUE = 100.0
#: the wrist rolls around the ISO path's the design weighs (deg): programs of targets
#: (``medrue compensate``) may take another roll than the path's
GAMMA_SPREAD = (-40.0, -20.0, 0.0, 20.0, 40.0)
#: no approach direction of q1 may take more than this share of the selected poses
MAX_SHARE = 0.6


@dataclass(frozen=True)
class Design:
    """Tool poses in visiting order and what they are predicted to give.

    Attributes
    ----------
    poses : the selected poses (:class:`~calib.plan.programs.ToolPoses`), in visiting order.
    s : (n,) the direction of the move of q1 into each pose (+1, −1).
    cov : (p, p) the predicted covariance over :data:`DESIGN_NAMES` (linear, mm and deg).
    criterion : (n,) the I-criterion (mm²) after each pose: how it fell as poses were added.
    """

    poses: ToolPoses
    s: Array
    cov: Array
    criterion: Array


def prior_information(direct_cov: ArrayLike, names: Sequence[str] = DESIGN_NAMES) -> Array:
    """``(p, p)`` information of the direct sessions: the inverse of groups 1–4's joint covariance
    ``direct_cov`` (over :data:`DIRECT_NAMES`, mm and deg), which opens ``names``, and ``1/VAGUE²``
    for the others.

    >>> prior_information(np.diag([1e-4, 4e-6]), ("x_W", "y_W", "b_q1")).diagonal().round(4).tolist()
    [10000.0, 250000.0, 0.0001]
    """
    C = np.asarray(direct_cov, dtype=float)
    k = len(C)
    info = np.diag(np.full(len(names), 1.0 / VAGUE**2))
    info[:k, :k] = np.linalg.inv(0.5 * (C + C.T))
    return info


def box_information(model: Model, iso: Mapping[str, Any], names: Sequence[str] = DESIGN_NAMES) -> Array:
    """``A : (p, p)``, the mean of ``J_gᵀ J_g`` over the ISO box's grid, both approach directions
    and the wrist rolls of :data:`GAMMA_SPREAD` around the ISO path's,
    so that ``tr(A C)`` is the SMR's mean variance over the box (mm²).

    ``iso``: ``centre``, ``half_size`` (mm), ``gamma`` (deg), as campaign.yaml's.
    """
    grid = box_grid(iso["centre"], iso["half_size"])
    gamma = float(iso.get("gamma", 180.0))
    q = np.concatenate([reachable(model, grid, gamma + dg)[1] for dg in GAMMA_SPREAD])
    if not len(q):
        raise ValueError(f"the model reaches no point of the ISO box around {list(iso['centre'])}")
    J = np.concatenate([smr_jacobian(model, names, q, s=np.full(len(q), s)) for s in (1.0, -1.0)])
    return np.einsum("nik,nil->kl", J, J) / len(J)


def i_criterion(A: ArrayLike, cov: ArrayLike) -> float:
    """``tr(A C)``: the mean variance of the SMR over the box (mm²)."""
    return float(np.trace(np.asarray(A) @ np.asarray(cov)))


def box_covariances(model: Model, cov: ArrayLike, iso: Mapping[str, Any], names: Sequence[str] = DESIGN_NAMES) -> Array:
    """``(2, m, 3, 3)``: the SMR's covariance from the parameters' ``cov`` at each reachable grid
    point of the ISO box, moved into from below (first) and from above (mm²)."""
    _, q = reachable(model, box_grid(iso["centre"], iso["half_size"]), float(iso.get("gamma", 180.0)))
    return np.stack(
        [position_covariance(smr_jacobian(model, names, q, s=np.full(len(q), s)), cov) for s in (1.0, -1.0)]
    )


def predicted_u(model: Model, cov: ArrayLike, iso: Mapping[str, Any], names: Sequence[str] = DESIGN_NAMES) -> Array:
    """U (95 %, mm) of the parameters' part at each reachable grid point of the ISO box, the
    larger of the two approach directions: ``(m,)``."""
    C = box_covariances(model, cov, iso, names)
    return np.maximum(coverage_radius(C[0]), coverage_radius(C[1]))


def design_covariance(
    model: Model,
    q: ArrayLike,
    prior: ArrayLike,
    sigma: float,
    q1_start: float,
    names: Sequence[str] = DESIGN_NAMES,
) -> Array:
    """``(p, p)`` the linear model's covariance after tool shots at the poses ``q : (n, 6)``, visited
    in that order from ``q1_start``: the inverse of ``prior + Σ J_iᵀ J_i / σ²``."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    J = smr_jacobian(model, names, q, s=backlash_direction(q[:, 0], q1_start))
    return np.asarray(np.linalg.inv(np.asarray(prior) + np.einsum("nik,nil->kl", J, J) / sigma**2), dtype=np.float64)


def select_poses(
    model: Model,
    candidates: ToolPoses,
    n: int,
    prior: ArrayLike,
    A: ArrayLike,
    sigma: float,
    q1_start: float,
    names: Sequence[str] = DESIGN_NAMES,
    fixed: ToolPoses | None = None,
) -> Design:
    """Pick ``n`` of ``candidates`` one at a time, each the one that lowers :func:`i_criterion` most.

    Parameters
    ----------
    model : the model the Jacobians are taken at (the nominal before measuring).
    candidates : assemblable poses to choose from (:func:`calib.plan.programs.tool_program`).
    n : how many to pick.
    prior : (p, p) information before the tool shots (:func:`prior_information`).
    A : (p, p) the box's :func:`box_information`.
    sigma : σ of a tool shot's coordinate (mm).
    q1_start : the commanded q1 the session starts from (home's).
    fixed : poses already measured, in their order (``--augment``): their information is in the
        start, and the new poses follow them.

    Returns
    -------
    Design
    """
    q_all = candidates.q
    J_up = smr_jacobian(model, names, q_all, s=np.ones(len(q_all)))
    J_down = J_up.copy()
    if "b_q1" in names:  # the backlash's column is the only one the direction changes
        J_down[:, :, list(names).index("b_q1")] *= -1.0
    info = np.asarray(prior, dtype=float).copy()
    last_q1, last_s = float(q1_start), 1.0
    if fixed is not None and len(fixed.q):
        s_fixed = backlash_direction(fixed.q[:, 0], q1_start)
        J_fixed = smr_jacobian(model, names, fixed.q, s=s_fixed)
        info += np.einsum("nik,nil->kl", J_fixed, J_fixed) / sigma**2
        last_q1, last_s = float(fixed.q[-1, 0]), float(s_fixed[-1])
    C = np.linalg.inv(info)
    A = np.asarray(A, dtype=float)
    free = np.ones(len(q_all), dtype=bool)
    chosen: list[int] = []
    signs: list[float] = []
    criterion: list[float] = []
    for _ in range(min(n, len(q_all))):
        step = np.sign(q_all[:, 0] - last_q1)
        s = np.where(step == 0, last_s, step)
        Jc = np.where((s > 0)[:, None, None], J_up, J_down)  # (m, 3, p)
        G = Jc @ C  # (m, 3, p)
        S = G @ Jc.transpose(0, 2, 1) + sigma**2 * np.eye(3)  # (m, 3, 3)
        # tr(S⁻¹ G A Gᵀ): how much the pose lowers tr(A C)
        gain = np.einsum("mij,mji->m", np.linalg.inv(S), (G @ A) @ G.transpose(0, 2, 1))
        allowed = free.copy()
        ups = sum(1 for v in signs if v > 0)
        if signs and ups > MAX_SHARE * (n - 1):
            allowed &= s < 0
        elif signs and len(signs) - ups > MAX_SHARE * (n - 1):
            allowed &= s > 0
        if not allowed.any():
            allowed = free
        k = int(np.argmax(np.where(allowed, gain, -np.inf)))
        C = C - G[k].T @ np.linalg.solve(S[k], G[k])
        C = 0.5 * (C + C.T)
        chosen.append(k)
        signs.append(float(s[k]))
        criterion.append(i_criterion(A, C))
        free[k] = False
        last_q1, last_s = float(q_all[k, 0]), float(s[k])
    idx = np.array(chosen, dtype=int)
    poses = ToolPoses(candidates.q[idx], candidates.gamma[idx], candidates.target_W[idx])
    return Design(poses, np.array(signs), C, np.array(criterion))
