"""Group 1: the world frame Φ_W in the tracker frame, and Φ_0 in Φ_W (MODEL.md §1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from calib.campaign import pose_rows
from calib.fit import fit_line, fit_plane, frame_from_points
from calib.fit.errors import FitError
from calib.identify.propagate import propagate
from calib.params import names_in_group
from calib.rotations import euler_xyz_to_matrix, invert, matrix_to_euler_xyz, transform

Array = NDArray[np.float64]
WORLD_PARAMS = names_in_group(1)
#: the world vector: the six group-1 parameters, then a small left perturbation (δt, δr) of T_W_L
VECTOR = [*WORLD_PARAMS, "dt_x", "dt_y", "dt_z", "dr_x", "dr_y", "dr_z"]


class WorldError(ValueError):
    """World sessions that cannot define the frames."""


@dataclass(frozen=True)
class WorldShots:
    """The shots the world frame is built from, all in Φ_L (mm).

    nests : name -> (k, 3) repeated shots of PW1, PW2, PW3.
    plate : (m, 3) SMR centres on the plate; origin : (k, 3); guide : (n, 3) in pose order
    with ``guide_q1 : (n,)``.
    """

    nests: Mapping[str, Array]
    plate: Array
    origin: Array
    guide: Array
    guide_q1: Array


@dataclass(frozen=True)
class WorldFrame:
    """Φ_W in Φ_L and Φ_0 in Φ_W with their joint uncertainty.

    Attributes
    ----------
    T_W_L : (4, 4) tracker to world.
    params : x_W … alpha_W (mm, deg).
    cov : (12, 12) over :data:`VECTOR` (mm, deg, mm, rad).
    stats : per-fit quality figures for the report (rms, points, σ per shot).
    """

    T_W_L: Array
    params: Mapping[str, float]
    cov: Array
    stats: Mapping[str, float]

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
        """One row per vector component: value, std, and the covariance row; T_W_L as 16 extra rows."""
        rows = pd.DataFrame({"quantity": VECTOR, "value": self.vector, "std": np.sqrt(np.diag(self.cov))})
        for j, name in enumerate(VECTOR):
            rows[f"cov_{name}"] = self.cov[:, j]
        T = pd.DataFrame({"quantity": [f"T_W_L_{r}{c}" for r in range(4) for c in range(4)],
                          "value": self.T_W_L.ravel(), "std": np.nan})
        S = pd.DataFrame({"quantity": [f"stat_{k}" for k in self.stats], "value": list(self.stats.values()),
                          "std": np.nan})
        return pd.concat([rows, T, S], ignore_index=True)

    @classmethod
    def from_table(cls, df: pd.DataFrame) -> "WorldFrame":
        """Inverse of :meth:`to_table`."""
        by = df.set_index("quantity")
        params = {n: float(by.loc[n, "value"]) for n in WORLD_PARAMS}
        cov = by.loc[VECTOR, [f"cov_{n}" for n in VECTOR]].to_numpy(dtype=float)
        T = by.loc[[f"T_W_L_{r}{c}" for r in range(4) for c in range(4)], "value"].to_numpy(dtype=float)
        stats = {q[5:]: float(v) for q, v in by["value"].items() if str(q).startswith("stat_")}
        return cls(T.reshape(4, 4), params, cov, stats)


def _frame_vector(T_W_L_ref: Array, nests: Sequence[Array], plate: Array, origin: Array, guide: Array,
                  guide_q1: Array, smr_radius: float) -> Array:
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


def _pooled_cov(groups: Sequence[Array]) -> tuple[Array, int]:
    """Within-group covariance (3, 3) of repeated shots, pooled; and its degrees of freedom."""
    dev = np.concatenate([g - g.mean(axis=0) for g in groups])
    dof = sum(len(g) - 1 for g in groups)
    if dof < 3:
        raise WorldError(f"need repeated shots of the world nests and origin to estimate the noise, got {dof} dof")
    return dev.T @ dev / dof, dof


def identify_world(shots: WorldShots, smr_radius: float) -> WorldFrame:
    """World frame, Φ_0 and their covariance, linearised from the shots.

    Shot noise: the pooled covariance of the repeated nest and origin shots for those; for
    the plate and the guide the a-posteriori variance of the plane and line fits (which
    also absorbs flatness and straightness).
    """
    names = ("PW1", "PW2", "PW3")
    missing = [n for n in names if n not in shots.nests]
    if missing:
        raise WorldError(f"world/nests: no shots of {missing} (targets.world in campaign.yaml, in the order PW1, PW2, PW3)")
    nests = [np.asarray(shots.nests[n], dtype=float) for n in names]
    if len(shots.plate) < 6:
        raise WorldError(f"world/plate: need at least 6 spots on the plate (CAMPAIGN.md), got {len(shots.plate)}")
    if len(shots.origin) == 0:
        raise WorldError("world/origin: no shot of the origin SMR")
    try:
        ref = invert(frame_from_points(nests[2].mean(0), nests[0].mean(0), nests[1].mean(0)))
        plane = fit_plane(shots.plate)
        line = fit_line(shots.guide)
    except FitError as exc:
        raise WorldError(f"world frame: {exc}") from None
    S_rep, dof = _pooled_cov([*nests, shots.origin])
    s2_plate = float(np.sum(plane.residuals**2) / max(plane.n_points - 3, 1))
    s2_guide = float(np.sum(line.residuals**2) / max(2 * line.n_points - 4, 1))

    def f(b: Sequence[Array]) -> Array:
        k = [len(n) for n in nests]
        flat = b[0].reshape(-1, 3)
        ns = [flat[: k[0]], flat[k[0]: k[0] + k[1]], flat[k[0] + k[1]:]]
        return _frame_vector(ref, ns, b[1].reshape(-1, 3), b[2].reshape(-1, 3), b[3].reshape(-1, 3),
                             shots.guide_q1, smr_radius)

    blocks: list[Array] = [np.concatenate(nests).ravel(), shots.plate.ravel(), shots.origin.ravel(), shots.guide.ravel()]
    covs: list[NDArray[np.floating]] = [np.kron(np.eye(sum(len(n) for n in nests)), S_rep), s2_plate * np.eye(shots.plate.size),
            np.kron(np.eye(len(shots.origin)), S_rep), s2_guide * np.eye(shots.guide.size)]
    vec, cov = propagate(f, blocks, covs, steps=[1e-4] * 4)
    params = dict(zip(WORLD_PARAMS, vec[:6]))
    stats = {"plate_rms": plane.rms, "plate_points": plane.n_points, "guide_rms": line.rms,
             "guide_points": line.n_points, "shot_sigma": float(np.sqrt(np.trace(S_rep) / 3)), "noise_dof": dof}
    return WorldFrame(ref, params, cov, stats)


def world_shots(sessions: Mapping[str, pd.DataFrame], targets: Mapping[str, object]) -> WorldShots:
    """Pick the world sessions' shots out of the ingested session tables."""
    def xyz(df: pd.DataFrame) -> Array:
        return df[["x", "y", "z"]].to_numpy(dtype=float)

    for key in ("world/nests", "world/plate", "world/origin", "world/guide"):
        if key not in sessions:
            raise WorldError(f"campaign has no {key} session")
    # reference shots register a session to Φ_W; they are not part of its measurement
    sessions = {key: pose_rows(sessions[key]) for key in ("world/nests", "world/plate", "world/origin", "world/guide")}
    nests_df = sessions["world/nests"]
    # campaign.yaml's targets.world names PW1, PW2, PW3 in that order
    names = list(targets["world"])  # type: ignore[call-overload]
    nests = {role: xyz(nests_df[nests_df["target"] == name]) for role, name in zip(("PW1", "PW2", "PW3"), names)}
    nests = {role: shots for role, shots in nests.items() if len(shots)}
    guide = sessions["world/guide"].sort_values("pose")
    return WorldShots(nests, xyz(sessions["world/plate"]), xyz(sessions["world/origin"]), xyz(guide),
                      guide["q1"].to_numpy(dtype=float))
