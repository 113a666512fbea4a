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
from scipy import optimize

from calib.fit.robust import MAX_OUTLIER_SHARE, MIN_SCALE, OUTLIER_CHI2
from calib.identify.identifiability import NULL_TOL, SVDReport, describe, null_basis, scaled_svd
from calib.identify.joints import JointPoints
from calib.identify.parameters import COLUMNS, mechanism_functions
from calib.identify.propagate import jacobian
from calib.identify.stations import Station, perturb
from calib.identify.tool_shots import EndEffectorError, ToolShots
from calib.identify.world import VECTOR, WORLD_PARAMS, WorldFrame
from calib.kinematics import UnreachableError, backlash_lag, forward, smr_positions, to_world
from calib.model import Model
from calib.params import BY_NAME, DIRECT_GROUPS, names_in_group
from calib.rotations import apply

Array = NDArray[np.float64]

#: every parameter of groups 5 and 6, in table order: the columns of the identifiability SVD
PARAMS: tuple[str, ...] = (*names_in_group(5), *names_in_group(6))
#: the directions the tool SMR cannot see, held at nominal, and why (docs/MODEL.md)
CONVENTION: dict[str, str] = {
    "d_e1": "held at nominal: d_e1 does not enter the tool SMR's position",
    "d_e2": "held at nominal: d_e2 does not enter the tool SMR's position",
    "dq1": "held at 0: only d_f1 + q̃1 and d_f2 + q̃1 are seen, so d_f1 and d_f2 carry q̃1",
    "d_fw": "held at nominal: only d_fw + smr_x is seen (both along F1→F2), so smr_x carries the sum",
}
#: what the fit estimates
FREE: tuple[str, ...] = tuple(n for n in PARAMS if n not in CONVENTION)
#: groups 1–4, which the refinement fits again with their direct estimate as a prior
DIRECT_NAMES: tuple[str, ...] = tuple(n for g in DIRECT_GROUPS for n in names_in_group(g))
#: what the covariance row of the end-effector parameter table runs over, whether groups 1–4
#: were refined or held (NaN where not estimated): one fixed layout for every campaign
COV_NAMES: tuple[str, ...] = (*DIRECT_NAMES, *PARAMS)
#: the observable combinations, as coefficients over PARAMS, and how they read
COMBINATIONS: dict[str, dict[str, float]] = {
    "d_f1 + dq1": {"d_f1": 1.0, "dq1": 1.0},
    "d_f2 − d_f1": {"d_f2": 1.0, "d_f1": -1.0},
    "d_fw + smr_x": {"d_fw": 1.0, "smr_x": 1.0},
    "smr_y": {"smr_y": 1.0},
    "smr_z": {"smr_z": 1.0},
    "dq6": {"dq6": 1.0},
    "b_q1": {"b_q1": 1.0},
}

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


@dataclass(frozen=True)
class EndEffectorFit:
    """What the end-effector identification found.

    Attributes
    ----------
    values : every group 5 and 6 parameter (the :data:`CONVENTION` ones at nominal).
    cov : (f, f) over :data:`FREE`, shots' noise plus groups 1–4 propagated.
    cov_noise : (f, f) the shots' part alone.
    svd : the column-scaled SVD over all of :data:`PARAMS` at the solution.
    reduced : the same over :data:`FREE` only (its condition number gates the fit).
    null : (k, p) the null directions, one per :data:`CONVENTION` parameter (:func:`null_basis`).
    residuals : one row per shot (Φ_W, mm): session, pose, line, x/y/z measured, px/py/pz
        predicted, rx/ry/rz, r, s, gamma, q1, sigmas (r / scale), outlier.
    rms : RMS of the inliers' residual norms (mm); sigma : a-posteriori σ per coordinate (mm).
    scale : the scale the outliers were judged by (mm per coordinate): the final fit's a-posteriori σ.
    sessions : the tool session keys.
    refined : groups 1–4 as refined with the tool shots (empty when they were held).
    refined_cov : (33, 33) over :data:`DIRECT_NAMES` then :data:`FREE` (empty when held).
    direct, direct_std : groups 1–4 as the direct method gave them.
    """

    values: Mapping[str, float]
    cov: Array
    cov_noise: Array
    svd: SVDReport
    reduced: SVDReport
    null: Array
    residuals: pd.DataFrame
    rms: float
    sigma: float
    scale: float
    sessions: tuple[str, ...]
    refined: Mapping[str, float]
    refined_cov: Array
    direct: Mapping[str, float]
    direct_std: Mapping[str, float]

    @property
    def std(self) -> dict[str, float]:
        return dict(zip(FREE, np.sqrt(np.diag(self.cov))))

    @property
    def estimated(self) -> tuple[tuple[str, ...], Array]:
        """The parameters this fit estimated and their joint covariance: groups 1–4 (when
        refined) and :data:`FREE`."""
        if self.refined:
            return (*DIRECT_NAMES, *FREE), self.refined_cov
        return FREE, self.cov

    def combinations(self) -> pd.DataFrame:
        """The observable combinations (:data:`COMBINATIONS`) with value and σ."""
        rows = []
        for label, coef in COMBINATIONS.items():
            value = sum(c * self.values[n] for n, c in coef.items())
            a = np.array([coef.get(n, 0.0) for n in FREE])
            unit = BY_NAME[next(iter(coef))].unit
            rows.append({"combination": label, "unit": unit, "value": value, "std": float(np.sqrt(a @ self.cov @ a))})
        return pd.DataFrame(rows)

    def parameter_rows(self, nominal: Model) -> pd.DataFrame:
        """The parameters this stage decides, in the parameter-table layout.

        Groups 5 and 6, preceded by groups 1–4 when they were refined. Columns:
        ``calib.identify.parameters.COLUMNS`` plus ``direct`` and ``direct_std``, the direct
        method's value and σ (NaN for groups 5 and 6), and ``cov``, the row's covariance over
        :data:`COV_NAMES` (None for a parameter the fit did not estimate).
        """
        where = f"{', '.join(self.sessions)}: {int((~self.residuals['outlier']).sum())} shots"
        std = self.std
        rows = []
        refined_std = dict(zip(DIRECT_NAMES, np.sqrt(np.diag(self.refined_cov)))) if self.refined else {}
        names, cov = self.estimated
        for name in DIRECT_NAMES if self.refined else ():
            rows.append(
                {
                    "parameter": name,
                    "identified": self.refined[name],
                    "std": refined_std[name],
                    "method": f"refined by the end-effector fit ({where}), direct measurement as prior",
                    "direct": self.direct[name],
                    "direct_std": self.direct_std[name],
                }
            )
        for name in PARAMS:
            if name in CONVENTION:
                method, sd = f"{CONVENTION[name]} (not observable from the tool SMR)", float("nan")
            else:
                method, sd = f"end-effector fit ({where})", std[name]
            rows.append(
                {
                    "parameter": name,
                    "identified": self.values[name],
                    "std": sd,
                    "method": method,
                    "direct": float("nan"),
                    "direct_std": float("nan"),
                }
            )
        for row in rows:
            spec = BY_NAME[row["parameter"]]
            row.update(group=spec.group, unit=spec.unit, nominal=nominal[spec.name])
            row["cov"] = _cov_row(spec.name, names, cov)
        return pd.DataFrame(rows, columns=[*COLUMNS, "direct", "direct_std", "cov"])

    def identifiability_table(self) -> pd.DataFrame:
        """One row per singular direction, of the full problem and of the free parameters."""
        rows = []
        null_rows = iter(self.null)
        fixed = list(CONVENTION)
        for problem, report in (("all groups 5-6", self.svd), ("after the convention", self.reduced)):
            mask = report.null_mask()
            for k, (sv, rel) in enumerate(zip(report.singular_values, report.relative)):
                if mask[k] and problem == "all groups 5-6":
                    j = next(null_rows)
                    name = fixed[int(np.flatnonzero(j[[report.names.index(n) for n in fixed]])[0])]
                    direction, note = describe(j, report.names, normalise=False), CONVENTION[name]
                else:
                    direction, note = describe(report.directions[k], report.names), ""
                rows.append(
                    {
                        "problem": problem,
                        "index": k + 1,
                        "singular_value": float(sv),
                        "relative": float(rel),
                        "status": "null" if mask[k] else "observable",
                        "direction": direction,
                        "note": note,
                        "condition": report.condition,
                    }
                )
        return pd.DataFrame(rows)


def _cov_row(name: str, names: Sequence[str], cov: Array) -> Array | None:
    """Parameter ``name``'s row of ``cov : (len(names), len(names))`` laid out over
    :data:`COV_NAMES` (NaN for the parameters not in ``names``); None if ``name`` is not."""
    if name not in names:
        return None
    row = np.full(len(COV_NAMES), np.nan)
    row[[COV_NAMES.index(n) for n in names]] = cov[list(names).index(name)]
    return row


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


#: central-difference step (mm, deg, prior σ units): the residuals carry ~1e-10 of rounding
#: (coordinates of ~500 mm over a σ of 5 µm), so 1e-6 gave Jacobians wrong by ~1e-4 and the
#: solution a CPU-dependent jitter; the kinematics' third derivatives are far below 1/h² here
JAC_STEP = 1e-4
#: the step for the prior's coordinates ξ (units of the prior's σ): the residuals are linear in
#: ξ to ~1e-4 over a unit step, so a step this long costs nothing in truncation and divides
#: the rounding noise of the Jacobian by 100 (the refinement's solution is then the same to
#: ~1e-9 mm whatever the CPU)
PRIOR_STEP = 1e-2
#: Gauss–Newton polish of a plain fit: at most this many steps, until no parameter moves by
#: more than POLISH_TOL (mm, deg, or prior σ units) or the steps stop shrinking (the residuals'
#: rounding floor)
POLISH_STEPS = 8
POLISH_TOL = 1e-10


def _fit(r, x0: Array, loss: str, f_scale: float, steps: Array | float = JAC_STEP) -> Array:
    sol = optimize.least_squares(
        r, x0, loss=loss, f_scale=f_scale, method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200
    )
    x = np.asarray(sol.x, dtype=float)
    return _polish(r, x, steps) if loss == "linear" else x


def _polish(r, x: Array, steps: Array | float = JAC_STEP) -> Array:
    """Gauss–Newton steps with a central-difference Jacobian from a least-squares solution.

    trf with its forward-difference Jacobian stops on its cost tolerance while the gradient
    of the refinement is still ~0.04: along the prior's weak directions that leaves the
    solution ~1e-4 mm from the minimum, and *where* it stops depends on the CPU's rounding
    (different BLAS kernels gave different fixtures). These steps go to the minimum itself.
    """
    last = np.inf
    for _ in range(POLISH_STEPS):
        step = np.linalg.lstsq(_jac(r, x, steps), -r(x), rcond=None)[0]
        size = float(np.max(np.abs(step)))
        if size >= 0.5 * last:  # no longer converging: at the rounding floor, keep the better point
            break
        x = x + step
        if size < POLISH_TOL:
            break
        last = size
    return x


def _jac(r, x: Array, steps: Array | float = JAC_STEP) -> Array:
    """∂r/∂x : (m, n) by central differences, ``steps`` per column (or one for all)."""
    h = np.broadcast_to(np.asarray(steps, dtype=float), x.shape)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h[j]
        cols.append((r(x + e) - r(x - e)) / (2.0 * h[j]))
    return np.stack(cols, axis=-1)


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


def identify_end_effector(inputs: DirectInputs, shots: ToolShots, refine: bool = True) -> EndEffectorFit:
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
        x_start = _fit(r_free, x0, "linear", 1.0)
        x_robust = _fit(r_free, x_start, "soft_l1", 3 * MIN_SCALE)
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
    x = _fit(r_in, x_robust, "linear", 1.0)
    held = base.replace(**dict(zip(FREE, map(float, x))))
    svd, reduced, null = _identifiability(inputs, inliers, held)

    def solve(kept: ToolShots, x_kept: Array) -> _Solution:
        if refine:
            return _refine(inputs, kept, x_kept)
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
        x = _fit(_residual_fn(inputs, inliers, FREE, base), x, "linear", 1.0)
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


def _held_solution(inputs: DirectInputs, inliers: ToolShots, x: Array, r_in) -> _Solution:
    """Groups 1–4 held: the shots' noise plus groups 1–4's covariance through the fit."""
    model = inputs.model().replace(**dict(zip(FREE, map(float, x))))
    J = _jac(r_in, x)
    res_in = r_in(x)
    sigma2 = float(res_in @ res_in / max(len(res_in) - len(FREE), 1))
    N_inv = np.linalg.inv(J.T @ J)
    A = N_inv @ J.T  # δx = −A δr
    J_u = _input_jacobian(inputs, inliers, model)
    cov_noise = np.asarray(sigma2 * N_inv, dtype=np.float64)
    cov = np.asarray(cov_noise + A @ J_u @ inputs.cov @ J_u.T @ A.T, dtype=np.float64)
    return _Solution(model, inputs.u, cov, cov_noise, float(np.sqrt(sigma2)), {}, np.zeros((0, 0)))


def _refine(inputs: DirectInputs, inliers: ToolShots, x_held: Array) -> _Solution:
    """Groups 1–6 together: the tool shots, and groups 1–4's direct estimate as a prior.

    u is written as u0 + S ξ with S S^T = C_u (over the directions C_u does not rule out),
    so that the prior is ξ ~ N(0, I) and every unknown is well scaled. The shots are weighted
    by their a-posteriori σ, re-estimated from the refined fit's residuals (twice; the
    degrees of freedom are the tool rows' share of the hat matrix).
    """
    lam, V = np.linalg.eigh(inputs.cov)
    keep = lam > 1e-12 * lam.max()
    S = V[:, keep] * np.sqrt(lam[keep])
    k = int(keep.sum())
    own = {n: inputs.nominal[n] for n in PARAMS}

    def unpack(z: Array) -> tuple[Array, Model]:
        u = inputs.u + S @ z[:k]
        model = inputs.model(u).replace(**own).replace(**dict(zip(FREE, map(float, z[k:]))))
        return u, model

    def tool_residuals(z: Array) -> Array:
        u, model = unpack(z)
        return (inputs.measured_0(inliers, u) - predict_0(model, inliers)).ravel()

    z = np.concatenate([np.zeros(k), x_held])
    steps = np.concatenate([np.full(k, PRIOR_STEP), np.full(len(x_held), JAC_STEP)])
    r_held = tool_residuals(z)
    sigma = max(MIN_SCALE, float(np.sqrt(r_held @ r_held / max(len(r_held) - len(FREE), 1))))
    for _ in range(2):

        def whitened(zz: Array, s: float = sigma) -> Array:
            return np.concatenate([tool_residuals(zz) / s, zz[:k]])

        z = _fit(whitened, z, "linear", 1.0, steps)
        J = _jac(whitened, z, steps)
        cov_z = np.linalg.inv(J.T @ J)
        n_tool = len(r_held)
        hat = float(np.einsum("ij,jk,ik->", J[:n_tool], cov_z, J[:n_tool]))
        r_tool = tool_residuals(z)
        sigma = max(MIN_SCALE, float(np.sqrt(r_tool @ r_tool / max(n_tool - hat, 1.0))))
    whitened_final = lambda zz: np.concatenate([tool_residuals(zz) / sigma, zz[:k]])  # noqa: E731
    J = _jac(whitened_final, z, steps)
    cov_z = np.linalg.inv(J.T @ J)
    u, model = unpack(z)
    cov_x = np.asarray(cov_z[k:, k:], dtype=np.float64)
    # what the shots alone would leave: the same fit without the prior's rows, groups 1–4 held
    J_x = J[: len(r_held), k:] * sigma
    cov_noise = np.asarray(sigma**2 * np.linalg.inv(J_x.T @ J_x), dtype=np.float64)

    # groups 1–4 and 5–6 together, so that their correlations stay (the prediction needs them)
    def estimated(b: Sequence[Array]) -> Array:
        m = unpack(b[0])[1]
        return np.array([m[n] for n in (*DIRECT_NAMES, *FREE)])

    G = jacobian(estimated, [z], 0, 1e-6)
    refined_cov = np.asarray(G @ cov_z @ G.T, dtype=np.float64)
    refined = {n: model[n] for n in DIRECT_NAMES}
    return _Solution(model, u, cov_x, cov_noise, sigma, refined, refined_cov)


def _identifiability(inputs: DirectInputs, shots: ToolShots, fitted: Model) -> tuple[SVDReport, SVDReport, Array]:
    """SVD over all of groups 5 and 6, the convention's check, and the SVD over the free ones."""
    r_all = _residual_fn(inputs, shots, PARAMS, fitted)
    J_all = _jac(r_all, np.array([fitted[n] for n in PARAMS]))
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
