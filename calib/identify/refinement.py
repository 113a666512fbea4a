"""The end-effector fit's solutions: groups 5 and 6 with groups 1–4 held, or groups 1–6
refined together with groups 1–4's direct estimate as a prior, and with the carriage's map
(:mod:`calib.identify.carriage_map`) and the joints' maps refined
(:mod:`calib.identify.joint_refit`) where the shots support them."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from calib.backlash import backlash_lag
from calib.fit.robust import MIN_SCALE
from calib.identify.carriage_map import SERIES, GuideRows, basis, carriage_maps, prior_scale, span_of
from calib.identify.direct_inputs import DirectInputs, predict_0
from calib.identify.joint_refit import HARMONIC_PRIOR, TERMS, start, with_coefficients
from calib.identify.lsq import JAC_STEP, PRIOR_STEP, central_jacobian, fit_gauss_newton
from calib.identify.propagate import jacobian
from calib.identify.tool_names import DIRECT_NAMES, FREE, PARAMS
from calib.identify.tool_shots import ToolShots
from calib.model import Model

__all__ = [
    "CARRIAGE_DEGREES",
    "PENALTY",
    "Solution",
    "held_solution",
    "input_jacobian",
    "joint_score",
    "map_score",
    "refine",
    "refine_chosen",
    "score",
]

Array = NDArray[np.float64]

#: the degrees of the carriage's map along the guide the criterion chooses from, each step up
#: only if it gains its coefficients' worth (Legendre P1 … Pd per axis: none; a bow, an S and
#: one wave; waves down to about a quarter of the travel). Measured at 300 targets over twice
#: the ISO box of 10 robots of each kind (docs/METHOD.md): against (0, 4), the p95's mean
#: 16.8 -> 16.4 µm (realistic), 27.7 -> 25.4 µm (doubled); (0, 8) alone 16.5 and 25.4, where it
#: took robots whose guide d = 4 described well too far; a bow alone, d = 2, fitted a wave's
#: middle and did worse than either. A step to 12 (waves down to ~70 mm) was chosen on none of
#: those 20 robots but on 3 of the 10 doubled robots of seeds 201–210, where it cost as much as it
#: gained (p95 33.8 -> 39.4, 36.5 -> 33.5, 16.8 -> 17.2 µm), and on guides with shorter waves than
#: the simulator draws it gained 3.7 and 5.9 µm: not taken
CARRIAGE_DEGREES = (0, 4, 8)
#: where b_q1 is among the free parameters (the guide rows' backlash)
B_Q1 = FREE.index("b_q1")
#: the information criterion's cost of one map coefficient (Akaike's: 2; Bayes's ln m kept
#: the map off on robots whose guide bends by 20 µm, and lost them 5–15 µm at the tool)
PENALTY = 2.0


@dataclass(frozen=True)
class Solution:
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
    #: the guide rows' residuals at the solution with the carriage's map taken out (m, 3)
    r_guide_bare: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    #: the a-posteriori σ of a tool coordinate, then of the guide rows' x, y, z (mm)
    noise: tuple[float, ...] = ()
    #: the whitened residuals and their Jacobian at the solution (tool, guide, prior rows)
    whitened: Array = dataclasses.field(default_factory=lambda: np.zeros(0))
    jac: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    #: the refined joint maps' coefficients' covariance (j TERMS, j TERMS) in the order of
    #: :func:`calib.identify.joint_refit.start`; empty when the sweeps' maps were kept
    joint_cov: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    def chi2_at(self, noise: Sequence[float]) -> float:
        """The residuals' sum of squares whitened by ``noise`` (as :attr:`noise`)."""
        return float(np.sum((self.r_tool / noise[0]) ** 2) + np.sum((self.r_guide / np.asarray(noise[1:])) ** 2))


def held_solution(inputs: DirectInputs, inliers: ToolShots, x: Array, r_in) -> Solution:
    """Groups 1–4 held: the shots' noise plus groups 1–4's covariance through the fit."""
    model = inputs.model().replace(**dict(zip(FREE, map(float, x))))
    J = central_jacobian(r_in, x)
    res_in = r_in(x)
    sigma2 = float(res_in @ res_in / max(len(res_in) - len(FREE), 1))
    N_inv = np.linalg.inv(J.T @ J)
    A = N_inv @ J.T  # δx = −A δr
    J_u = input_jacobian(inputs, inliers, model)
    cov_noise = np.asarray(sigma2 * N_inv, dtype=np.float64)
    cov = np.asarray(cov_noise + A @ J_u @ inputs.cov @ J_u.T @ A.T, dtype=np.float64)
    return Solution(
        model=model,
        u=inputs.u,
        cov=cov,
        cov_noise=cov_noise,
        sigma=float(np.sqrt(sigma2)),
        refined={},
        refined_cov=np.zeros((0, 0)),
    )


def refine(
    inputs: DirectInputs,
    inliers: ToolShots,
    x_held: Array,
    degree: int = 0,
    guide: GuideRows | None = None,
    joints: bool = False,
) -> Solution:
    """Groups 1–6 together: the tool shots, and groups 1–4's direct estimate as a prior.

    u is written as u0 + S ξ with S S^T = C_u (over the directions C_u does not rule out),
    so that the prior is ξ ~ N(0, I) and every unknown is well scaled. The shots are weighted
    by their a-posteriori σ, re-estimated from the refined fit's residuals (twice; the
    degrees of freedom are the tool rows' share of the hat matrix).

    With ``guide`` the carriage's map of ``degree`` d is fitted too
    (:mod:`calib.identify.carriage_map`: 6 d coefficients with their priors, the guide SMR's
    rows with its place on the carriage and a σ per axis of their own). With ``joints`` the
    swept joints' maps are refined too (:mod:`calib.identify.joint_refit`: TERMS coefficients
    each, the sweep's map the prior's centre).
    """
    lam, V = np.linalg.eigh(inputs.cov)
    keep = lam > 1e-12 * lam.max()
    S = V[:, keep] * np.sqrt(lam[keep])
    k = int(keep.sum())
    own = {n: inputs.nominal[n] for n in PARAMS}
    f = len(FREE)
    n_map = SERIES * degree if guide is not None else 0
    n_g = 3 if guide is not None else 0
    joint_names, coef0 = start(inputs.nominal.maps)
    n_j = TERMS * len(joint_names) if joints else 0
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
        maps = carriage_maps(inputs.nominal.maps, span, home_q1, coef)
        if not n_j:
            return maps
        return with_coefficients(maps, joint_names, coef0 + z[k + f + n_map + n_g :].reshape(-1, TERMS))

    def unpack(z: Array) -> tuple[Array, Model]:
        u, base, _ = held(z[:k])
        model = base.replace(**dict(zip(FREE, map(float, z[k : k + f]))))
        if guide is not None or n_j:
            model = model.with_maps(maps_of(z))
        return u, model

    def tool_residuals(z: Array) -> Array:
        measured = held(z[:k])[2]
        return (measured - predict_0(unpack(z)[1], inliers)).ravel()

    def guide_residuals(z: Array) -> Array:
        if guide is None:
            return np.zeros((0, 3))
        return guide.residuals(maps_of(z), z[k + f + n_map : k + f + n_map + n_g], float(z[k + B_Q1]))

    scale_map = prior_scale(degree) if n_map else np.zeros(0)

    def whitened(zz: Array, s: float, s_g: Array) -> Array:
        priors = [zz[:k], zz[k + f : k + f + n_map] / scale_map, zz[k + f + n_map + n_g :] / HARMONIC_PRIOR]
        return np.concatenate([tool_residuals(zz) / s, (guide_residuals(zz) / s_g).ravel(), *priors])

    c_g = guide.start() if guide is not None else np.zeros(0)
    z = np.concatenate([np.zeros(k), x_held, np.zeros(n_map), c_g, np.zeros(n_j)])
    steps = np.concatenate([np.full(k, PRIOR_STEP), np.full(f + n_map + n_g + n_j, JAC_STEP)])
    r_held = tool_residuals(z)
    n_tool = len(r_held)
    sigma = max(MIN_SCALE, float(np.sqrt(r_held @ r_held / max(n_tool - f, 1))))
    sigma_g = np.full(3, sigma)
    n_guide = len(guide_residuals(z))

    def row_weights(s: float, s_g: Array) -> Array:
        """The whitening of :func:`whitened`'s rows: 1/σ of the shots, 1 of the priors."""
        return np.concatenate([np.full(n_tool, 1.0 / s), np.tile(1.0 / s_g, n_guide), np.ones(k + n_map + n_j)])

    for _ in range(2):
        weights = row_weights(sigma, sigma_g)
        z, J = fit_gauss_newton(lambda zz, s=sigma, sg=sigma_g: whitened(zz, s, sg), z, steps)
        cov_z = np.linalg.inv(J.T @ J)
        hat = float(np.einsum("ij,jk,ik->", J[:n_tool], cov_z, J[:n_tool]))
        r_tool = tool_residuals(z)
        sigma = max(MIN_SCALE, float(np.sqrt(r_tool @ r_tool / max(n_tool - hat, 1.0))))
        if guide is not None:
            r_g = guide_residuals(z)
            dof = max(len(r_g) - (degree + 1), 1)
            sigma_g = np.maximum(MIN_SCALE, np.sqrt(np.sum(r_g**2, axis=0) / dof))
    # the same rows weighted by the last σ: only the shots' rows change scale
    J = J * (row_weights(sigma, sigma_g) / weights)[:, None]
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
    joint_cov = np.asarray(cov_z[k + f + n_map + n_g :, k + f + n_map + n_g :], dtype=np.float64)
    noise = (sigma, *map(float, sigma_g))
    r_t, r_g = tool_residuals(z), guide_residuals(z)
    if guide is not None:
        bare = carriage_maps(inputs.nominal.maps, span, home_q1, np.zeros((SERIES, degree)))
        r_bare = guide.residuals(bare, z[k + f + n_map : k + f + n_map + n_g], float(z[k + B_Q1]))
    else:
        r_bare = np.zeros((0, 3))
    return Solution(
        model=model,
        u=u,
        cov=cov_x,
        cov_noise=cov_noise,
        sigma=sigma,
        refined=refined,
        refined_cov=refined_cov,
        map_cov=map_cov,
        r_tool=r_t,
        r_guide=r_g,
        r_guide_bare=r_bare,
        noise=noise,
        whitened=whitened(z, sigma, sigma_g),
        jac=J,
        joint_cov=joint_cov,
    )


def map_score(inputs: DirectInputs, inliers: ToolShots, guide: GuideRows, sol: Solution, degree: int) -> float:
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
    guide_q1 = guide.carriage(sol.model["b_q1"])
    blocks = [-by_shot(lag_q1) / sigma, -by_shot(guide_q1) / np.tile(sigma_g, len(guide_q1))[:, None]]
    return score(sol, np.vstack(blocks), prior_scale(degree))


def joint_score(inliers: ToolShots, sol: Solution) -> float:
    """The score statistic of refining the swept joints' maps (:mod:`calib.identify.joint_refit`)
    at ``sol``, a fit that keeps the sweeps' maps. The joints enter the tool rows through the
    kinematics, so their columns are central differences; to first order in the coefficients'
    few mdeg they are linear."""
    joints, coef0 = start(sol.model.maps)
    n = TERMS * len(joints)

    def predicted(delta: Array) -> Array:
        maps = with_coefficients(sol.model.maps, joints, coef0 + delta.reshape(-1, TERMS))
        return predict_0(sol.model.with_maps(maps), inliers).ravel()

    M = -central_jacobian(predicted, np.zeros(n), JAC_STEP) / sol.noise[0]
    return score(sol, M, np.full(n, HARMONIC_PRIOR))


def score(sol: Solution, M: Array, scale: Array) -> float:
    """The score (Lagrange multiplier) statistic of adding columns ``M : (m, c)`` (the whitened
    rows' derivatives, the first m rows of ``sol.whitened``; none on the rest) with priors of
    ``scale : (c,)`` to the fit ``sol``: the χ² one Gauss–Newton step would gain."""
    n = M.shape[1]
    M = np.vstack([M, np.zeros((len(sol.whitened) - len(M), n))])
    J = np.block([[sol.jac, M], [np.zeros((n, sol.jac.shape[1])), np.diag(1.0 / scale)]])
    g = J.T @ np.concatenate([sol.whitened, np.zeros(n)])
    return float(g @ np.linalg.lstsq(J.T @ J, g, rcond=None)[0])


def refine_chosen(
    inputs: DirectInputs, inliers: ToolShots, x_held: Array, degrees: Sequence[int], guide: GuideRows | None
) -> Solution:
    """:func:`refine` with the maps the shots support, by the Akaike information criterion
    (:data:`PENALTY` per coefficient added), each from its score statistic at the fit so far
    (its first-order χ² gain):

    1. the swept joints' maps refined (:func:`joint_score` above ``2 · TERMS`` per joint),
       decided first, without a carriage map: a joint's error and the carriage's path both
       bend the tool's path, and the carriage's criterion should see what the joints leave;
    2. the carriage map of degree d (with ``guide`` only) where :func:`map_score` at the fit
       with one of a lower degree c (none: c = 0) exceeds ``2 · 3 (d − c)``.

    A robot that is exactly its model is fitted once, as without maps."""
    n_joints = len(inputs.nominal.maps.joints)
    best, current = refine(inputs, inliers, x_held, 0, guide), 0
    joints = n_joints > 0 and joint_score(inliers, best) > PENALTY * TERMS * n_joints
    if joints:
        best = refine(inputs, inliers, x_held, 0, guide, joints)
    if guide is None:
        return best
    for d in sorted(x for x in degrees if x > current):
        if map_score(inputs, inliers, guide, best, d) > PENALTY * SERIES * (d - current):
            best, current = refine(inputs, inliers, x_held, d, guide, joints), d
    return best


def input_jacobian(inputs: DirectInputs, shots: ToolShots, fitted: Model) -> Array:
    """∂r/∂u (3n, len(u)): how the residuals move with groups 1–4 (the fitted 5 and 6 held)."""
    own = {n: fitted[n] for n in PARAMS}

    def r(b: Sequence[Array]) -> Array:
        model = inputs.model(b[0]).replace(**own)
        return (inputs.measured_0(shots, b[0]) - predict_0(model, shots)).ravel()

    return jacobian(r, [inputs.u], 0, 1e-6)
