"""A link session's link frames: each link's three nests checked pose by pose for their rigid
shape before any point is seen in their frame (docs/METHOD.md, "Link sessions").

A pose where one nest is off the shape is left out of every view in that frame, and the nest
that breaks it named; a bad shot at the home pose is rebuilt from the other two and the link's
motion, since the home frame carries every axis seen in it to the tracker frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from calib.fit.circle import tangent_basis
from calib.fit.rigid import align_many, mean_shape
from calib.fit.robust import (
    Problem,
    chi2_threshold,
    max_rejections,
    outlier_table,
    reject,
    tracker_floor,
    worst_lines,
)
from calib.identify.nest_shots import AxisError, NestShots, rigid_sigma

__all__ = ["LinkFrame", "blame", "planar_home", "rigid_check"]

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


def blame(shape: Array, pts: Array, sigma: float) -> list[int]:
    """Which of the nests ``pts : (k, 3)`` are off their rigid ``shape``, by the distances
    between them: a nest that keeps its distance to another (within the χ² rule at σ per
    coordinate) is cleared, with that other; the rest are blamed. When every nest is cleared
    (the shape is off, its distances barely), the one whose removal leaves the others'
    distances closest to the shape's."""
    k = len(shape)
    d_shape = np.linalg.norm(shape[:, None] - shape[None], axis=-1)
    d_pose = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    err = (d_pose - d_shape) ** 2
    # a distance between two shots has variance 2σ² (each shot's noise along their line)
    fine = err <= chi2_threshold(1) * 2.0 * sigma**2
    np.fill_diagonal(fine, False)
    blamed = [j for j in range(k) if not fine[j].any()]
    if blamed:
        return blamed
    score = [float(np.sum(np.delete(np.delete(err, j, 0), j, 1))) for j in range(k)]
    return [int(np.argmin(score))]


@dataclass(frozen=True)
class LinkFrame:
    """One link frame of a link session after its rigid-shape check."""

    bad_poses: NDArray[np.int64]  # poses left out of every view in this frame
    home: Array | None  # (3, 3) home-pose shots of the frame's nests (Φ_L); None without a home shot
    sigma2_dof: float  # σ² · dof of the rigid residuals of the kept poses
    dof: int
    rows: list[dict]


def rigid_check(sh: NestShots, session: str, link: str, h: int) -> LinkFrame:
    """The frame's three nests pose by pose against their mean rigid shape (3 dof per pose,
    isotropic scale, at least the tracker's noise); a pose whose shape is off is left out, and
    the nest that breaks it named. A bad shot at the home pose is replaced by where the other
    two and the link's motion put it (:func:`_planar_home`)."""
    n, k = len(sh), len(sh.names)
    fit_name = f"rigid shape of {link} ({', '.join(sh.names)})"
    if n < 3:
        raise AxisError(f"{session}: link {link} needs its nests shot in at least 3 poses, got {n}")
    problem = Problem(
        n=n,
        dof=3 * k - 6,
        n_params=3 * k - 6,
        fit=lambda keep: mean_shape(sh.pts[keep]),
        residuals=lambda shape: align_many(shape, sh.pts)[2].reshape(n, -1),
    )
    rej = reject(problem, floor=tracker_floor(sh.sigma), min_keep=3, n_shots=n * k, isotropic=True)
    blamed = {int(i): blame(rej.model, sh.pts[i], rej.sigma) for i in rej.rejected}
    rows = [
        {
            "session": session,
            "line": int(sh.lines[i, j]),
            "pose": int(sh.poses[i]),
            "target": sh.names[j],
            "fit": fit_name,
            "residual": float(rej.norm[i]),
            "threshold": float(rej.threshold[i]),
            **rej.judged(i),
        }
        for i, js in blamed.items()
        for j in js
    ]
    if not rej.complete or len(rows) > max_rejections(n * k) or rej.keep.sum() < 3:
        raise AxisError(
            f"{session}.tracker.csv: {rej.n_rejected} of {n} poses of link {link}'s nests "
            f"({', '.join(sh.names)}) break its rigid shape (robust σ {rej.sigma:.4f} mm; at most "
            f"{max_rejections(n * k)} may be left out): a loose nest, or a nest listed under the wrong "
            f"link? Worst: {worst_lines(outlier_table(rows), with_target=True)}"
        )
    s, dof = rigid_sigma(sh.pts[rej.keep])
    home = None
    at = np.flatnonzero(sh.poses == h)
    if len(at):
        i = int(at[0])
        home = sh.pts[i]
        if not rej.keep[i]:
            if len(blamed[i]) != 1:
                lines = ", ".join(str(sh.lines[i, j]) for j in blamed[i])
                raise AxisError(
                    f"{session}.tracker.csv: at the home pose {h}, {len(blamed[i])} shots of link {link}'s "
                    f"nests are off its rigid shape (lines {lines}): its frame at home, which carries the "
                    "axes seen in it to the tracker frame, cannot be rebuilt; shoot the home pose again"
                )
            j = blamed[i][0]
            home = planar_home(rej.model, sh.pts[rej.keep], home, j)
            log.warning(
                "%s: the home pose's shot of %s (line %d) is off the rigid shape of %s; the frame at home "
                "is rebuilt from the other two nests and the link's motion",
                session,
                sh.names[j],
                int(sh.lines[i, j]),
                link,
            )
    return LinkFrame(sh.poses[~rej.keep], home, s**2 * dof, dof, rows)


def planar_home(shape: Array, good: Array, home: Array, bad: int) -> Array:
    """The home shots with nest ``bad`` replaced by its position from the two good ones.

    Two points leave the rotation about their line open; the link's motion closes it: a
    five-bar's links turn about axes parallel to one direction n, so their orientation is
    R_n(θ) R_0. n and R_0 come from the other poses (``good : (m, 3, 3)``), θ and the
    translation from the two good home shots.
    """
    R, _, _ = align_many(shape, good)
    w = Rotation.from_matrix(R @ R[0].T).as_rotvec()  # (m, 3): turns about n from the first pose
    n = np.linalg.eigh(w.T @ w)[1][:, -1]
    theta = w @ n
    R0 = np.einsum("mij,mjk->ik", Rotation.from_rotvec(-theta[:, None] * n).as_matrix(), R)
    u, _, vt = np.linalg.svd(R0)
    R0 = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    keep = [j for j in range(len(home)) if j != bad]
    a, p = shape[keep] @ R0.T, home[keep]
    a_c, p_c = a - a.mean(axis=0), p - p.mean(axis=0)
    e1, e2 = tangent_basis(n)
    a2, p2 = np.column_stack([a_c @ e1, a_c @ e2]), np.column_stack([p_c @ e1, p_c @ e2])
    angle = np.arctan2(np.sum(a2[:, 0] * p2[:, 1] - a2[:, 1] * p2[:, 0]), np.sum(a2 * p2))
    Rn = Rotation.from_rotvec(angle * n).as_matrix()
    t = p.mean(axis=0) - Rn @ a.mean(axis=0)
    out = np.array(home, dtype=float)
    out[bad] = Rn @ (R0 @ shape[bad]) + t
    return out
