"""A session's circle fits, one nest at a time, each judged against the noise.

A nest's shots about a joint, in the tracker frame (a sweep) or in the three-nest frame of a
neighbouring link (a link session), fitted robustly (:mod:`calib.fit.robust`): the shots far
off the circle are left out and named; then the circle's arc, its RMS against ``max_fit_rms``
and the shots left out are checked, and every fit of a session is judged against the tracker's
noise (:func:`judge_noise`, docs/METHOD.md, "Fits judged against the noise").
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.fit import CircleFit, fit_circle, frame_from_points
from calib.fit.circle import circle_jacobian, circle_residuals, tangent_basis
from calib.fit.circle_start import robust_circle_start
from calib.fit.errors import FitError
from calib.fit.gate import SEATING, Judgement, judge_fits
from calib.fit.robust import Problem, Rejection, max_rejections, outlier_table, reject, worst_lines
from calib.identify.nest_shots import AxisError
from calib.identify.topology import View
from calib.settings import DEFAULTS

__all__ = ["FitLimits", "fit_nest_circle", "frame_covariance", "judge_noise", "stated_variance", "where"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FitLimits:
    """What a circle fit must achieve to be used.

    Attributes
    ----------
    min_arc_deg : shortest arc a nest must trace (deg).
    max_rms : largest RMS point-to-circle distance (mm). A nest listed under the wrong link,
        or a link that slipped, does not trace a circle; its fit must stop the run rather
        than yield numbers. Tracker noise gives about 0.01 mm, link-frame views 0.02–0.05 mm.
    """

    # (the workflow's min_arc_deg and max_fit_rms: their defaults are the settings schema's)
    min_arc_deg: float = DEFAULTS.min_arc_deg
    max_rms: float = DEFAULTS.max_fit_rms


def where(view: View) -> str:
    return "tracker frame" if view.frame == "L" else f"frame of {view.frame}"


def _rows(
    session: str,
    poses: NDArray[Any],
    lines: NDArray[Any],
    targets: Sequence[str],
    idx: Iterable[int],
    fit: str,
    rej: Rejection,
) -> list[dict]:
    return [
        {
            "session": session,
            "line": int(lines[i]),
            "pose": int(poses[i]),
            "target": str(targets[i]),
            "fit": fit,
            "residual": float(rej.norm[i]),
            "threshold": float(rej.threshold[i]),
            **rej.judged(i),
        }
        for i in idx
    ]


def frame_covariance(p_F: Array, shape_F: Array) -> Array:
    """(n, 3, 3) covariance of points seen in a three-nest frame, in units of the shots' σ².

    ``p_F : (n, 3)`` the points in the frame; ``shape_F : (3, 3)`` the frame's nests in it.
    Each point carries its own shot's noise and the frame's, levered by its distance from the
    nests: with isotropic shot noise σ, ``σ² (J Jᵀ + I)``, J the derivative of the point's
    frame coordinates over the nests' nine. The lever makes it differ tenfold around a circle.
    """
    a, b, c = np.asarray(shape_F, dtype=float)
    h = 1e-3
    J = np.zeros((9, len(p_F), 3))
    for k in range(9):
        d = np.zeros(9)
        d[k] = h
        T = frame_from_points(a + d[:3], b + d[3:6], c + d[6:])
        J[k] = ((p_F - T[:3, 3]) @ T[:3, :3] - p_F) / h
    return np.einsum("kni,knj->nij", J, J) + np.eye(3)


def _whitened(points: Array, c: CircleFit, cov3: Array) -> Array:
    """The circle residuals of ``points`` divided by their own σ (:func:`frame_covariance`)."""
    r = circle_residuals(points, c.centre, c.normal, c.radius)
    y = points - c.centre
    w = y - (y @ c.normal)[:, None] * c.normal
    e_r = w / np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    P = np.stack([e_r, np.broadcast_to(c.normal, e_r.shape)], axis=1)  # (n, 2, 3): radial, axial
    L = np.linalg.cholesky(P @ cov3 @ np.swapaxes(P, 1, 2))
    return np.linalg.solve(L, r[:, :, None])[:, :, 0]


def fit_nest_circle(
    points: Array,
    view: View,
    session: str,
    nest: str,
    limits: FitLimits,
    poses: NDArray[Any],
    lines: NDArray[Any],
    floor: float,
    cov3: Array | None = None,
) -> tuple[CircleFit, NDArray[np.bool_], list[dict], tuple[float, int]]:
    """The nest's circle about ``view.joint``, robustly: (fit on the kept shots, kept, rejected
    rows, (the kept residuals' sum of squares in mm², its dof) for :func:`judge_noise`).

    Residuals (radial, axial) at 2 dof. In the tracker frame the scale is per component, at
    least the tracker's noise ``floor``; in a link frame (``cov3``, :func:`frame_covariance`)
    each residual is first divided by its own σ, and one scale factor, at least 1, is
    estimated for all. The checks then: an RMS of the kept shots above ``max_rms`` (no
    circle: a nest on another link, a loose nest), then too many shots left out.
    """
    place = where(view)

    def circle(keep: NDArray[np.bool_]) -> CircleFit:
        try:  # the arc is checked on the final fit: an intermediate one, pulled by a gross error, may see less
            return fit_circle(points[keep], min_arc_deg=0.0)
        except FitError as exc:
            raise AxisError(f"{session}: circle of nest {nest} about {view.joint} ({place}): {exc}") from None

    def distances(c: CircleFit) -> Array:
        return np.linalg.norm(circle_residuals(points, c.centre, c.normal, c.radius), axis=1)

    def leverage(c: CircleFit, keep: NDArray[np.bool_]) -> Array:
        # per point, the mean of its two residuals' leverages in the fit on ``keep``
        e1, e2 = tangent_basis(c.normal)
        J = circle_jacobian(points, c.centre, c.normal, np.column_stack([e1, e2])).reshape(len(points), 2, 6)
        N = np.einsum("nij,nik->jk", J[keep], J[keep])
        return np.einsum("nij,jk,nik->n", J, np.linalg.pinv(N), J) / 2.0

    start = robust_circle_start(points, floor)
    if cov3 is None:
        problem = Problem(
            n=len(points),
            dof=2,
            n_params=6,
            fit=circle,
            residuals=lambda c: circle_residuals(points, c.centre, c.normal, c.radius),
            leverage=leverage,
        )
        rej = reject(problem, floor=floor, min_keep=3, start=start)
        sigma = rej.sigma
    else:
        problem = Problem(
            n=len(points),
            dof=2,
            n_params=6,
            fit=circle,
            residuals=lambda c: _whitened(points, c, floor**2 * cov3),
            norms=distances,
            leverage=leverage,
        )
        rej = reject(problem, floor=1.0, min_keep=3, isotropic=True, start=start)
        sigma = rej.sigma * floor  # the shots' σ the residuals say
    fit = rej.model
    if rej.complete and fit.arc_deg < limits.min_arc_deg:
        raise AxisError(
            f"{session}: circle of nest {nest} about {view.joint} ({place}): arc of {fit.arc_deg:.1f}° "
            f"covered by the points is shorter than min_arc_deg = {limits.min_arc_deg:.1f}°"
        )
    name = f"circle of {nest} about {view.joint} ({place})"
    rows = _rows(session, poses, lines, [nest] * len(points), rej.rejected, name, rej)
    if rej.complete and fit.rms > limits.max_rms:
        left = f" ({rej.n_rejected} far-off shot(s) already left out)" if rej.n_rejected else ""
        raise AxisError(
            f"{session}: circle of nest {nest} about {view.joint} ({place}): RMS {fit.rms:.3f} mm "
            f"exceeds {limits.max_rms} mm (max_fit_rms): is {nest} fixed to {view.traced} as "
            f"campaign.yaml says, and did the link not slip?{left}"
        )
    if not rej.complete or rej.n_rejected > max_rejections(len(points)):
        about = view.joint if view.frame == "L" else f"{view.joint} in the frame of {view.frame}"
        raise AxisError(
            f"{session}.tracker.csv: {rej.n_rejected} of {len(points)} shots of nest {nest} are far off "
            f"their circle about {about} (robust σ {sigma:.3f} mm; at most "
            f"{max_rejections(len(points))} may be left out): a loose nest, or a nest listed under the "
            f"wrong link? Worst: {worst_lines(outlier_table(rows))}"
        )
    # in a link frame, each residual in units of its own σ (levered by the frame) times the floor
    r = fit.residuals if cov3 is None else _whitened(points[rej.keep], fit, floor**2 * cov3[rej.keep]) * floor
    return fit, rej.keep, rows, (float(np.sum(r**2)), 2 * int(rej.keep.sum()) - 6)


def stated_variance(df: pd.DataFrame) -> float | None:
    """The tracker's stated variance per coordinate of a session's shots ``df`` (mm²: the
    median of the exported ``sigma``², None when the export has none)."""
    if "sigma" not in df:
        return None
    s = df["sigma"].to_numpy(dtype=float).ravel()
    s = s[np.isfinite(s)]
    return float(np.median(s) ** 2) if len(s) else None


def judge_noise(
    session: str, fits: Mapping[str, tuple[float, int]], stated_var: float | None, causes: Mapping[str, str]
) -> dict[str, Judgement]:
    """Stop on the worst of a session's fits (name -> (sum of squares, dof)) whose residuals are
    far beyond the noise (:func:`calib.fit.gate.judge_fits`, with a seating allowance); ``causes``
    gives each fit's likely cause. Returns the judgements."""
    judged = judge_fits(fits, stated_var, SEATING)
    failed = [k for k, j in judged.items() if not j.passed]
    if failed:
        k = max(failed, key=lambda name: judged[name].rms / judged[name].allowed)
        j = judged[k]
        noise = "the tracker's stated noise" if j.reference == "stated" else "the noise of the session's other fits"
        raise AxisError(
            f"{session}.tracker.csv: the {k} leaves an RMS of {j.rms:.4f} mm, {j.ratio:.1f}× {noise} "
            f"({j.noise:.4f} mm); the noise and a seating of {SEATING:.3f} mm allow {j.allowed:.4f} mm at most: "
            f"{causes[k]}"
        )
    return judged
