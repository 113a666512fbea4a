"""The uncertainty budget of a calibrated position: every term, where it comes from, how it adds.

When the robot runs a program computed with the calibrated model (calibrated inverse
kinematics, backlash compensated), the physical SMR centre misses the target by

    e = −J δθ  +  u(p)  +  w

- ``J δθ``: the parameters' error, ``C_θ`` their joint covariance (the shots' noise, the
  registration of each session and the direct method's uncertainty propagated through the
  end-effector fit, scaled a posteriori by the tool shots' own residuals: a fit whose RMS is
  above its noise does not keep a noise-only covariance); the guide's backlash b_q1 enters
  through the compensation (:func:`calib.uncertainty.smr_jacobian` with ``s``);
- ``u(p)``: what the model does not capture (errors outside the 37 parameters, the backlash's
  own variation). The tool shots see it: their residuals' covariance, less what the tracker's
  noise and the robot's repeatability put into them, is its covariance ``C_u`` over the volume
  the tool shots span. Outside that volume it is extrapolated (:func:`extrapolation_factor`);
- beyond the tool poses' travel, the carriage's map is held at its ends: how far the guide
  session saw the carriage's path move on there is the held map's standard uncertainty
  (:mod:`calib.uncertainty.beyond`), zero within that travel;
- ``w``: the robot's repeatability ``C_w``: the scatter of the ISO runs' shots at each point
  (30 cycles), less the tracker's noise;
- the tracker's own systematic error that the calibration inherits: the length-proportional
  part of its maximum permissible error, ``b/2`` per metre (k = 1) of distance from the
  measured volume's centre. (Its constant part is random from shot to shot, station to station
  and pose to pose: it is in the shots' noise, and through it in the other terms.)

They are independent, so ``C = J C_θ Jᵀ + f² C_u + C_b(q1) + C_w + u_s² I``, and ``U`` is the radius
that holds the position with 95 % probability (:func:`calib.uncertainty.coverage_radius`).
docs/METHOD.md, "The uncertainty budget", says how each was chosen and how the whole was
checked.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from calib.kinematics import world_transform
from calib.model import Model
from calib.uncertainty.beyond import beyond_covariance, beyond_shift
from calib.uncertainty.propagation import position_covariance, smr_jacobian
from calib.uncertainty.radius import coverage_radius

__all__ = [
    "TERMS",
    "Budget",
    "extrapolation_factor",
    "noise_covariance",
    "position_covariance_parts",
    "position_uncertainty",
    "repeatability_covariance",
    "stack_terms",
    "unmodelled_covariance",
]

Array = NDArray[np.float64]

#: the budget's terms at a position, in the order the report lists them
TERMS = ("parameters", "unmodelled", "carriage beyond", "repeatability", "tracker scale")
#: their column names in the uncertainty map (``U_<term>``)
MAP_TERMS = ("parameters", "unmodelled", "beyond", "repeatability", "scale")


def _psd(C: ArrayLike) -> Array:
    """``C`` made symmetric with its negative eigenvalues set to 0 (an estimate by difference)."""
    M = np.asarray(C, dtype=np.float64)
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    return np.asarray((V * np.clip(lam, 0.0, None)) @ V.T, dtype=np.float64)


def noise_covariance(residuals: ArrayLike, dof: float | None = None) -> Array:
    """``(3, 3)`` the per-coordinate covariance of shots from residuals ``(n, d)`` of their fits.

    Residuals with fewer than 3 components (a circle's radial and axial distances) say the
    noise per coordinate as their mean square; the result is isotropic then. ``dof``: the
    residuals' degrees of freedom in all (default: every component of every residual).

    >>> noise_covariance([[0.002, 0.0], [0.0, -0.002]]).round(8).tolist()[0]
    [2e-06, 0.0, 0.0]
    """
    r = np.atleast_2d(np.asarray(residuals, dtype=float))
    dof = float(r.size if dof is None else dof)
    if r.shape[1] == 3:
        return _psd(r.T @ r / max(dof / 3.0, 1.0))
    return np.eye(3) * float(np.sum(r**2)) / max(dof, 1.0)


def unmodelled_covariance(residuals: ArrayLike, dof: float, noise: ArrayLike, repeatability: ArrayLike) -> Array:
    """``C_u : (3, 3)``: what the model leaves in fitted shots, less the tracker's noise and the robot's repeatability.

    Parameters
    ----------
    residuals : (n, 3) the shots' residuals after the fit (Φ_W, mm), outliers left out.
    dof : their degrees of freedom (3n less the fit's share of the parameters).
    noise, repeatability : (3, 3) covariances of one shot's tracker noise and of the robot's
        repeatability (mm²).

    Returns
    -------
    (3, 3), positive semi-definite: the directions where the residuals are within their
    noise contribute 0.
    """
    r = np.atleast_2d(np.asarray(residuals, dtype=float))
    scatter = r.T @ r / max(dof / 3.0, 1.0)
    return _psd(scatter - np.asarray(noise, dtype=float) - np.asarray(repeatability, dtype=float))


def repeatability_covariance(shots: pd.DataFrame, noise: ArrayLike) -> Array:
    """``C_w : (3, 3)``: the robot's repeatability from repeated ISO shots, less the tracker's noise.

    ``shots``: one row per shot, ``point`` and ``x, y, z`` (Φ_W or Φ_L: only the scatter
    counts), of ISO runs. P1 is left out: the path reaches it from eight directions, and
    without backlash compensation the guide's lost motion splits its cluster. The scatter
    about each point's own mean is pooled over P2 … P9.
    """
    others = shots[shots["point"].astype(str) != "P1"]
    if others.empty:
        return np.zeros((3, 3))
    xyz = others[["x", "y", "z"]].to_numpy(dtype=float)
    centred = xyz - others.groupby(others["point"].astype(str))[["x", "y", "z"]].transform("mean").to_numpy()
    dof = len(xyz) - others["point"].nunique()
    scatter = centred.T @ centred / max(dof, 1)
    return _psd(scatter - np.asarray(noise, dtype=float))


def extrapolation_factor(p_W: ArrayLike, low: ArrayLike, high: ArrayLike) -> Array:
    """``f : (n,)``, how much larger than inside the measured box ``[low, high]`` (Φ_W, mm) what
    the model does not capture is expected at ``p_W : (n, 3)``.

    Inside, 1. Outside, the error of a smooth field whose constant and linear parts the fit took
    (a bow of the guide, a quadratic in the box's normalised coordinate t, 1 at its faces)
    grows as (3t² − 1)/2 relative to its value at the face: that, for the farthest t over the
    three axes.

    >>> extrapolation_factor([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0]], [-100.0] * 3, [100.0] * 3).tolist()
    [1.0, 5.5]
    """
    p = np.atleast_2d(np.asarray(p_W, dtype=float))
    lo, hi = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    centre, half = 0.5 * (lo + hi), np.maximum(0.5 * (hi - lo), 1e-9)
    t = np.max(np.abs(p - centre) / half, axis=1)
    return np.maximum(1.0, 0.5 * (3.0 * t**2 - 1.0))


@dataclass(frozen=True)
class Budget:
    """Every term of a calibrated position's uncertainty but the pose-dependent propagation.

    Attributes
    ----------
    names : the parameters with a covariance; cov : (k, k) their joint covariance (mm, deg).
    unmodelled : (3, 3) ``C_u`` over the measured volume (mm², Φ_W).
    repeatability : (3, 3) ``C_w`` (mm²).
    noise : (3, 3) one tracker shot's noise (mm²): not in a program's uncertainty (nothing is
        measured when the robot runs it), in that of what the tracker measures.
    scale : the tracker's length-proportional standard uncertainty (mm per mm).
    low, high : (3,) the measured volume: the box the tool shots span (Φ_W, mm).
    span : the tool poses' q1 range (mm), where the carriage's map ends (NaN: no term beyond).
    path : (m, 4) ``q1, g_x, g_y, g_z``: the guide SMR's smooth path about the straight guide
        (Φ_0, mm; :func:`calib.uncertainty.beyond.guide_path`); (0, 4) without guide rows.
    """

    names: tuple[str, ...]
    cov: Array
    unmodelled: Array
    repeatability: Array
    noise: Array
    scale: float
    low: Array
    high: Array
    span: tuple[float, float] = (float("nan"), float("nan"))
    path: Array = field(default_factory=lambda: np.zeros((0, 4)))

    def to_table(self, sources: Mapping[str, str], extra: Sequence[tuple[str, str, float, str]] = ()) -> pd.DataFrame:
        """The ``budget`` artifact: one row per term (with its covariance) and per number.

        ``sources``: term -> where it comes from (words, for the report); ``extra``: more rows
        of one number, ``(term, unit, value, source)`` (the noise model, the tracker's MPE …).
        """
        rows: list[dict[str, Any]] = []
        for term, cov in (
            ("unmodelled", self.unmodelled),
            ("repeatability", self.repeatability),
            ("tool shot noise", self.noise),
        ):
            rows.append(
                {
                    "term": term,
                    "unit": "mm",
                    "value": float(np.sqrt(np.trace(cov) / 3.0)),
                    "cov": np.asarray(cov, dtype=float).ravel(),
                    "source": sources.get(term, ""),
                }
            )
        rows.append(
            {
                "term": "tracker scale",
                "unit": "",
                "value": self.scale,
                "cov": None,
                "source": sources.get("tracker scale", ""),
            }
        )
        for name, vector in (("volume low", self.low), ("volume high", self.high)):
            for axis, v in zip("xyz", vector):
                rows.append(
                    {
                        "term": f"{name} {axis}",
                        "unit": "mm",
                        "value": float(v),
                        "cov": None,
                        "source": sources.get("volume", ""),
                    }
                )
        if len(self.path) and all(np.isfinite(self.span)):
            for name, v in zip(("carriage span low", "carriage span high"), self.span):
                source = sources.get("span", "")
                rows.append({"term": name, "unit": "mm", "value": float(v), "cov": None, "source": source})
            d = np.sqrt(np.mean(beyond_shift(self.path, self.span, self.path[:, 0]) ** 2, axis=1))
            rows.append(
                {
                    "term": "carriage beyond",
                    "unit": "mm",
                    "value": float(d.max()),
                    "cov": None,
                    "source": sources.get("carriage beyond", ""),
                }
            )
            for q1, *g in self.path:
                rows.append({"term": "guide path", "unit": "mm", "value": float(q1), "cov": None, "path": g})
        for term, unit, value, source in extra:
            rows.append({"term": term, "unit": unit, "value": float(value), "cov": None, "source": source})
        table = pd.DataFrame(rows, columns=["term", "unit", "value", "cov", "path", "source"])
        table["path"] = [list(map(float, p)) if isinstance(p, list) else None for p in table["path"]]
        table["source"] = table["source"].fillna("")
        return table

    @classmethod
    def from_table(cls, table: pd.DataFrame, names: Sequence[str], cov: ArrayLike) -> Budget:
        """The budget of a ``budget`` artifact, with the parameters' ``names`` and joint ``cov``."""
        rows = table.set_index("term")

        def matrix(term: str) -> Array:
            return np.asarray(rows.loc[term, "cov"], dtype=float).reshape(3, 3)

        def vector(name: str) -> Array:
            return np.array([float(rows.loc[f"{name} {a}", "value"]) for a in "xyz"])

        path = table[table["term"] == "guide path"]
        span = (float("nan"), float("nan"))
        if len(path) and "carriage span low" in rows.index:
            span = (float(rows.loc["carriage span low", "value"]), float(rows.loc["carriage span high", "value"]))
        return cls(
            tuple(names),
            np.asarray(cov, dtype=float),
            matrix("unmodelled"),
            matrix("repeatability"),
            matrix("tool shot noise"),
            float(rows.loc["tracker scale", "value"]),
            vector("volume low"),
            vector("volume high"),
            span,
            _path_rows(path),
        )

    @property
    def centre(self) -> Array:
        return np.asarray(0.5 * (self.low + self.high), dtype=np.float64)

    def extrapolated(self, p_W: ArrayLike) -> NDArray[np.bool_]:
        """``(n,)``: the positions outside the measured volume."""
        p = np.atleast_2d(np.asarray(p_W, dtype=float))
        return np.asarray(((p < self.low) | (p > self.high)).any(axis=1))


def _path_rows(rows: pd.DataFrame) -> Array:
    """``(m, 4)`` :attr:`Budget.path` from a budget table's ``guide path`` rows."""
    if not len(rows):
        return np.zeros((0, 4))
    g = np.array([list(p) for p in rows["path"]], dtype=float).reshape(-1, 3)
    return np.column_stack([rows["value"].to_numpy(dtype=float), g])


def position_covariance_parts(
    budget: Budget, model: Model, q: ArrayLike, p_W: ArrayLike, s: ArrayLike | None = None
) -> dict[str, Array]:
    """Each term of :data:`TERMS` at the poses ``q : (n, 6)`` reaching ``p_W : (n, 3)``: ``(n, 3, 3)`` each.

    ``s``: the direction of the move into each pose of a backlash-compensated program (None:
    the b_q1 column of the parameters' term is 0, forward kinematics alone).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    p = np.atleast_2d(np.asarray(p_W, dtype=float))
    n = len(q)
    if budget.names:
        parameters = position_covariance(smr_jacobian(model, budget.names, q, s=s), budget.cov)
    else:
        parameters = np.zeros((n, 3, 3))
    f = extrapolation_factor(p, budget.low, budget.high)
    distance = np.linalg.norm(p - budget.centre, axis=1)
    return {
        "parameters": parameters,
        "unmodelled": (f**2)[:, None, None] * budget.unmodelled,
        "carriage beyond": beyond_covariance(budget.path, budget.span, world_transform(model)[0], q[:, 0]),
        "repeatability": np.broadcast_to(budget.repeatability, (n, 3, 3)).copy(),
        "tracker scale": ((budget.scale * distance) ** 2)[:, None, None] * np.eye(3),
    }


def position_uncertainty(
    budget: Budget, model: Model, q: ArrayLike, p_W: ArrayLike, s: ArrayLike | None = None
) -> tuple[Array, NDArray[np.bool_]]:
    """``(U : (n,), extrapolated : (n,))``: the radius (mm) holding the physical SMR centre with
    95 % probability when the robot is commanded to ``p_W`` by ``q`` (see the module docstring),
    and whether the position is outside the measured volume."""
    parts = position_covariance_parts(budget, model, q, p_W, s)
    return coverage_radius(sum(parts.values())), budget.extrapolated(p_W)


def stack_terms(parts: dict[str, Array], names: Sequence[str] = TERMS) -> Array:
    """``(n, len(names))``: each term's own radius (mm), for showing which one dominates."""
    return np.stack([coverage_radius(parts[name]) for name in names], axis=1)
