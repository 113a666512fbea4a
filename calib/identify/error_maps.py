"""The joints' error maps (:mod:`calib.error_maps`) from the sweeps, judged by the data, and
the table of every map (the carriage's is fitted in the end-effector refinement:
:mod:`calib.identify.carriage_map`).

**The joints** (joints/<mech>_<q>): while q sweeps, every nest fixed to the driven link turns
on its circle (the circle fit of :mod:`calib.identify.axes`) by q plus the transmission error.
Each shot's angle on its circle, less the commanded travel from home, is the error plus a
constant per nest. The nests of one pose share that pose's joint jitter, so they are first
made one angle per pose (each nest's constant taken out, weighted by r²: the angle's noise is
σ / r); the harmonics 1 … H of the commanded angle are fitted to those, and H is picked over
0 … :data:`MAX_HARMONIC` by the Bayesian information criterion (n poses, k = 1 + 2H).

**The link sessions join them**: the driven link's nests turn about the same joint in its
mechanism's link session, over another range of the joint (±55° about home), and their angles
on the sweep's circles are more poses of the same map (:func:`joint_map`'s ``links``).

A map that the criterion rejects is zero, so a robot that is exactly its model keeps its
model (docs/METHOD.md, "Error maps"). The end-effector fit may refine these maps with the tool
shots (:mod:`calib.identify.joint_refit`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import key_joint, key_mechanism, pose_rows
from calib.error_maps import CARRIAGE_TERMS, MAP_JOINTS, ErrorMaps, GuideMap, JointMap
from calib.fit.quantiles import chi2_ppf
from calib.identify.axes import AxisEstimate
from calib.identify.sweep_angles import check_pose_angles
from calib.identify.topology import DRIVEN, joint_role
from calib.model import Model

Array = NDArray[np.float64]

#: the highest harmonic of a joint's transmission error (per turn): once and twice, as gears
#: and encoders err; a third over a 130° sweep is too close to the first two to tell apart
MAX_HARMONIC = 2
#: each harmonic coefficient's prior standard deviation (deg)
HARMONIC_PRIOR = 0.005
#: shots per coefficient a fit needs at least before a higher order is tried
SHOTS_PER_TERM = 3
#: a joint map the criterion chose is kept only if its coefficients stand out of their whole
#: uncertainty (the noise and the circles' centres) at this level (Wald test)
MAP_ALPHA = 1e-3
#: the nests a joint map uses: those whose angle variance is within this factor of the best's
NOISIER = 4.0


@dataclass(frozen=True)
class MapFit:
    """One joint map's fit: ``map`` (``q2`` …), the harmonics the criterion chose, the
    coefficients with their standard uncertainties, and the residual RMS of the angles without
    the map and with it (deg)."""

    map: str
    order: int
    terms: tuple[str, ...]
    value: tuple[float, ...]
    std: tuple[float, ...]
    rms_without: float
    rms_with: float
    n: int
    unit: str
    #: the data, one per pose: the commanded angle (deg), the angle's deviation from the commanded
    #: travel with the fit's constant taken out (deg), and what the map leaves of it (deg)
    q: Array = field(default_factory=lambda: np.zeros(0), compare=False)
    deviation: Array = field(default_factory=lambda: np.zeros(0), compare=False)
    residual: Array = field(default_factory=lambda: np.zeros(0), compare=False)
    #: the coefficients' covariance (deg², in the order of ``terms``)
    cov: Array = field(default_factory=lambda: np.zeros((0, 0)), compare=False)
    #: of a map the tool shots refined (:mod:`calib.identify.joint_refit`): how many directions
    #: of its coefficients the data determine rather than the prior; None for a sweep's own map
    determined: int | None = None


def _bic(rss: float, m: int, k: int) -> float:
    return m * np.log(max(rss, 1e-300) / m) + k * np.log(m)


def _lsq(A: Array, b: Array) -> tuple[Array, Array, float]:
    """Least squares ``A x ≈ b`` (columns of b fitted alike): x, its covariance per unit
    variance (AᵀA)⁻¹, and the residual sum of squares."""
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ x
    return np.asarray(x, dtype=np.float64), np.asarray(np.linalg.pinv(A.T @ A), dtype=np.float64), float(np.sum(r**2))


def harmonics(q_deg: Array, H: int) -> Array:
    """``(n, 2H)``: sin(h q), cos(h q) for h = 1 … H, interleaved (the columns of a joint map's
    coefficients, in the order of :attr:`MapFit.terms`).

    >>> harmonics(np.array([90.0]), 1).round(12).tolist()
    [[1.0, 0.0]]
    """
    a = np.radians(q_deg)[:, None] * np.arange(1, H + 1)
    return np.stack([np.sin(a), np.cos(a)], axis=-1).reshape(len(q_deg), 2 * H)


def nest_angles(pts: Array, estimate: AxisEstimate, reference: Array | None = None) -> tuple[Array, Array, Array]:
    """Each point's angle on the estimate's circle and how the circle's centre error moves it.

    ``reference`` : (3,) the point the angles are measured from (default: the first point).

    Returns
    -------
    phi : (n,) the angle (deg) from the reference, in the sense of the circle's normal.
    d_centre : (n, 2) ∂phi/∂(centre along e1, e2) (deg/mm), e1 towards the reference and
        e2 = normal × e1: a centre off by δ turns the angle by ``d_centre @ δ``.
    C_centre : (2, 2) the centre's covariance in (e1, e2) (mm²), from the circle fit.
    """
    n = estimate.normal / np.linalg.norm(estimate.normal)
    flat = lambda p: p - np.outer(p @ n, n)  # noqa: E731
    d = flat(pts - estimate.centre)
    ref = d[0] if reference is None else flat(np.atleast_2d(np.asarray(reference) - estimate.centre))[0]
    e1 = ref / np.linalg.norm(ref)
    e2 = np.cross(n, e1)
    a = np.arctan2(d @ e2, d @ e1)
    r = np.linalg.norm(d, axis=1)
    # the point seen from a centre moved by δ: its angle changes by −(δ · tangent) / r
    d_centre = np.degrees(np.column_stack([np.sin(a), -np.cos(a)]) / r[:, None])
    E = np.stack([e1, e2])
    C = E @ np.asarray(estimate.cov, dtype=float)[:3, :3] @ E.T
    return np.degrees(np.unwrap(a)), d_centre, C


def same_base(sweep: pd.DataFrame, link: pd.DataFrame) -> bool:
    """Whether a link session's poses hold q1 where the sweep's do (then the driven link's nests
    turn on the sweep's circles)."""
    q1 = sweep["q1"].to_numpy(dtype=float)
    return bool(len(q1)) and bool(np.allclose(link["q1"].to_numpy(dtype=float), q1[0], rtol=0.0, atol=1e-9))


def joint_map(
    session: pd.DataFrame,
    key: str,
    estimates: Sequence[AxisEstimate],
    mech: str,
    home: float,
    links: Sequence[pd.DataFrame] = (),
) -> tuple[JointMap, MapFit] | None:
    """The swept joint's transmission error from its sweep (module docstring); None when no
    nest of the driven link was fitted. ``key``: the session (``joints/m1_q2``).

    ``links``: the mechanism's link sessions (registered). The driven link's nests turn there
    too, about the same axis, over the link session's range of the joint: their angles on the
    sweep's circles join the sweep's, pose by pose, where q1 is the sweep's.
    """
    joint = str(key_joint(key))
    axis = f"{DRIVEN[joint_role(mech, joint)]}{mech[1]}"
    sweep = pose_rows(session)
    # every pose of the sweep and of the link sessions, numbered one after the other (a slot)
    parts = [sweep.assign(slot=sweep["pose"].astype(np.int64))]
    for link in links:
        rows = pose_rows(link)
        if len(rows) and joint in rows and same_base(sweep, rows):
            start = int(max(p["slot"].max() for p in parts)) + 1
            parts.append(rows.assign(slot=start + pd.factorize(rows["pose"], sort=True)[0]))
    df = pd.concat(parts, ignore_index=True)
    poses = np.sort(df["slot"].unique())
    q_pose = df.groupby("slot")[joint].first().reindex(poses).to_numpy(dtype=float)
    columns, gains, centres, noise, radii = [], [], [], [], []
    for e in estimates:
        if e.joint != axis or e.frame != "L":
            continue
        own = sweep[sweep["target"] == e.nest].sort_values("pose", kind="stable")
        if len(own) < 2 * SHOTS_PER_TERM:
            continue
        first = own[["x", "y", "z"]].to_numpy(dtype=float)[0]
        q0 = float(own[joint].iloc[0])
        devs: list[Array] = []
        grads: list[Array] = []
        slots: list[NDArray[np.int64]] = []
        sign = 0.0
        for part in parts:
            rows = part[part["target"] == e.nest].sort_values("slot", kind="stable")
            if not len(rows):
                continue
            phi, d_centre, C = nest_angles(rows[["x", "y", "z"]].to_numpy(dtype=float), e, first)
            travel = rows[joint].to_numpy(dtype=float) - q0
            if not sign:  # the sweep's (it comes first): the sense of the circle's normal
                sign = 1.0 if float(np.dot(phi, travel)) >= 0 else -1.0
            dev = sign * phi - travel
            if devs:  # a whole turn apart is the same angle: nearest the sweep's
                dev = dev - 360.0 * np.round((np.median(dev) - np.median(devs[0])) / 360.0)
            devs.append(dev)
            grads.append(sign * d_centre)
            slots.append(rows["slot"].to_numpy())
        at = pd.Index(np.concatenate(slots))
        columns.append(pd.Series(np.concatenate(devs), index=at).reindex(poses).to_numpy())
        gains.append(pd.DataFrame(np.concatenate(grads), index=at).reindex(poses).to_numpy())
        centres.append(C)
        noise.append(np.degrees(e.rms / e.radius) ** 2)
        radii.append(e.radius)
    if not columns:
        return None
    # one angle per pose (its nests share the joint's jitter): the nests' mean, each nest's
    # own zero taken out, weighted by its angle's variance, the shot noise's and its centre's
    R = np.column_stack(columns)  # (poses, nests), NaN where a nest was not shot
    G = np.stack(gains, axis=1)  # (poses, nests, 2)
    v = np.array(noise) + np.array(
        [float(np.nanmean(np.einsum("pi,ij,pj->p", g, c, g))) for g, c in zip(gains, centres)]
    )
    # a nest whose angle is much noisier than the best one's adds little and risks much: its
    # circle's centre error, tens of mdeg at a short radius, is a smooth error of the map's size
    near = v <= NOISIER * v.min()
    R, G, v = R[:, near], G[:, near], v[near]
    centres = [c for c, k in zip(centres, near, strict=True) if k]
    radius = float(np.max(np.asarray(radii)[near]))
    ref = int(np.argmin(v))
    R = R - np.nanmean(R - R[:, [ref]], axis=0)
    W = np.where(np.isnan(R), 0.0, 1.0 / v)
    seen = W.sum(axis=1) > 0
    W = W[seen] / W[seen].sum(axis=1, keepdims=True)
    r = np.sum(np.nan_to_num(R[seen]) * W, axis=1)
    G = np.nan_to_num(G[seen])
    q_all = q_pose[seen]
    n = len(r)
    design = lambda H: np.column_stack([np.ones(n), harmonics(q_all, H)])  # noqa: E731
    best: tuple[float, int] = (np.inf, 0)
    for H in range(0, MAX_HARMONIC + 1):
        if n < SHOTS_PER_TERM * (1 + 2 * H):
            break
        best = min(best, (_bic(_lsq(design(H), r)[2], n, 1 + 2 * H), H))
    H = best[1]
    A = design(H)
    s2 = _lsq(A, r)[2] / max(n - 1 - 2 * H, 1)
    # over 130° the harmonics are far from orthogonal: a prior on each coefficient (a
    # transmission error is a few mdeg) keeps them from cancelling at tens of mdeg, which
    # the map would then show beyond the sweep
    P = np.diag([0.0, *np.full(2 * H, s2 / HARMONIC_PRIOR**2)])
    N_inv = np.linalg.inv(A.T @ A + P)
    B = N_inv @ A.T  # x = B r
    x = B @ r
    rss = float(np.sum((r - A @ x) ** 2))
    # the circles' centre errors are the same at every pose of a nest: a smooth error of its
    # angle, which the harmonics would take for the joint's
    cov = s2 * N_inv
    for k, C in enumerate(centres):
        BG = B @ (W[:, [k]] * G[:, k, :])
        cov = cov + BG @ C @ BG.T
    coef, C_coef = x[1:], cov[1:, 1:]
    if H and float(coef @ np.linalg.solve(C_coef, coef)) < chi2_ppf(1 - MAP_ALPHA, 2 * H):
        H, coef, C_coef = 0, coef[:0], C_coef[:0, :0]
    std = np.sqrt(np.diag(C_coef))
    terms = tuple(f"{f}{h}" for h in range(1, H + 1) for f in ("sin", "cos"))
    rms_with = float(np.sqrt(rss / n)) if H else float(np.sqrt(np.sum((r - r.mean()) ** 2) / n))
    offset = float(x[0]) if H else float(r.mean())
    after = r - A @ x if H else r - offset
    where = df.groupby("slot")[["session", "pose", "log_line"]].first().reindex(poses)[seen]
    check_pose_angles(
        after, where["session"].tolist(), where["pose"].to_numpy(), where["log_line"].to_numpy(), radius, key
    )
    fit = MapFit(
        joint,
        H,
        terms,
        tuple(map(float, coef)),
        tuple(map(float, std)),
        float(np.sqrt(np.sum((r - r.mean()) ** 2) / n)),
        rms_with,
        n,
        "deg",
        q_all,
        r - offset,
        after,
        C_coef,
    )
    span = (float(q_all.min()), float(q_all.max()))
    return JointMap(float(home), tuple(map(float, coef[0::2])), tuple(map(float, coef[1::2])), span), fit


def joint_maps(
    sessions: Mapping[str, pd.DataFrame],
    axes: Mapping[str, Sequence[AxisEstimate]],
    home: Mapping[str, float],
    links: Mapping[str, pd.DataFrame] | None = None,
) -> tuple[dict[str, JointMap], list[MapFit]]:
    """Every swept joint's map: ``sessions`` and ``axes`` by sweep session key (``joints/…``);
    ``links``: the link sessions by key, each joining its mechanism's sweeps (:func:`joint_map`)."""
    maps, fits = {}, []
    for key in sorted(axes):
        joint, mech = str(key_joint(key)), str(key_mechanism(key))
        own = [df for k, df in sorted((links or {}).items()) if key_mechanism(k) == mech]
        made = joint_map(sessions[key], key, axes[key], mech, home[joint], own)
        if made is not None:
            maps[joint], fit = made
            fits.append(fit)
    return maps, fits


def with_joint_maps(
    nominal: Model,
    sessions: Mapping[str, pd.DataFrame],
    axes: Mapping[str, Sequence[AxisEstimate]],
    links: Mapping[str, pd.DataFrame] | None = None,
) -> tuple[Model, list[MapFit]]:
    """``nominal`` carrying the joint maps of the sweeps among ``sessions`` (registered session
    tables by key; ``axes``: each session's circle fits; ``links``: the link sessions, by key),
    and their fits."""
    sweeps = {k: a for k, a in axes.items() if key_joint(k) is not None}
    joints, fits = joint_maps(sessions, sweeps, nominal.home, links)
    return nominal.with_maps(ErrorMaps(nominal.maps.guide, joints)), fits


#: the ``endeffector/maps.parquet`` columns (its schema: calib.schema_declarations)
TABLE_COLUMNS = ("map", "term", "value", "std", "unit", "order")
#: the carriage's rows of that table, by the series of :data:`calib.error_maps.CARRIAGE_TERMS`
CARRIAGE_MAPS = tuple(f"carriage {t}" for t in CARRIAGE_TERMS)


def maps_table(maps: ErrorMaps, carriage_cov: Array | None = None, joint_fits: Sequence[MapFit] = ()) -> pd.DataFrame:
    """The ``endeffector/maps`` artifact: one row per coefficient (``P1`` … of a carriage series,
    ``sin1``, ``cos1`` … of a joint), with its standard uncertainty, and the rows that place
    each map (``centre``, ``half``, ``home`` of the carriage; ``home``, ``span_low``,
    ``span_high`` of a joint, and ``determined`` of a joint map the tool shots refined: how many
    directions of its coefficients the data determine, :attr:`MapFit.determined`). ``order``:
    the degree or the harmonics the criterion chose.

    ``carriage_cov``: the fitted series' coefficients' covariance, series by series
    (:func:`calib.identify.carriage_map.carriage_maps` order); ``joint_fits``: the joints' fits.
    """
    g = maps.guide
    rows: list[dict] = []
    fitted = [i for i, c in enumerate(g.series) if len(c) > 1]
    degree = max((len(g.series[i]) - 1 for i in fitted), default=0)
    std = np.sqrt(np.diag(carriage_cov)) if carriage_cov is not None and carriage_cov.size else None
    for name, value in (("centre", g.centre), ("half", g.half), ("home", g.home)):
        rows.append({"map": "carriage", "term": name, "value": value, "std": np.nan, "unit": "mm", "order": degree})
    first = 0  # the series' first coefficient in carriage_cov: each series has its own degree
    for i in fitted:
        unit, own = ("mm" if i < 3 else "deg"), len(g.series[i]) - 1
        for d, value in enumerate(g.series[i][1:], start=1):
            s = float(std[first + d - 1]) if std is not None else np.nan
            rows.append(
                {"map": CARRIAGE_MAPS[i], "term": f"P{d}", "value": value, "std": s, "unit": unit, "order": own}
            )
        first += own
    by_joint = {f.map: f for f in joint_fits}
    for joint, m in maps.joints.items():
        fit = by_joint.get(joint)
        H = len(m.sin)
        for name, value in (("home", m.home), ("span_low", m.span[0]), ("span_high", m.span[1])):
            rows.append({"map": joint, "term": name, "value": value, "std": np.nan, "unit": "deg", "order": H})
        if fit is not None and fit.determined is not None:
            row = {"map": joint, "term": "determined", "value": fit.determined, "std": np.nan, "unit": "", "order": H}
            rows.append(row)
        for h in range(H):
            for kind, value in (("sin", m.sin[h]), ("cos", m.cos[h])):
                s = np.nan if fit is None else fit.std[fit.terms.index(f"{kind}{h + 1}")]
                rows.append(
                    {"map": joint, "term": f"{kind}{h + 1}", "value": value, "std": s, "unit": "deg", "order": H}
                )
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def maps_from_table(df: pd.DataFrame) -> ErrorMaps:
    """Inverse of :func:`maps_table` (the uncertainties aside)."""
    value = {(str(r.map), str(r.term)): float(r.value) for r in df.itertuples(index=False)}
    series: list[tuple[float, ...]] = []
    for name in CARRIAGE_MAPS:
        terms = sorted((int(t[1:]), v) for (m, t), v in value.items() if m == name)
        series.append((0.0, *(v for _, v in terms)) if terms else ())
    guide = GuideMap()
    if ("carriage", "half") in value:
        guide = GuideMap(value["carriage", "centre"], value["carriage", "half"], value["carriage", "home"], *series)
    joints = {}
    for joint in sorted({str(m) for m in df["map"] if str(m) in MAP_JOINTS}):
        H = sum(1 for (m, t) in value if m == joint and t.startswith("sin"))
        joints[joint] = JointMap(
            value[joint, "home"],
            tuple(value[joint, f"sin{h}"] for h in range(1, H + 1)),
            tuple(value[joint, f"cos{h}"] for h in range(1, H + 1)),
            (value[joint, "span_low"], value[joint, "span_high"]),
        )
    return ErrorMaps(guide, joints)
