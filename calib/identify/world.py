"""Group 1: the world frame Φ_W in the tracker frame, and Φ_0 in Φ_W (docs/MODEL.md §1).

Every fit of the world's shots is robust (:mod:`calib.fit.robust`): the means of the repeated
shots of PW1, PW2, PW3 and of the origin SMR, the plate's plane and the carriage's smooth path
along the guide each
leave out the shots far beyond their residual scale, name them (:attr:`WorldFrame.outliers`)
and stop when there are too many.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from calib.fit import fit_line, fit_plane, frame_from_points
from calib.fit.errors import FitError
from calib.fit.gate import PLATE_FLATNESS, SEATING, judge, judge_groups
from calib.fit.plane import PlaneFit
from calib.fit.rigid import perturb_points
from calib.fit.robust import (
    log_outliers,
    outlier_table,
)
from calib.identify.propagate import propagate
from calib.identify.world_shots import MIN_PLATE, WorldError, WorldShots, world_outliers
from calib.list_columns import array_to_list, list_to_array
from calib.params import BY_NAME, names_in_group
from calib.rotations import euler_xyz_to_matrix, invert, matrix_to_euler_xyz, transform

Array = NDArray[np.float64]
WORLD_PARAMS = names_in_group(1)
#: the world vector: the six group-1 parameters, then a small left perturbation (δt, δr) of T_W_L
VECTOR = [*WORLD_PARAMS, "dt_x", "dt_y", "dt_z", "dr_x", "dr_y", "dr_z"]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorldFrame:
    """Φ_W in Φ_L and Φ_0 in Φ_W with their joint uncertainty.

    Attributes
    ----------
    T_W_L : (4, 4) tracker to world.
    params : x_W … alpha_W (mm, deg).
    cov : (12, 12) over :data:`VECTOR` (mm, deg, mm, rad).
    stats : per-fit quality figures for the report (rms, points, σ per shot).
    outliers : the shots the fits left out (:data:`calib.fit.robust.OUTLIER_COLUMNS`); not
        part of :meth:`to_table` (the stage writes it as ``world.outliers.parquet``).
    """

    T_W_L: Array
    params: Mapping[str, float]
    cov: Array
    stats: Mapping[str, float]
    outliers: pd.DataFrame = field(default_factory=outlier_table, compare=False)

    @property
    def vector(self) -> Array:
        """The world vector at the estimate (perturbation part zero)."""
        return np.array([*(self.params[n] for n in WORLD_PARAMS), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    def T_0_L(self, vector: Array | None = None) -> Array:
        """(4, 4) tracker to Φ_0, for the estimate or a perturbed world vector."""
        v = self.vector if vector is None else np.asarray(vector, dtype=float)
        T_W0 = transform(euler_xyz_to_matrix(*v[3:6]), v[:3])
        dR = Rotation.from_rotvec(v[9:12]).as_matrix()
        T_W_L = transform(dR, v[6:9]) @ self.T_W_L
        return invert(T_W0) @ T_W_L

    def to_table(self) -> pd.DataFrame:
        """The ``world`` artifact (:mod:`calib.schemas`): one row per vector component with its
        unit, value, std and covariance row; T_W_L as 16 more rows (row-major), then the stats."""
        T_rows = [f"T_W_L_{r}{c}" for r in range(4) for c in range(4)]
        stat_rows = [f"stat_{k}" for k in self.stats]
        quantity = [*VECTOR, *T_rows, *stat_rows]
        n_other = len(T_rows) + len(stat_rows)
        return pd.DataFrame(
            {
                "quantity": quantity,
                "unit": [row_unit(q) for q in quantity],
                "value": [*self.vector, *self.T_W_L.ravel(), *self.stats.values()],
                "std": [*np.sqrt(np.diag(self.cov)), *np.full(n_other, np.nan)],
                "cov": [*array_to_list(self.cov), *[None] * n_other],
            }
        )

    @classmethod
    def from_table(cls, df: pd.DataFrame) -> WorldFrame:
        """Inverse of :meth:`to_table`."""
        by = df.set_index("quantity")
        params = {n: float(by.loc[n, "value"]) for n in WORLD_PARAMS}
        cov = list_to_array(by.loc[VECTOR, "cov"], len(VECTOR))
        T = by.loc[[f"T_W_L_{r}{c}" for r in range(4) for c in range(4)], "value"].to_numpy(dtype=float)
        stats = {q[5:]: float(v) for q, v in by["value"].items() if str(q).startswith("stat_")}
        return cls(T.reshape(4, 4), params, cov, stats)


def vector_unit(name: str) -> str:
    """The unit of a component of :data:`VECTOR`: the group-1 parameters', mm for the
    perturbation's translation ``dt_*``, rad for its rotation vector ``dr_*``."""
    if name in BY_NAME:
        return BY_NAME[name].unit
    return {"dt": "mm", "dr": "rad"}[name[:2]]


def row_unit(quantity: str) -> str:
    """The unit of a row of the world table (:meth:`WorldFrame.to_table`)."""
    if quantity.startswith("T_W_L_"):  # the rotation part is a plain number, the translation mm
        r, c = int(quantity[-2]), int(quantity[-1])
        return "mm" if (c == 3 and r < 3) else ""
    if quantity.startswith("stat_"):
        return "mm" if quantity.endswith(("_rms", "_sigma")) else ""
    return vector_unit(quantity)


def _frame_vector(
    T_W_L_ref: Array,
    nests: Sequence[Array],
    plate: Array,
    origin: Array,
    guide: Array,
    guide_q1: Array,
    smr_radius: float,
) -> Array:
    """The world vector computed from (perturbed) shots; the reference T_W_L fixes the perturbation chart."""
    pw = [np.asarray(n).mean(axis=0) for n in nests]  # PW1, PW2, PW3
    T_L_W = frame_from_points(pw[2], pw[0], pw[1])
    T_W_L = invert(T_L_W)
    to_w = lambda p: p @ T_W_L[:3, :3].T + T_W_L[:3, 3]  # noqa: E731
    plate_W, origin_W, guide_W = to_w(plate), to_w(origin), to_w(guide)
    plane = fit_plane(plate_W)
    z0 = plane.normal
    if np.dot(guide_W.mean(axis=0) - plane.point, z0) < 0:
        z0 = -z0  # the guide SMR rides above the plate
    surface = plane.point - smr_radius * z0  # SMR centres sit one radius above the surface
    d = fit_line(guide_W).direction
    q = guide_q1 - guide_q1.mean()
    if np.dot(q, (guide_W - guide_W.mean(axis=0)) @ d) < 0:
        d = -d
    x0 = d - np.dot(d, z0) * z0
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z0, x0)
    o = origin_W.mean(axis=0)
    o = o - np.dot(o - surface, z0) * z0
    angles = matrix_to_euler_xyz(np.column_stack([x0, y0, z0]))
    dR = T_W_L[:3, :3] @ T_W_L_ref[:3, :3].T
    dr = Rotation.from_matrix(dR).as_rotvec()
    dt = T_W_L[:3, 3] - dR @ T_W_L_ref[:3, 3]
    return np.concatenate([o, angles, dt, dr])


def equivalent_plate(spots: Array, plane: PlaneFit, s2: float) -> tuple[Array, float]:
    """Four points ``(4, 3)`` and their noise variance per coordinate that give the plane of
    ``spots (n, 3)`` (``plane``, their fit) and, to first order, the covariance of its offset
    and tilts that the spots give with noise ``s2``: the centroid ± ``sqrt(2 Σu²/n)`` along
    ``u`` and ± ``sqrt(2 Σv²/n)`` along ``v`` (the spots' principal in-plane directions),
    variance ``4 s2 / n``. The offset's variance ``s2/n`` and the tilts' ``s2/Σu²``, ``s2/Σv²``
    (no cross terms) hold for both: about the centroid and the principal axes Σu = Σv = Σuv = 0.

    >>> from calib.fit import fit_plane
    >>> rng = np.random.default_rng(1)
    >>> spots = np.column_stack([rng.uniform(0, 900, 500), rng.uniform(0, 400, 500), rng.normal(0, 0.01, 500)])
    >>> pts, s2v = equivalent_plate(spots, fit_plane(spots), 1e-4)
    >>> round(abs(float(fit_plane(pts).normal @ fit_plane(spots).normal)), 12), round(s2v / 1e-4 * 500, 6)
    (1.0, 4.0)
    """
    n = len(spots)
    d = spots - plane.point
    a = float(np.sqrt(2.0 * np.sum((d @ plane.u) ** 2) / n))
    b = float(np.sqrt(2.0 * np.sum((d @ plane.v) ** 2) / n))
    c, u, v = plane.point, plane.u, plane.v
    return np.stack([c + a * u, c - a * u, c + b * v, c - b * v]), 4.0 * s2 / n


def _judge_plate(plane: PlaneFit, S_rep: Array, noise_dof: int) -> None:
    """Stop when the plate's spots lie further from their plane than the tracker's noise along
    its normal and a plate's flatness allow (:mod:`calib.fit.gate`)."""
    n = plane.normal
    gate = judge(float(np.sum(plane.residuals**2)), plane.n_points - 3, float(n @ S_rep @ n), noise_dof, PLATE_FLATNESS)
    if not gate.passed:
        raise WorldError(
            f"world/plate: the {plane.n_points} spots lie {gate.rms:.4f} mm RMS from their plane, {gate.ratio:.0f}× "
            f"the tracker's noise along its normal ({gate.noise:.4f} mm, from the repeated nest and origin shots); "
            f"the noise and a flatness of {PLATE_FLATNESS} mm allow {gate.allowed:.4f} mm at most: a warped plate, "
            "debris under the SMR, or shots of other points than the plate's top surface?"
        )


def _judge_repeats(groups: dict[str, Array]) -> None:
    """Stop when one world nest's (or the origin's) repeated shots scatter far more than the
    others' (:func:`calib.fit.gate.judge_groups`): the pooled noise would then be that nest's."""
    for name, gate in judge_groups(groups).items():
        if not gate.passed:
            where = "world/origin: the origin SMR's" if name == "origin" else f"world/nests: nest {name}'s"
            raise WorldError(
                f"{where} {len(groups[name])} repeated shots scatter by {gate.rms:.4f} mm per coordinate, "
                f"{gate.ratio:.1f}× the {gate.noise:.4f} mm of the other world nests' and the origin's; the noise "
                f"and {SEATING} mm of reseating allow {gate.allowed:.4f} mm at most: a loose nest, an SMR not "
                "seated, or shots of two different points under one name?"
            )


def _pooled_cov(groups: Sequence[Array]) -> tuple[Array, int]:
    """Within-group covariance (3, 3) of repeated shots, pooled; and its degrees of freedom."""
    dev = np.concatenate([g - g.mean(axis=0) for g in groups])
    dof = sum(len(g) - 1 for g in groups)
    if dof < 3:
        raise WorldError(f"need repeated shots of the world nests and origin to estimate the noise, got {dof} dof")
    return dev.T @ dev / dof, dof


def identify_world(shots: WorldShots, smr_radius: float, stations: Mapping[str, Any] | None = None) -> WorldFrame:
    """World frame, Φ_0 and their covariance, linearised from the shots.

    ``stations`` (session key -> :class:`calib.identify.stations.Station`): the registration
    of world/plate, world/origin and world/guide when the tracker was re-stationed for them;
    its uncertainty is a block of its own in the propagation.

    The shots' outliers are left out first (:func:`world_outliers`; logged as warnings and
    kept in :attr:`WorldFrame.outliers`). Shot noise: the pooled covariance of the repeated
    nest and origin shots for those; for the plate and the guide the a-posteriori variance
    of the plane and line fits (which also absorbs flatness and straightness).
    """
    names = ("PW1", "PW2", "PW3")
    missing = [n for n in names if n not in shots.nests]
    if missing:
        raise WorldError(
            f"world/nests: no shots of {missing} (targets.world in campaign.yaml, in the order PW1, PW2, PW3)"
        )
    if len(shots.plate) < MIN_PLATE:
        raise WorldError(f"world/plate: need at least 6 spots on the plate (docs/CAMPAIGN.md), got {len(shots.plate)}")
    if len(shots.origin) == 0:
        raise WorldError("world/origin: no shot of the origin SMR")
    shots, outliers = world_outliers(shots)
    log_outliers(outliers, log)
    nests = [np.asarray(shots.nests[n], dtype=float) for n in names]
    try:
        ref = invert(frame_from_points(nests[2].mean(0), nests[0].mean(0), nests[1].mean(0)))
        plane = fit_plane(shots.plate)
        line = fit_line(shots.guide)
    except FitError as exc:
        raise WorldError(f"world frame: {exc}") from None
    _judge_repeats(dict(zip(names, nests, strict=True)) | {"origin": shots.origin})
    S_rep, dof = _pooled_cov([*nests, shots.origin])
    _judge_plate(plane, S_rep, dof)
    s2_plate = float(np.sum(plane.residuals**2) / max(plane.n_points - 3, 1))
    s2_guide = float(np.sum(line.residuals**2) / max(2 * line.n_points - 4, 1))

    slots = {"world/plate": 1, "world/origin": 2, "world/guide": 3}
    moved = [(k, st) for k, st in sorted((stations or {}).items()) if k in slots and st.registered]

    def f(b: Sequence[Array]) -> Array:
        k = [len(n) for n in nests]
        flat = b[0].reshape(-1, 3)
        ns = [flat[: k[0]], flat[k[0] : k[0] + k[1]], flat[k[0] + k[1] :]]
        pts = {slot: b[slot].reshape(-1, 3) for slot in (1, 2, 3)}
        for j, (key, st) in enumerate(moved):
            pts[slots[key]] = perturb_points(st.T_L0_Ls[:3, 3], pts[slots[key]], b[4 + j])[0]
        return _frame_vector(ref, ns, pts[1], pts[2], pts[3], shots.guide_q1, smr_radius)

    # the plate enters through its plane only: four points with its plane, centroid and the
    # same covariance of offset and tilts carry it (equivalent_plate), so that the cost of the
    # propagation does not grow with the spots (6000 spots: 130 s, as 18 000 inputs)
    plate_points, s2_points = equivalent_plate(shots.plate, plane, s2_plate)
    blocks: list[Array] = [
        np.concatenate(nests).ravel(),
        plate_points.ravel(),
        shots.origin.ravel(),
        shots.guide.ravel(),
    ]
    covs: list[NDArray[np.floating]] = [
        np.kron(np.eye(sum(len(n) for n in nests)), S_rep),
        s2_points * np.eye(plate_points.size),
        np.kron(np.eye(len(shots.origin)), S_rep),
        s2_guide * np.eye(shots.guide.size),
    ]
    blocks += [np.zeros(6) for _ in moved]
    covs += [st.cov for _, st in moved]
    vec, cov = propagate(f, blocks, covs, steps=[1e-4] * 4 + [1e-7] * len(moved))
    params = dict(zip(WORLD_PARAMS, vec[:6]))
    stats = {
        "plate_rms": plane.rms,
        "plate_points": plane.n_points,
        "guide_rms": line.rms,
        "guide_points": line.n_points,
        "shot_sigma": float(np.sqrt(np.trace(S_rep) / 3)),
        "noise_dof": dof,
    }
    return WorldFrame(ref, params, cov, stats, outliers)
