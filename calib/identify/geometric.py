"""The best 37 parameters for a controller that takes no error maps.

``calibrated.yaml``'s 37 parameters are identified beside the maps: a controller that reads only
them loses what the maps correct, and more, since the 37 were not fitted to carry it. This
refits them to the calibrated robot, maps included, over the volume its acceptance is judged in:
targets on a grid over the ISO box at the campaign's wrist roll and ±30° about it, each
commanded by the calibrated (mapped) inverse kinematics, so that the geometric model's forward
kinematics at those commands comes as close as it can to the targets (least squares, 1 µm per
coordinate). Each identified parameter moves on the scale of its standard uncertainty, with a
weak prior (:data:`PRIOR_SIGMAS` of them) that keeps the directions the positions cannot tell
apart where the calibration put them; the backlash and what is held at nominal stay.

Examples
--------
>>> from calib.model import load_model
>>> from calib.workflow_files import nominal_model
>>> nominal = load_model(nominal_model())
>>> model, stats = best_geometric(nominal, pd.DataFrame(columns=["parameter", "std"]), {})
>>> model is nominal, stats["poses"]
(True, 0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import least_squares

from calib.error_maps import ErrorMaps
from calib.kinematics import UnreachableError, inverse, smr_positions, to_world
from calib.model import Model

__all__ = ["BOX_SCALE", "GRID_COUNTS", "PRIOR_SIGMAS", "best_geometric", "targets"]

Array = NDArray[np.float64]

#: the volume the 37 are fitted over: this many times the ISO box, on a grid of these counts (the
#: ISO box itself: fitted over twice it, they did better at random targets there but worse at
#: the ISO points than a calibration without maps; docs/MODEL.md 8.7)
BOX_SCALE = 1.0
GRID_COUNTS = (5, 5, 5)
#: the wrist rolls: the campaign's and these offsets (deg)
GAMMA_OFFSETS = (-30.0, 0.0, 30.0)
#: the positions' weight: 1 µm per coordinate
POSITION_SIGMA = 0.001
#: the prior on each parameter, in its standard uncertainties: weak, the maps' effect is tens of σ
PRIOR_SIGMAS = 100.0
#: parameters the positions of a static target do not depend on
NOT_FITTED = ("b_q1",)


def targets(iso: Mapping[str, Any]) -> tuple[Array, Array]:
    """``(p_W (n, 3), gamma (n,))``: the grid over :data:`BOX_SCALE` × the ISO box (``iso``: centre,
    half_size in mm, gamma in deg) at each wrist roll."""
    centre, half = np.asarray(iso["centre"], dtype=float), np.asarray(iso["half_size"], dtype=float)
    axes = [np.linspace(-1.0, 1.0, n) for n in GRID_COUNTS]
    unit = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    p = centre + unit * half * BOX_SCALE
    gammas = float(iso.get("gamma", 180.0)) + np.asarray(GAMMA_OFFSETS)
    return np.tile(p, (len(gammas), 1)), np.repeat(gammas, len(p))


def _commands(model: Model, p_W: Array, gamma: Array) -> tuple[Array, Array]:
    """The calibrated commands of the targets the robot reaches, and those targets."""
    q, kept = [], []
    for p, g in zip(p_W, gamma, strict=True):
        try:
            q.append(inverse(model, p, float(g))[0])
        except UnreachableError:
            continue
        kept.append(p)
    return np.array(q), np.array(kept)


def best_geometric(model: Model, table: pd.DataFrame, iso: Mapping[str, Any]) -> tuple[Model, dict[str, float]]:
    """The geometric model (no maps) that best reproduces ``model`` (maps included) over the ISO
    volume (module docstring), and what it achieves.

    ``table``: the calibration's parameter table (``parameter``, ``std``: the identified ones are
    refitted); ``iso``: campaign.yaml's ``iso:`` in mm. A model without maps is returned as it is.
    The stats: ``poses`` fitted, and the RMS distance (mm) from the targets of the geometric
    model's positions with the maps only dropped (``rms_dropped``) and refitted (``rms_best``).
    """
    if model.maps.empty:
        return model, {"poses": 0, "rms_dropped": 0.0, "rms_best": 0.0}
    q, p_W = _commands(model, *targets(iso))
    geometric = model.with_maps(ErrorMaps())
    std = {str(r.parameter): float(r.std) for r in table.itertuples(index=False) if np.isfinite(r.std) and r.std > 0}
    names = [n for n in std if n not in NOT_FITTED]
    x0, scale = np.array([geometric[n] for n in names]), np.array([std[n] for n in names])

    def of(z: Array) -> Model:
        return geometric.replace(**dict(zip(names, map(float, x0 + z * scale))))

    def distances(m: Model) -> Array:
        return np.asarray(to_world(m, smr_positions(m, q)) - p_W, dtype=float)

    def residuals(z: Array) -> Array:
        return np.concatenate([distances(of(z)).ravel() / POSITION_SIGMA, z / PRIOR_SIGMAS])

    z = least_squares(residuals, np.zeros(len(names)), method="lm", x_scale=1.0).x
    best = of(z)
    rms = lambda m: float(np.sqrt(np.mean(np.sum(distances(m) ** 2, axis=1))))  # noqa: E731
    return best, {"poses": len(q), "rms_dropped": rms(geometric), "rms_best": rms(best)}
