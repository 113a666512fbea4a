"""Joint points A…E of one mechanism in Φ_0, combined over sessions by covariance."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.identify.propagate import jacobian, propagate
from calib.identify.stations import Station, perturb
from calib.identify.world import VECTOR, WorldFrame
from calib.list_columns import array_to_list, list_to_array
from calib.model import Model
from calib.rotations import apply
from calib.settings import DEFAULTS

if TYPE_CHECKING:  # the sweeps' estimates; not imported at run time: the circle fits need scipy.optimize
    from calib.identify.axes import AxisEstimate

Array = NDArray[np.float64]
POINTS = ("A", "B", "C", "D", "E")
#: an estimate this far (squared Mahalanobis distance, 2 dof) from its joint's combined point
#: is not noise (p ≈ 2e-9 at the default 40): a nest listed under the wrong link, or a session
#: from another set-up. The workflow's max_chi2; its default is the settings schema's.
MAX_CHI2 = DEFAULTS.max_chi2


class JointError(ValueError):
    """A mechanism whose sessions do not determine every joint point."""


@dataclass(frozen=True)
class JointPoints:
    """A_i … E_i at the home pose as (y, z) in the mechanism's plane x_0 = ``x_plane``.

    Attributes
    ----------
    mechanism : ``"m1"`` or ``"m2"``.
    x_plane : x_0 of the mechanism's mid-plane at home (nominal d_ei + q1_home + dq1), mm.
    yz : (5, 2) A … E.
    cov : (10, 10) over (A_y, A_z, B_y, …, E_z), including the world frame's uncertainty.
    normals : (5, 3) mean fitted axis direction per joint, in Φ_0.
    estimates : one row per nest estimate: joint, session, nest, frame, y, z, std_y, std_z,
        weight (its share of the combined point's information), chi2 (its squared
        Mahalanobis distance from the combined point).
    d_world : (10, 12) ∂yz/∂(world vector, :data:`calib.identify.world.VECTOR`): how the points
        move with the world frame, so that a later stage can rebuild their correlation with the
        world frame and with the other mechanism (both share its uncertainty). Zeros when unknown.
    """

    mechanism: str
    x_plane: float
    yz: Array
    cov: Array
    normals: Array
    estimates: pd.DataFrame
    d_world: Array = field(default_factory=lambda: np.zeros((10, len(VECTOR))))

    def point(self, name: str) -> Array:
        """(y, z) of ``"A"`` … ``"E"``."""
        return self.yz[POINTS.index(name)]

    def to_table(self) -> pd.DataFrame:
        """The ``joints`` artifact (:mod:`calib.schemas`): one row per coordinate ``A_y`` … ``E_z``
        with its covariance row, its joint's mean normal and its ∂/∂(world vector) as lists."""
        labels = [f"{p}_{c}" for p in POINTS for c in "yz"]
        return pd.DataFrame(
            {
                "mechanism": self.mechanism,
                "quantity": labels,
                "value": self.yz.ravel(),
                "std": np.sqrt(np.diag(self.cov)),
                "x_plane": self.x_plane,
                "cov": array_to_list(self.cov),
                "normal": array_to_list(np.repeat(self.normals, 2, axis=0)),
                "dworld": array_to_list(self.d_world),
            }
        )

    @classmethod
    def from_tables(cls, table: pd.DataFrame, estimates: pd.DataFrame) -> JointPoints:
        """Inverse of :meth:`to_table` (with the estimates table)."""
        labels = [f"{p}_{c}" for p in POINTS for c in "yz"]
        t = table.set_index("quantity").loc[labels]
        return cls(
            str(table["mechanism"].iloc[0]),
            float(t["x_plane"].iloc[0]),
            t["value"].to_numpy(dtype=float).reshape(5, 2),
            list_to_array(t["cov"], len(labels)),
            list_to_array(t["normal"], 3)[::2],
            estimates,
            list_to_array(t["dworld"], len(VECTOR)),
        )


def check_nests_shot(estimates: Sequence[AxisEstimate], layout: Mapping[str, Sequence[str]], mech: str) -> None:
    """Every nest campaign.yaml lists for mechanism ``mech`` gave at least one axis estimate.

    A listed nest that no session shot is a typo in campaign.yaml or a nest that came off:
    either way the campaign is not what its file says.
    """
    seen = {e.nest for e in estimates}  # every listed nest is traced in some sweep
    missing = [(link, n) for link, names in layout.items() for n in names if n not in seen]
    if missing:
        lines = [
            f"campaign.yaml: nests.{mech}.{link}: nest {n!r} is never shot (in no sweep or link session of "
            f"{mech}): a typo in campaign.yaml, or a nest that came off?"
            for link, n in missing
        ]
        raise JointError("\n".join(lines))


def _on_plane(T_0_L: Array, centre: Array, normal: Array, x_plane: float) -> Array:
    """(y, z) where the axis (centre, normal) in Φ_L crosses the plane x_0 = x_plane."""
    c = apply(T_0_L, centre)
    n = T_0_L[:3, :3] @ normal
    if abs(n[0]) < 0.5:
        raise JointError(f"a fitted joint axis is far from parallel to x_0 (direction {np.round(n, 3)} in Φ_0)")
    return (c + (x_plane - c[0]) / n[0] * n)[1:]


def _own_covariance(e: AxisEstimate, T_0_L: Array, x_plane: float) -> Array:
    """(2, 2) covariance of one estimate's (y, z) from its fit and its home frame (world fixed)."""
    blocks, covs = [np.concatenate([e.centre, e.normal])], [e.cov]
    if e.home is not None:
        blocks.append(e.home.ravel())
        covs.append(e.home_sigma**2 * np.eye(9))

    def g(b: Sequence[Array]) -> Array:
        axis = e.axis_in_tracker(b[0], e.home_frame(b[1]) if len(b) > 1 else None)
        return _on_plane(T_0_L, axis[:3], axis[3:], x_plane)

    return propagate(g, blocks, covs, [1e-4] * len(blocks))[1]


#: a session whose joint axes (or link frames) lie further below the plate than this (mm, Φ_0)
#: is no measurement of the robot, which stands above it: its coordinates are mirrored
BELOW_PLATE = 20.0


def _check_side(ests: Sequence[AxisEstimate], T_0_L: Array) -> None:
    """Stop when a session's estimates lie below the plate: a mirrored export (two axes
    swapped, or a left-handed frame), which the three reference nests register as well as a
    true one (a reflected triangle is a rotated one), so that nothing else sees it."""
    heights: dict[str, list[float]] = {}
    for e in ests:
        pts = e.centre[None, :] if e.frame == "L" or e.home is None else e.home
        heights.setdefault(e.session, []).extend(apply(T_0_L, np.asarray(pts, dtype=float))[:, 2].tolist())
    for session, z in heights.items():
        if float(np.median(z)) < -BELOW_PLATE:
            raise JointError(
                f"{session}.tracker.csv: its joint axes lie {-float(np.median(z)):.0f} mm below the plate (z in Φ_0, "
                "the median), where the robot never is: the file's coordinates look mirrored (two axes swapped, or "
                "a left-handed export). Check the tracker software's export of this session"
            )


def joint_points(
    world: WorldFrame,
    estimates: Sequence[AxisEstimate],
    nominal: Model,
    mech: str,
    max_chi2: float = MAX_CHI2,
    stations: Mapping[str, Station] | None = None,
) -> JointPoints:
    """Combine every axis estimate of mechanism ``mech`` into A … E in Φ_0.

    Each estimate's (y, z) on the mechanism plane gets a 2×2 covariance from its own fit
    and home frame; estimates of the same point are averaged with their inverses as weights
    (so a short arc, such as D from a q_a sweep, counts for little beside the link session).
    The combined points' covariance is propagated, with those weights held fixed, from the
    independent inputs: the world vector, each link session's home-frame shots (shared by
    the estimates made in that frame), the registration of each session the tracker was
    re-stationed for (``stations``, by session key: shared by that session's estimates) and
    every estimate's (centre, normal).
    """
    i = mech[1]
    x_plane = nominal[f"d_e{i}"] + nominal.home["q1"] + nominal["dq1"]
    ests = [e for e in estimates if e.joint[-1] == i]
    missing = [p for p in POINTS if not any(e.joint == f"{p}{i}" for e in ests)]
    if missing:
        raise JointError(
            f"mechanism {mech}: no estimate of {[p + i for p in missing]} "
            "(A, C need sweeps of both proximal joints; E a links/ session)"
        )
    T0 = world.T_0_L()
    _check_side(ests, T0)
    homes = {e.home_key: e for e in ests if e.home_key is not None}
    home_keys = list(homes)
    single = [_own_covariance(e, T0, x_plane) for e in ests]
    W: list[NDArray[np.floating]] = [np.linalg.inv(C) for C in single]
    groups = {p: [k for k, e in enumerate(ests) if e.joint == f"{p}{i}"] for p in POINTS}
    info = {p: np.sum([W[k] for k in ks], axis=0) for p, ks in groups.items()}
    gain = [np.linalg.solve(info[e.joint[0]], W[k]) for k, e in enumerate(ests)]
    n_h = len(home_keys)
    moved = {k: st for k, st in (stations or {}).items() if st.registered and any(e.session == k for e in ests)}
    moved_keys = list(moved)
    n_s = len(moved_keys)

    def term(k: int, v: Array, T: Array, frames: Mapping[str, Array], registration: Mapping[str, Array]) -> Array:
        """Estimate k's part of the joint points ``(10,)``, for its axis ``v`` in its frame."""
        e = ests[k]
        axis = e.axis_in_tracker(v, frames[e.home_key] if e.home_key else np.eye(4))
        if e.session in registration:
            c, n = perturb(moved[e.session], axis[:3], registration[e.session], axis[3:])
            axis = np.concatenate([c, n])
        out = np.zeros((5, 2))
        out[POINTS.index(e.joint[0])] = gain[k] @ _on_plane(T, axis[:3], axis[3:], x_plane)
        return out.ravel()

    def parts(b: Sequence[Array]) -> tuple[Array, dict[str, Array], dict[str, Array]]:
        frames = {h: homes[h].home_frame(v) for h, v in zip(home_keys, b[1 : 1 + n_h])}
        return world.T_0_L(b[0]), frames, dict(zip(moved_keys, b[1 + n_h : 1 + n_h + n_s]))

    def f(b: Sequence[Array]) -> Array:
        T, frames, registration = parts(b)
        first = 1 + n_h + n_s
        return np.sum([term(k, b[first + k], T, frames, registration) for k in range(len(ests))], axis=0)

    blocks = (
        [world.vector]
        + [homes[h].home.ravel() for h in home_keys]  # type: ignore[union-attr]
        + [np.zeros(6) for _ in moved_keys]
        + [np.concatenate([e.centre, e.normal]) for e in ests]
    )
    covs = (
        [world.cov]
        + [homes[h].home_sigma ** 2 * np.eye(9) for h in home_keys]
        + [moved[k].cov for k in moved_keys]
        + [e.cov for e in ests]
    )
    steps = [1e-5] + [1e-4] * n_h + [1e-7] * n_s + [1e-4] * len(ests)

    at_estimate = parts(blocks)

    def own_term(k: int) -> Callable[[Array], Array]:
        """Estimate k's term as a function of its own axis: the one term its block moves."""
        return lambda v: term(k, v, *at_estimate)

    value, cov = propagate(f, blocks, covs, steps, {1 + n_h + n_s + k: own_term(k) for k in range(len(ests))})
    d_world = jacobian(f, blocks, 0, steps[0])
    yz = value.reshape(5, 2)
    table = _estimate_table(mech, ests, T0, x_plane, yz, single, W, info)
    _check_consistency(table, yz, max_chi2)
    return JointPoints(mech, x_plane, yz, cov, _mean_normals(ests, groups, T0), table, d_world)


def _estimate_table(
    mech: str,
    ests: Sequence[AxisEstimate],
    T0: Array,
    x_plane: float,
    yz: Array,
    single: Sequence[Array],
    W: Sequence[NDArray[np.floating]],
    info: Mapping[str, NDArray[np.floating]],
) -> pd.DataFrame:
    """One row per estimate: where it puts its joint, its σ, weight share and χ² to the combination."""
    rows = []
    for k, e in enumerate(ests):
        axis = e.axis_in_tracker()
        p = _on_plane(T0, axis[:3], axis[3:], x_plane)
        d = p - yz[POINTS.index(e.joint[0])]
        rows.append(
            {
                "mechanism": mech,
                "joint": e.joint,
                "session": e.session,
                "nest": e.nest,
                "frame": e.frame,
                "y": p[0],
                "z": p[1],
                "std_y": np.sqrt(single[k][0, 0]),
                "std_z": np.sqrt(single[k][1, 1]),
                "weight": float(np.trace(W[k]) / np.trace(info[e.joint[0]])),
                "chi2": float(d @ W[k] @ d),
                "arc_deg": e.arc_deg,
                "rms": e.rms,
                "n_points": e.n_points,
            }
        )
    return pd.DataFrame(rows)


def _mean_normals(ests: Sequence[AxisEstimate], groups: dict[str, list[int]], T0: Array) -> Array:
    """(5, 3) mean axis direction of A … E in Φ_0, each pointing along +x_0."""
    n0 = [T0[:3, :3] @ e.axis_in_tracker()[3:] for e in ests]
    normals = np.array([np.mean([n0[k] * np.sign(n0[k][0]) for k in groups[p]], axis=0) for p in POINTS])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _check_consistency(rows: pd.DataFrame, yz: Array, max_chi2: float) -> None:
    """Refuse estimates of one joint point that disagree far beyond their uncertainties."""
    bad = rows[rows["chi2"] > max_chi2]
    if bad.empty:
        return
    lines = []
    for r in bad.itertuples(index=False):
        p = yz[POINTS.index(r.joint[0])]
        lines.append(
            f"{r.joint} from {r.session} nest {r.nest} (frame {r.frame}) is "
            f"{np.hypot(r.y - p[0], r.z - p[1]):.3f} mm from the combined point (chi2 {r.chi2:.0f} "
            f"> {max_chi2:g})"
        )
    raise JointError(
        "estimates of the same joint point disagree; is every nest listed under the link it is "
        "fixed to in campaign.yaml?\n" + "\n".join(lines)
    )
