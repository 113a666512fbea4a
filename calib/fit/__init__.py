"""Geometric fits on laser-tracker points (mm): plane, line, 3D circle, frames, rigid.

Every fit takes ``points : (n, 3)``, returns a frozen dataclass with ``residuals``,
``rms``, ``cov`` (``s0² (JᵀJ)⁻¹``, ``s0² = Σ res² / (m − p)``) and ``n_points``, and
raises `FitError` on degenerate input. See docs/ARCHITECTURE.md, "Fits".

`calib.fit.robust` holds the outlier rule every fit of tracker shots shares (its thresholds,
the residual scale, the iterative rejection and the rejected-shots table).

The names below are imported from their modules when first used (:pep:`562`): the circle fit's
LAPACK (scipy.linalg) only by what fits circles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from calib.lazy import lazy_names

if TYPE_CHECKING:
    from calib.fit.circle import CircleFit, fit_circle
    from calib.fit.errors import FitError
    from calib.fit.frames import frame_from_points
    from calib.fit.line import LineFit, fit_line
    from calib.fit.plane import PlaneFit, fit_plane
    from calib.fit.rigid import RigidFit, fit_rigid

__all__ = [
    "CircleFit",
    "FitError",
    "LineFit",
    "PlaneFit",
    "RigidFit",
    "fit_circle",
    "fit_line",
    "fit_plane",
    "fit_rigid",
    "frame_from_points",
]

#: each name's module
_WHERE = {
    "CircleFit": "calib.fit.circle",
    "fit_circle": "calib.fit.circle",
    "FitError": "calib.fit.errors",
    "frame_from_points": "calib.fit.frames",
    "LineFit": "calib.fit.line",
    "fit_line": "calib.fit.line",
    "PlaneFit": "calib.fit.plane",
    "fit_plane": "calib.fit.plane",
    "RigidFit": "calib.fit.rigid",
    "fit_rigid": "calib.fit.rigid",
}


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
