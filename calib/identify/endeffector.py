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

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.backlash import backlash_lag
from calib.fit.robust import MAX_OUTLIER_SHARE, MIN_SCALE, OUTLIER_CHI2
from calib.identify import carriage_map
from calib.identify.carriage_map import SERIES, GuideRows, basis, carriage_maps, prior_scale, span_of
from calib.identify.endeffector_fit import EndEffectorFit
from calib.identify.identifiability import NULL_TOL, SVDReport, describe, null_basis, scaled_svd
from calib.identify.joints import JointPoints
from calib.identify.lsq import JAC_STEP, PRIOR_STEP, central_jacobian, fit_polished
from calib.identify.parameters import mechanism_functions
from calib.identify.propagate import jacobian
from calib.identify.stations import Station, perturb
from calib.identify.tool_names import CONVENTION, DIRECT_NAMES, FREE, PARAMS
from calib.identify.tool_shots import EndEffectorError, ToolShots
from calib.identify.world import VECTOR, WORLD_PARAMS, WorldFrame
from calib.kinematics import UnreachableError, forward, smr_positions, to_world
from calib.model import Model
from calib.rotations import apply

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
#: the degrees of the carriage's map along the guide the criterion chooses from (Legendre
#: P1 … Pd per axis: none, or a bow, an S and a wave of about one period over the travel; a
#: bow alone, d = 2, fitted a wave's middle and did worse than either)
CARRIAGE_DEGREES = (0, 4)
#: the information criterion's cost of one map coefficient (Akaike's: 2; Bayes's ln m kept
#: the map off on robots whose guide bends by 20 µm, and lost them 5–15 µm at the tool)
PENALTY = 2.0
#: each map coefficient's prior standard deviation (mm): straightness of up to ~60 µm, so the
#: shots, not the prior, set every coefficient they can see
CARRIAGE_PRIOR = 0.02
# The outlier rule's thresholds (OUTLIER_CHI2, MAX_OUTLIER_SHARE, MIN_SCALE) are shared by every
# fit of shots: calib.fit.robust owns them.


# --------------------------------------------------------------------------------------
# Groups 1–4 as inputs: their values and joint covariance
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DirectInputs:
    """Groups 1–4 as the direct method left them, as one flat input vector with covariance.

    ``u`` stacks the world vector (:data:`calib.identify.world.VECTOR`, 12), each
    mechanism's joint points (10 each, sorted by mechanism) and the registration error of
    each re-stationed tool session (6 each, :func:`calib.identify.stations.perturb`, zero at
    the estimate). Its covariance keeps what the stages share: the joint points of both
    mechanisms depend on the world frame.
    """

    world: WorldFrame
    joints: Mapping[str, JointPoints]
    nominal: Model
    u: Array
    cov: Array
    stations: Mapping[str, Station] = dataclasses.field(default_factory=dict)

    def split(self, u: Array) -> tuple[Array, dict[str, Array]]:
        w = u[: len(VECTOR)]
        yz = {m: u[len(VECTOR) + 10 * k : len(VECTOR) + 10 * (k + 1)] for k, m in enumerate(sorted(self.joints))}
        return w, yz

    def registration(self, u: Array) -> dict[str, Array]:
        start = len(VECTOR) + 10 * len(self.joints)
        return {key: u[start + 6 * k : start + 6 * (k + 1)] for k, key in enumerate(self.stations)}

    @functools.cached_property
    def _functions(self) -> dict[str, list]:
        return {m: mechanism_functions(jp, self.nominal) for m, jp in self.joints.items()}

    def model(self, u: Array | None = None) -> Model:
        """The nominal model with groups 1–4 from ``u`` (default: the direct values)."""
        w, yz = self.split(self.u if u is None else u)
        values = dict(zip(WORLD_PARAMS, map(float, w[:6])))
        for m, functions in self._functions.items():
            points = yz[m].reshape(5, 2)
            for names, h in functions:
                values.update(zip(names, map(float, h(points))))
        return self.nominal.replace(**values)

    def T_0_L(self, u: Array | None = None) -> Array:
        return self.world.T_0_L(self.split(self.u if u is None else u)[0])

    def measured_0(self, shots: ToolShots, u: Array | None = None) -> Array:
        """(n, 3) the shots in Φ_0, for the world frame and the registrations in ``u``."""
        u = self.u if u is None else u
        p = shots.p_L
        if self.stations:
            p = p.copy()
            for key, delta in self.registration(u).items():
                rows = shots.session == key
                p[rows] = perturb(self.stations[key], p[rows], delta)[0]
        return apply(self.T_0_L(u), p)

    def direct_values(self) -> dict[str, float]:
        """Groups 1–4 as the direct method gave them."""
        model = self.model()
        return {n: model[n] for n in DIRECT_NAMES}

    def direct_std(self) -> dict[str, float]:
        """Their standard uncertainties, from the joint covariance of ``u``."""

        def values(b: Sequence[Array]) -> Array:
            model = self.model(b[0])
            return np.array([model[n] for n in DIRECT_NAMES])

        G = jacobian(values, [self.u], 0, 1e-6)
        return dict(zip(DIRECT_NAMES, np.sqrt(np.diag(G @ self.cov @ G.T))))


def direct_inputs(
    world: WorldFrame, joints: Mapping[str, JointPoints], nominal: Model, stations: Mapping[str, Station] | None = None
) -> DirectInputs:
    """Stack the world vector, the joint points and the tool sessions' registrations with
    their joint covariance (``stations``: session key -> station; only re-stationed ones count)."""
    mechs = sorted(joints)
    moved = {k: st for k, st in sorted((stations or {}).items()) if st.registered}
    u = np.concatenate([world.vector, *(joints[m].yz.ravel() for m in mechs), np.zeros(6 * len(moved))])
    n_w = len(VECTOR)
    C = np.zeros((len(u), len(u)))
    C[:n_w, :n_w] = world.cov
    for a, ma in enumerate(mechs):
        sa = slice(n_w + 10 * a, n_w + 10 * (a + 1))
        Ja = joints[ma].d_world
        C[sa, :n_w] = Ja @ world.cov
        C[:n_w, sa] = C[sa, :n_w].T
        for b, mb in enumerate(mechs):
            sb = slice(n_w + 10 * b, n_w + 10 * (b + 1))
            C[sa, sb] = joints[ma].cov if a == b else Ja @ world.cov @ joints[mb].d_world.T
    start = n_w + 10 * len(mechs)
    for k, st in enumerate(moved.values()):
        C[start + 6 * k : start + 6 * (k + 1), start + 6 * k : start + 6 * (k + 1)] = st.cov
    return DirectInputs(world, dict(joints), nominal, u, C, moved)


# --------------------------------------------------------------------------------------
# The fit
# --------------------------------------------------------------------------------------


def predict_0(model: Model, shots: ToolShots) -> Array:
    """(n, 3) the tool SMR in Φ_0 by forward kinematics with the backlash law."""
    q = shots.q.copy()
    q[:, 0] += backlash_lag(model["b_q1"], shots.s)
    return smr_positions(model, q, labels=shots.labels)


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
        problems.append(
            f"{sessions}: q1 is approached from one side only ({up} pose(s) after a move in +x, "
            f"{down} after a move in −x): the guide's backlash b_q1 cannot be told from d_f1; "
            f"visit the poses in an order that also reaches at least {MIN_PER_SIDE} of them by a move "
            f"opposite to {side}"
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
        "a tracker moved, or a log that does not match the shots? Worst:\n" + "\n".join(lines)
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
        raise EndEffectorError(f"end-effector fit: {exc}") from None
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

    def solve(kept: ToolShots, x_kept: Array) -> _Solution:
        if refine:
            return _refine_chosen(inputs, kept, x_kept, CARRIAGE_DEGREES, guide)
        return _held_solution(inputs, kept, x_kept, _residual_fn(inputs, kept, FREE, base))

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
    values = {n: solution.model[n] for n in PARAMS}
    return EndEffectorFit(
        values,
        solution.cov,
        solution.cov_noise,
        svd,
        reduced,
        null,
        residuals,
        rms,
        solution.sigma,
        scale,
        tuple(dict.fromkeys(shots.session)),
        solution.refined,
        solution.refined_cov,
        inputs.direct_values(),
        inputs.direct_std(),
        solution.model.maps,
        solution.map_cov,
    )


@dataclass(frozen=True)
class _Solution:
    model: Model  # every parameter at the solution
    u: Array  # groups 1–4 (and the registrations) at the solution
    cov: Array  # (f, f) over FREE
    cov_noise: Array
    sigma: float  # σ per coordinate of a tool shot, a posteriori (mm)
    refined: dict[str, float]  # groups 1–4 as refined (empty when held)
    refined_cov: Array  # over DIRECT_NAMES + FREE (empty when held)
    #: the carriage map's coefficients' covariance (6 d, 6 d), :func:`carriage_maps` order
    map_cov: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    #: the raw residuals: the tool rows (3 n,) and the guide rows (m, 3)
    r_tool: Array = dataclasses.field(default_factory=lambda: np.zeros(0))
    r_guide: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    #: the a-posteriori σ of a tool coordinate, then of the guide rows' x, y, z (mm)
    noise: tuple[float, ...] = ()
    #: the whitened residuals and their Jacobian at the solution (tool, guide, prior rows)
    whitened: Array = dataclasses.field(default_factory=lambda: np.zeros(0))
    jac: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    def chi2_at(self, noise: Sequence[float]) -> float:
        """The residuals' sum of squares whitened by ``noise`` (as :attr:`noise`)."""
        return float(np.sum((self.r_tool / noise[0]) ** 2) + np.sum((self.r_guide / np.asarray(noise[1:])) ** 2))


def _held_solution(inputs: DirectInputs, inliers: ToolShots, x: Array, r_in) -> _Solution:
    """Groups 1–4 held: the shots' noise plus groups 1–4's covariance through the fit."""
    model = inputs.model().replace(**dict(zip(FREE, map(float, x))))
    J = central_jacobian(r_in, x)
    res_in = r_in(x)
    sigma2 = float(res_in @ res_in / max(len(res_in) - len(FREE), 1))
    N_inv = np.linalg.inv(J.T @ J)
    A = N_inv @ J.T  # δx = −A δr
    J_u = _input_jacobian(inputs, inliers, model)
    cov_noise = np.asarray(sigma2 * N_inv, dtype=np.float64)
    cov = np.asarray(cov_noise + A @ J_u @ inputs.cov @ J_u.T @ A.T, dtype=np.float64)
    return _Solution(model, inputs.u, cov, cov_noise, float(np.sqrt(sigma2)), {}, np.zeros((0, 0)))


def _refine(
    inputs: DirectInputs, inliers: ToolShots, x_held: Array, degree: int = 0, guide: GuideRows | None = None
) -> _Solution:
    """Groups 1–6 together: the tool shots, and groups 1–4's direct estimate as a prior.

    u is written as u0 + S ξ with S S^T = C_u (over the directions C_u does not rule out),
    so that the prior is ξ ~ N(0, I) and every unknown is well scaled. The shots are weighted
    by their a-posteriori σ, re-estimated from the refined fit's residuals (twice; the
    degrees of freedom are the tool rows' share of the hat matrix).

    With ``guide`` the carriage's map of ``degree`` d is fitted too
    (:mod:`calib.identify.carriage_map`: 6 d coefficients with their priors, the guide SMR's
    rows with its place on the carriage and a σ per axis of their own).
    """
    lam, V = np.linalg.eigh(inputs.cov)
    keep = lam > 1e-12 * lam.max()
    S = V[:, keep] * np.sqrt(lam[keep])
    k = int(keep.sum())
    own = {n: inputs.nominal[n] for n in PARAMS}
    f = len(FREE)
    n_map = SERIES * degree if guide is not None else 0
    rows = guide is not None and carriage_map.GUIDE_ROWS
    n_g = 3 if rows else 0
    home_q1 = inputs.nominal.home["q1"]
    span = span_of(inliers.q[:, 0])

    # groups 1–4 change in k of the Jacobian's columns only: their model and the shots in Φ_0
    # are kept for the last ξ, not built again for every column of groups 5–6 and the map
    last: dict[bytes, tuple[Array, Model, Array]] = {}

    def held(xi: Array) -> tuple[Array, Model, Array]:
        key = xi.tobytes()
        if key not in last:
            u = inputs.u + S @ xi
            last.clear()
            last[key] = (u, inputs.model(u).replace(**own), inputs.measured_0(inliers, u))
        return last[key]

    def maps_of(z: Array):
        coef = z[k + f : k + f + n_map].reshape(SERIES, degree)
        return carriage_maps(inputs.nominal.maps, span, home_q1, coef)

    def unpack(z: Array) -> tuple[Array, Model]:
        u, base, _ = held(z[:k])
        model = base.replace(**dict(zip(FREE, map(float, z[k : k + f]))))
        if guide is not None:
            model = model.with_maps(maps_of(z))
        return u, model

    def tool_residuals(z: Array) -> Array:
        measured = held(z[:k])[2]
        return (measured - predict_0(unpack(z)[1], inliers)).ravel()

    def guide_residuals(z: Array) -> Array:
        if guide is None or not rows:
            return np.zeros((0, 3))
        return guide.residuals(maps_of(z), z[k + f + n_map :])

    scale_map = prior_scale(degree) if n_map else np.zeros(0)

    def whitened(zz: Array, s: float, s_g: Array) -> Array:
        priors = [zz[:k], zz[k + f : k + f + n_map] / scale_map]
        return np.concatenate([tool_residuals(zz) / s, (guide_residuals(zz) / s_g).ravel(), *priors])

    z = np.concatenate([np.zeros(k), x_held, np.zeros(n_map), guide.start() if guide is not None and rows else []])
    steps = np.concatenate([np.full(k, PRIOR_STEP), np.full(f + n_map + n_g, JAC_STEP)])
    r_held = tool_residuals(z)
    n_tool = len(r_held)
    sigma = max(MIN_SCALE, float(np.sqrt(r_held @ r_held / max(n_tool - f, 1))))
    sigma_g = np.full(3, sigma)
    for _ in range(2):
        z = fit_polished(lambda zz, s=sigma, sg=sigma_g: whitened(zz, s, sg), z, "linear", 1.0, steps)
        J = central_jacobian(lambda zz, s=sigma, sg=sigma_g: whitened(zz, s, sg), z, steps)
        cov_z = np.linalg.inv(J.T @ J)
        hat = float(np.einsum("ij,jk,ik->", J[:n_tool], cov_z, J[:n_tool]))
        r_tool = tool_residuals(z)
        sigma = max(MIN_SCALE, float(np.sqrt(r_tool @ r_tool / max(n_tool - hat, 1.0))))
        if guide is not None and rows:
            r_g = guide_residuals(z)
            dof = max(len(r_g) - (degree + 1), 1)
            sigma_g = np.maximum(MIN_SCALE, np.sqrt(np.sum(r_g**2, axis=0) / dof))
    J = central_jacobian(lambda zz: whitened(zz, sigma, sigma_g), z, steps)
    cov_z = np.linalg.inv(J.T @ J)
    u, model = unpack(z)
    cov_x = np.asarray(cov_z[k : k + f, k : k + f], dtype=np.float64)
    # what the shots alone would leave: the same fit without the prior's rows, groups 1–4 held
    J_x = J[:n_tool, k : k + f] * sigma
    cov_noise = np.asarray(sigma**2 * np.linalg.inv(J_x.T @ J_x), dtype=np.float64)

    # groups 1–4 and 5–6 together, so that their correlations stay (the prediction needs them)
    def estimated(b: Sequence[Array]) -> Array:
        m = unpack(b[0])[1]
        return np.array([m[n] for n in (*DIRECT_NAMES, *FREE)])

    G = jacobian(estimated, [z], 0, 1e-6)
    refined_cov = np.asarray(G @ cov_z @ G.T, dtype=np.float64)
    refined = {n: model[n] for n in DIRECT_NAMES}
    map_cov = np.asarray(cov_z[k + f : k + f + n_map, k + f : k + f + n_map], dtype=np.float64)
    noise = (sigma, *map(float, sigma_g))
    r_t, r_g = tool_residuals(z), guide_residuals(z)
    return _Solution(
        model,
        u,
        cov_x,
        cov_noise,
        sigma,
        refined,
        refined_cov,
        map_cov,
        r_t,
        r_g,
        noise,
        whitened(z, sigma, sigma_g),
        J,
    )


def _map_score(inputs: DirectInputs, inliers: ToolShots, guide: GuideRows, sol: _Solution, degree: int) -> float:
    """The score (Lagrange multiplier) statistic of the carriage map of ``degree`` at ``sol``, a
    fit without it: the χ² one Gauss–Newton step with the map's columns added would gain. The
    map enters the residuals linearly, so this is the fit's own gain to first order, at the
    cost of no fit."""
    sigma, sigma_g = sol.noise[0], np.asarray(sol.noise[1:])
    span, home_q1 = span_of(inliers.q[:, 0]), inputs.nominal.home["q1"]

    def by_shot(q1: Array) -> Array:
        """(3 n, 3 d): shot i's axis a on row 3 i + a, series a's P1 … Pd on its columns."""
        B = np.kron(np.eye(SERIES), basis(span, home_q1, q1, degree))  # axis-major rows
        return np.asarray(B.reshape(SERIES, len(q1), -1).transpose(1, 0, 2).reshape(3 * len(q1), -1), dtype=np.float64)

    lag_q1 = inliers.q[:, 0] + backlash_lag(sol.model["b_q1"], inliers.s)
    n_map = SERIES * degree
    blocks = [-by_shot(lag_q1) / sigma]
    if carriage_map.GUIDE_ROWS:
        blocks.append(-by_shot(guide.q1) / np.tile(sigma_g, len(guide.q1))[:, None])
    M = np.vstack([*blocks, np.zeros((len(sol.whitened) - sum(len(b) for b in blocks), n_map))])
    J = np.block([[sol.jac, M], [np.zeros((n_map, sol.jac.shape[1])), np.diag(1.0 / prior_scale(degree))]])
    r = np.concatenate([sol.whitened, np.zeros(n_map)])
    g = J.T @ r
    return float(g @ np.linalg.lstsq(J.T @ J, g, rcond=None)[0])


def _refine_chosen(
    inputs: DirectInputs, inliers: ToolShots, x_held: Array, degrees: Sequence[int], guide: GuideRows | None
) -> _Solution:
    """:func:`_refine` with the carriage map the shots support, by the Akaike information
    criterion: of degree d only where the map's score statistic at the fit without it
    (:func:`_map_score`, its first-order χ² gain) exceeds ``2 · 3d`` (:data:`PENALTY`). A robot
    whose guide is straight is fitted once, as without maps."""
    if guide is None:
        return _refine(inputs, inliers, x_held)
    best = _refine(inputs, inliers, x_held, 0, guide)
    for d in sorted(x for x in degrees if x > 0):
        if _map_score(inputs, inliers, guide, best, d) > PENALTY * SERIES * d:
            best = _refine(inputs, inliers, x_held, d, guide)
    return best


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


def _input_jacobian(inputs: DirectInputs, shots: ToolShots, fitted: Model) -> Array:
    """∂r/∂u (3n, len(u)): how the residuals move with groups 1–4 (the fitted 5 and 6 held)."""
    own = {n: fitted[n] for n in PARAMS}

    def r(b: Sequence[Array]) -> Array:
        model = inputs.model(b[0]).replace(**own)
        return (inputs.measured_0(shots, b[0]) - predict_0(model, shots)).ravel()

    return jacobian(r, [inputs.u], 0, 1e-6)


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
            "sigmas": np.linalg.norm(d, axis=1) / scale,
            "outlier": outlier,
        }
    )
