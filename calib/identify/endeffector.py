"""Groups 5 and 6 from the end-effector sessions: tool, carriage and the guide's backlash.

With groups 1–4 held at their direct values, the tool SMR's shots (Φ_L, carried to Φ_0 by
the world frame) are fitted against forward kinematics with the backlash law, by least
squares over a masked flat vector of the group 5 and 6 parameters. Before any number is
trusted, the column-scaled Jacobian's SVD says which directions the shots determine; the
ones they cannot (d_e1, d_e2, q̃1 against d_f1 and d_f2, d_fw against smr_x) are held at
nominal by the convention of :data:`CONVENTION`, and a session that leaves anything else
undetermined stops with a message instead of numbers.

The robust part: a first fit with a soft-L1 loss, so that a beam-break shot cannot pull
it; shots whose residual is far beyond the fit's robust scale are then left out and the
fit repeated by plain least squares, which gives the covariance. The covariance carries
both the shots' noise and the uncertainty of groups 1–4 (the world frame and both
mechanisms' joint points, with their correlations), propagated through the fit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.error_maps import ErrorMaps
from calib.fit.robust import MAX_OUTLIER_SHARE, MIN_SCALE, OUTLIER_CHI2
from calib.identify.carriage_map import GuideRows
from calib.identify.direct_inputs import DirectInputs, predict_0
from calib.identify.endeffector_fit import EndEffectorFit
from calib.identify.identifiability import NULL_TOL, SVDReport, describe, null_basis, scaled_svd
from calib.identify.lsq import central_jacobian, fit_polished
from calib.identify.refinement import CARRIAGE_DEGREES, Solution, held_solution, refine_chosen
from calib.identify.tool_names import CONVENTION, FREE, PARAMS
from calib.identify.tool_shots import EndEffectorError, ToolShots
from calib.kinematics import UnreachableError, forward, to_world
from calib.model import Model

Array = NDArray[np.float64]

#: fewer tool poses than this cannot check the fit against its own residuals
MIN_POSES = 12
#: poses reached by moves in each direction of q1, at the least, to tell b_q1 from d_f1
MIN_PER_SIDE = 4
#: the wrist roll γ must span this much (deg) to tell dq6 and the SMR offset apart
MIN_GAMMA_SPAN = 20.0
#: condition number of the column-scaled Jacobian of the free parameters above which the
#: sessions do not determine them (the reference design gives a few tens)
MAX_CONDITION = 1e4
#: times the outliers are judged again against the final (refined) fit, at the most
REJUDGE_STEPS = 3
# The outlier rule's thresholds (OUTLIER_CHI2, MAX_OUTLIER_SHARE, MIN_SCALE) are shared by every
# fit of shots: calib.fit.robust owns them.


def _design_checks(shots: ToolShots, gamma: Array) -> list[str]:
    """The common ways a session cannot determine the tool group, in words."""
    problems = []
    sessions = ", ".join(dict.fromkeys(shots.session))
    n = len(np.unique(np.stack([shots.session.astype(str), shots.pose.astype(str)]), axis=1).T)
    if n < MIN_POSES:
        problems.append(
            f"{sessions}: {n} tool pose(s); the end-effector fit needs at least {MIN_POSES} "
            "(the reference design has about 80 over the working volume)"
        )
    up, down = int((shots.s > 0).sum()), int((shots.s < 0).sum())
    if min(up, down) < MIN_PER_SIDE:
        side = "+x (increasing q1)" if down < up else "−x (decreasing q1)"
        # a log whose rows run in order of q1 was most likely sorted after the run, which loses the
        # visiting order the backlash is told from (docs/CAMPAIGN.md: the rows' order is the run's)
        in_order = [
            k
            for k in dict.fromkeys(shots.session)
            if len(q1 := shots.q[shots.session == k, 0]) > 2 and (np.all(np.diff(q1) >= 0) or np.all(np.diff(q1) <= 0))
        ]
        sorted_hint = (
            f". The rows of {', '.join(f'{k}.robot.csv' for k in in_order)} run in order of q1: was the log sorted "
            "after the run? Its rows must stay in the order the robot visited the poses"
            if in_order
            else ""
        )
        problems.append(
            f"{sessions}: q1 is approached from one side only ({up} pose(s) after a move in +x, "
            f"{down} after a move in −x): the guide's backlash b_q1 cannot be told from d_f1; "
            f"visit the poses in an order that also reaches at least {MIN_PER_SIDE} of them by a move "
            f"opposite to {side}{sorted_hint}"
        )
    span = float(np.ptp(gamma)) if len(gamma) else 0.0
    if span < MIN_GAMMA_SPAN:
        problems.append(
            f"{sessions}: the wrist roll γ spans only {span:.1f}° (needs ≥ {MIN_GAMMA_SPAN:g}°, "
            "the reference design 140°–220°): with one orientation the SMR offset, dq6 and d_f1 "
            "cannot be told apart"
        )
    return problems


def _residual_fn(inputs: DirectInputs, shots: ToolShots, names: Sequence[str], base: Model):
    p0 = inputs.measured_0(shots)

    def r(x: Array) -> Array:
        model = base.replace(**dict(zip(names, map(float, x))))
        return (p0 - predict_0(model, shots)).ravel()

    return r


def _gamma(model: Model, shots: ToolShots) -> Array:
    kin = forward(model, shots.q, labels=[shots.where(k) for k in range(len(shots))])
    return np.degrees(np.arctan2(kin.R_0w[:, 2, 1], kin.R_0w[:, 1, 1])) % 360.0


def _outlier_message(shots: ToolShots, d2: Array, scale: float, bad: NDArray[np.bool_]) -> str:
    worst = np.argsort(-d2)[: min(5, int(bad.sum()))]
    lines = [f"{shots.where(k)}: residual {np.sqrt(d2[k]):.3f} mm" for k in worst]
    return (
        f"{int(bad.sum())} of {len(shots)} tool shots are far off the fit (robust σ {scale:.4f} mm per "
        f"coordinate; more than {MAX_OUTLIER_SHARE:.0%} is not the odd beam break): a wrong target, "
        "a tracker moved, or a log that does not match the shots (its poses, or its rows not in the order the "
        "robot visited them: the backlash goes by that order)? Worst:\n" + "\n".join(lines)
    )


def identify_end_effector(
    inputs: DirectInputs, shots: ToolShots, refine: bool = True, guide: GuideRows | None = None
) -> EndEffectorFit:
    """Groups 5 and 6 from the tool shots, and optionally groups 1–4 refined with them.

    First groups 1–4 are held at ``inputs`` (their direct values): a robust fit, the outlier
    rejection, a plain refit and the identifiability check, all over groups 5 and 6 only.
    With ``refine``, groups 1–4 are then fitted too, together with groups 5 and 6, with their
    direct values and joint covariance as a prior: the tool shots see combinations of the link
    lengths and the world frame that the direct method measures less well.

    Raises
    ------
    EndEffectorError
        Too few poses, q1 approached from one side only, no change of orientation, any other
        direction the shots leave undetermined (named from the SVD), a pose the model cannot
        reach, or too many outliers.
    """
    base = inputs.model()
    try:
        gamma = _gamma(base, shots)
    except UnreachableError as exc:
        raise EndEffectorError(f"end-effector fit: {exc}") from None
    problems = _design_checks(shots, gamma)
    if problems:
        raise EndEffectorError("the tool sessions cannot determine groups 5 and 6:\n" + "\n".join(problems))

    r_free = _residual_fn(inputs, shots, FREE, base)
    x0 = np.array([base[n] for n in FREE])
    try:
        # plain least squares first: started millimetres away, a robust loss would see every
        # shot as an outlier and take a wild first step
        x_start = fit_polished(r_free, x0, "linear", 1.0)
        x_robust = fit_polished(r_free, x_start, "soft_l1", 3 * MIN_SCALE)
        res = r_free(x_robust).reshape(-1, 3)
    except UnreachableError as exc:
        # the logged poses were reachable (gamma above): the fit of groups 5 and 6 ran off to
        # values that break the model, which shots of this robot's kinematics never ask for
        raise EndEffectorError(
            f"end-effector fit: no tool and carriage fit the tool shots: fitting them, the model broke at {exc}. "
            "Do the tool sessions' logs describe their shots (the joint columns, their signs, units.angle), "
            "and is targets.tool the SMR on the tool?"
        ) from None
    scale = max(MIN_SCALE, 1.4826 * float(np.median(np.abs(res))))
    d2 = np.sum(res**2, axis=1)
    bad = d2 / scale**2 > OUTLIER_CHI2
    if bad.sum() > MAX_OUTLIER_SHARE * len(shots):
        raise EndEffectorError(_outlier_message(shots, d2, scale, bad))
    inliers = shots.subset(~bad)
    r_in = _residual_fn(inputs, inliers, FREE, base)
    x = fit_polished(r_in, x_robust, "linear", 1.0)
    held = base.replace(**dict(zip(FREE, map(float, x))))
    svd, reduced, null = _identifiability(inputs, inliers, held)

    def solve(kept: ToolShots, x_kept: Array) -> Solution:
        if refine:
            return refine_chosen(inputs, kept, x_kept, CARRIAGE_DEGREES, guide)
        return held_solution(inputs, kept, x_kept, _residual_fn(inputs, kept, FREE, base))

    solution = solve(inliers, x)
    # judged again against the final model: with groups 1–4 held, their errors put a smooth
    # structure of tens of µm into the residuals, by which a clean shot can look far off
    for _ in range(REJUDGE_STEPS):
        final = (inputs.measured_0(shots, solution.u) - predict_0(solution.model, shots)).reshape(-1, 3)
        scale = max(MIN_SCALE, solution.sigma)
        d2 = np.sum(final**2, axis=1)
        again = d2 / scale**2 > OUTLIER_CHI2
        if np.array_equal(again, bad):
            break
        if again.sum() > MAX_OUTLIER_SHARE * len(shots):
            raise EndEffectorError(_outlier_message(shots, d2, scale, again))
        bad, inliers = again, shots.subset(~again)
        x = fit_polished(_residual_fn(inputs, inliers, FREE, base), x, "linear", 1.0)
        solution = solve(inliers, x)
    residuals = _residual_table(solution.model, inputs.measured_0(shots, solution.u), shots, gamma, bad, scale)
    rms = float(np.sqrt(np.mean(residuals.loc[~residuals["outlier"], "r"] ** 2)))
    bare = solution.model.with_maps(ErrorMaps())
    map_shift = to_world(solution.model, predict_0(solution.model, shots)) - to_world(bare, predict_0(bare, shots))
    values = {n: solution.model[n] for n in PARAMS}
    guide_rows = (
        np.column_stack([guide.q1, solution.r_guide_bare, solution.r_guide])
        if guide is not None and len(solution.r_guide)
        else np.zeros((0, 7))
    )
    return EndEffectorFit(
        values=values,
        cov=solution.cov,
        cov_noise=solution.cov_noise,
        svd=svd,
        reduced=reduced,
        null=null,
        residuals=residuals,
        rms=rms,
        sigma=solution.sigma,
        scale=scale,
        sessions=tuple(dict.fromkeys(shots.session)),
        refined=solution.refined,
        refined_cov=solution.refined_cov,
        direct=inputs.direct_values(),
        direct_std=inputs.direct_std(),
        maps=solution.model.maps,
        map_cov=solution.map_cov,
        map_shift=map_shift,
        guide=guide_rows,
        joint_cov=solution.joint_cov,
    )


def _identifiability(inputs: DirectInputs, shots: ToolShots, fitted: Model) -> tuple[SVDReport, SVDReport, Array]:
    """SVD over all of groups 5 and 6, the convention's check, and the SVD over the free ones."""
    r_all = _residual_fn(inputs, shots, PARAMS, fitted)
    J_all = central_jacobian(r_all, np.array([fitted[n] for n in PARAMS]))
    svd = scaled_svd(J_all, PARAMS)
    reduced = scaled_svd(J_all[:, [PARAMS.index(n) for n in FREE]], FREE)
    if reduced.condition > MAX_CONDITION or reduced.null_mask().any():
        weakest = describe(reduced.directions[-1], FREE)
        raise EndEffectorError(
            f"the tool sessions cannot determine groups 5 and 6: the combination {weakest} is (almost) not seen "
            f"(condition number {reduced.condition:.3g} > {MAX_CONDITION:g}); vary the wrist roll, the position "
            "and the direction of the q1 moves more widely (the reference design: about 80 poses over the working "
            "volume, γ 140°–220°, random order)"
        )
    try:
        null = null_basis(svd, list(CONVENTION), NULL_TOL)
    except ValueError as exc:
        raise EndEffectorError(
            f"end-effector fit: the shots' null directions do not match the convention: {exc}"
        ) from None
    return svd, reduced, null


def _residual_table(
    model: Model, measured_0: Array, shots: ToolShots, gamma: Array, outlier: NDArray[np.bool_], scale: float
) -> pd.DataFrame:
    """Per shot, in Φ_W: measured, predicted, residual (measured − predicted), and the residual
    in units of the scale the outliers were judged by (``sigmas``)."""
    measured = to_world(model, measured_0)
    predicted = to_world(model, predict_0(model, shots))
    d = measured - predicted
    return pd.DataFrame(
        {
            "session": shots.session.astype(str),
            "pose": shots.pose,
            "line": shots.line,
            "x": measured[:, 0],
            "y": measured[:, 1],
            "z": measured[:, 2],
            "px": predicted[:, 0],
            "py": predicted[:, 1],
            "pz": predicted[:, 2],
            "rx": d[:, 0],
            "ry": d[:, 1],
            "rz": d[:, 2],
            "r": np.linalg.norm(d, axis=1),
            "s": shots.s,
            "gamma": gamma,
            "q1": shots.q[:, 0],
            **{f"q{j}": shots.q[:, j - 1] for j in range(2, 7)},
            "sigmas": np.linalg.norm(d, axis=1) / scale,
            "outlier": outlier,
        }
    )
