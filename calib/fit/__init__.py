"""Geometric fits on laser-tracker points (mm): plane, line, 3D circle, frames, rigid.

Every fit takes ``points : (n, 3)``, returns a frozen dataclass with ``residuals``,
``rms``, ``cov`` (``s0² (JᵀJ)⁻¹``, ``s0² = Σ res² / (m − p)``) and ``n_points``, and
raises `FitError` on degenerate input. See docs/ARCHITECTURE.md, "Fits".

`calib.fit.robust` holds the outlier rule every fit of tracker shots shares (its thresholds,
the residual scale, the iterative rejection and the rejected-shots table).
"""

from .circle import CircleFit, fit_circle
from .errors import FitError
from .frames import frame_from_points
from .line import LineFit, fit_line
from .plane import PlaneFit, fit_plane
from .rigid import RigidFit, fit_rigid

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
