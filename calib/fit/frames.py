"""Three-point frames (docs/MODEL.md, "Frames").

For points a (origin), b (on the +x axis) and c (in the xy plane, y > 0):
``x = unit(b − a)``, ``z = unit((b − a) × (c − a))``, ``y = z × x``. The returned
homogeneous transform maps frame coordinates to the input coordinates,
``p_in = T @ p_frame``: its rotation columns are (x, y, z) and its translation is a.
The world frame Φ_W in Φ_L is ``frame_from_points(PW3, PW1, PW2)``, i.e. ``T_L_W``.
"""

from __future__ import annotations

import numpy as np

from .errors import COINCIDENT_RTOL, COLLINEAR_RTOL, FitError

__all__ = ["frame_from_points"]


def _items(mask: np.ndarray) -> str:
    if mask.ndim == 0:
        return ""
    idx = np.argwhere(mask)
    shown = [tuple(int(i) for i in row) if len(row) > 1 else int(row[0]) for row in idx[:10]]
    return f" (items {shown}{' …' if len(idx) > 10 else ''})"


def frame_from_points(a, b, c) -> np.ndarray:
    """Frame from three points, batched.

    Parameters
    ----------
    a, b, c : (..., 3)
        Origin, a point on the +x axis, a point in the xy plane on the +y side, mm.
        Leading dimensions broadcast: (3,) inputs give (4, 4), (n, 3) give (n, 4, 4).

    Returns
    -------
    T : (..., 4, 4)
        ``p_in = T @ p_frame``; rotation with det +1.

    Raises
    ------
    FitError
        Wrong shapes, non-finite values, b coinciding with a, or c on the line a→b.
    """
    try:
        a, b, c = np.broadcast_arrays(*(np.asarray(p, dtype=np.float64) for p in (a, b, c)))
    except ValueError as exc:
        raise FitError(f"a, b, c must broadcast to a common (..., 3) shape: {exc}") from exc
    if a.ndim == 0 or a.shape[-1] != 3:
        raise FitError(f"a, b, c must have shape (..., 3), got {a.shape}")
    bad = ~(np.isfinite(a) & np.isfinite(b) & np.isfinite(c)).all(axis=-1)
    if bad.any():
        raise FitError(f"frame points must be finite; NaN or inf{_items(bad)}")
    ab = b - a
    ac = c - a
    n_ab = np.linalg.norm(ab, axis=-1)
    scale = np.maximum(np.abs(a).max(axis=-1), np.abs(b).max(axis=-1))
    coincident = n_ab <= COINCIDENT_RTOL * scale
    if coincident.any():
        raise FitError(f"b coincides with a{_items(coincident)}; a frame needs a distinct point on its x axis")
    zc = np.cross(ab, ac)
    n_z = np.linalg.norm(zc, axis=-1)
    # |ab × ac| = |ab| |ac| sin(angle): a relative test on the sine, so scale-free.
    collinear = n_z <= COLLINEAR_RTOL * n_ab * np.linalg.norm(ac, axis=-1)
    if collinear.any():
        raise FitError(f"a, b, c are collinear{_items(collinear)}; a frame needs c off the line a→b")
    x = ab / n_ab[..., None]
    z = zc / n_z[..., None]
    y = np.cross(z, x)
    T = np.zeros((*a.shape[:-1], 4, 4))
    T[..., :3, 0] = x
    T[..., :3, 1] = y
    T[..., :3, 2] = z
    T[..., :3, 3] = a
    T[..., 3, 3] = 1.0
    return T
