"""What the end-effector identification found (:class:`EndEffectorFit`): groups 5 and 6 with
their covariance, the refined groups 1–4, the tool SMR's residuals, the identifiability of the
free parameters and of the observable combinations, and its artifact tables.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.error_maps import ErrorMaps
from calib.identify.identifiability import SVDReport, describe
from calib.identify.parameters import COLUMNS
from calib.identify.tool_names import COMBINATIONS, CONVENTION, COV_NAMES, DIRECT_NAMES, FREE, PARAMS
from calib.model import Model
from calib.params import BY_NAME

Array = NDArray[np.float64]


@dataclass(frozen=True)
class EndEffectorFit:
    """What the end-effector identification found.

    Attributes
    ----------
    values : every group 5 and 6 parameter (the :data:`CONVENTION` ones at nominal).
    cov : (f, f) over :data:`FREE`, shots' noise plus groups 1–4 propagated.
    cov_noise : (f, f) the shots' part alone.
    svd : the column-scaled SVD over all of :data:`PARAMS` at the solution.
    reduced : the same over :data:`FREE` only (its condition number gates the fit).
    null : (k, p) the null directions, one per :data:`CONVENTION` parameter (:func:`null_basis`).
    residuals : one row per shot (Φ_W, mm): session, pose, line, x/y/z measured, px/py/pz
        predicted, rx/ry/rz, r, s, gamma, q1, sigmas (r / scale), outlier.
    rms : RMS of the inliers' residual norms (mm); sigma : a-posteriori σ per coordinate (mm).
    scale : the scale the outliers were judged by (mm per coordinate): the final fit's a-posteriori σ.
    sessions : the tool session keys.
    refined : groups 1–4 as refined with the tool shots (empty when they were held).
    refined_cov : (33, 33) over :data:`DIRECT_NAMES` then :data:`FREE` (empty when held).
    direct, direct_std : groups 1–4 as the direct method gave them.
    maps : the error maps of the fitted model (the sweeps' joint maps, and the carriage's map
        when it was fitted); map_cov : the carriage map coefficients' covariance (x, y, z; P1 … Pd).
    map_shift : (n, 3) how far the maps move each shot's predicted SMR (mm, Φ_W; rows as ``residuals``).
    guide : (m, 7) the guide SMR's rows of the refinement (with the guide session's shots): q1
        (mm), then the residual without the carriage's map and with it (x, y, z each, mm, Φ_0).
    joint_cov : the refined joint maps' coefficients' covariance (deg², the swept joints in the
        order of ``maps.joints``, TERMS each: :mod:`calib.identify.joint_refit`); empty when the
        sweeps' maps were kept.
    """

    values: Mapping[str, float]
    cov: Array
    cov_noise: Array
    svd: SVDReport
    reduced: SVDReport
    null: Array
    residuals: pd.DataFrame
    rms: float
    sigma: float
    scale: float
    sessions: tuple[str, ...]
    refined: Mapping[str, float]
    refined_cov: Array
    direct: Mapping[str, float]
    direct_std: Mapping[str, float]
    maps: ErrorMaps = dataclasses.field(default_factory=ErrorMaps)
    map_cov: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    map_shift: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    guide: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 7)))
    joint_cov: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def std(self) -> dict[str, float]:
        return dict(zip(FREE, np.sqrt(np.diag(self.cov))))

    @property
    def estimated(self) -> tuple[tuple[str, ...], Array]:
        """The parameters this fit estimated and their joint covariance: groups 1–4 (when
        refined) and :data:`FREE`."""
        if self.refined:
            return (*DIRECT_NAMES, *FREE), self.refined_cov
        return FREE, self.cov

    def combinations(self) -> pd.DataFrame:
        """The observable combinations (:data:`COMBINATIONS`) with value and σ."""
        rows = []
        for label, coef in COMBINATIONS.items():
            value = sum(c * self.values[n] for n, c in coef.items())
            a = np.array([coef.get(n, 0.0) for n in FREE])
            unit = BY_NAME[next(iter(coef))].unit
            rows.append({"combination": label, "unit": unit, "value": value, "std": float(np.sqrt(a @ self.cov @ a))})
        return pd.DataFrame(rows)

    def parameter_rows(self, nominal: Model) -> pd.DataFrame:
        """The parameters this stage decides, in the parameter-table layout.

        Groups 5 and 6, preceded by groups 1–4 when they were refined. Columns:
        ``calib.identify.parameters.COLUMNS`` plus ``direct`` and ``direct_std``, the direct
        method's value and σ (NaN for groups 5 and 6), and ``cov``, the row's covariance over
        :data:`COV_NAMES` (None for a parameter the fit did not estimate).
        """
        where = f"{', '.join(self.sessions)}: {int((~self.residuals['outlier']).sum())} shots"
        std = self.std
        rows = []
        refined_std = dict(zip(DIRECT_NAMES, np.sqrt(np.diag(self.refined_cov)))) if self.refined else {}
        names, cov = self.estimated
        for name in DIRECT_NAMES if self.refined else ():
            rows.append(
                {
                    "parameter": name,
                    "identified": self.refined[name],
                    "std": refined_std[name],
                    "method": f"refined by the end-effector fit ({where}), direct measurement as prior",
                    "direct": self.direct[name],
                    "direct_std": self.direct_std[name],
                }
            )
        for name in PARAMS:
            if name in CONVENTION:
                method, sd = f"{CONVENTION[name]} (not observable from the tool SMR)", float("nan")
            else:
                method, sd = f"end-effector fit ({where})", std[name]
            rows.append(
                {
                    "parameter": name,
                    "identified": self.values[name],
                    "std": sd,
                    "method": method,
                    "direct": float("nan"),
                    "direct_std": float("nan"),
                }
            )
        for row in rows:
            spec = BY_NAME[row["parameter"]]
            row.update(group=spec.group, unit=spec.unit, nominal=nominal[spec.name])
            row["cov"] = _cov_row(spec.name, names, cov)
        return pd.DataFrame(rows, columns=[*COLUMNS, "direct", "direct_std", "cov"])

    def identifiability_table(self) -> pd.DataFrame:
        """One row per singular direction, of the full problem and of the free parameters."""
        rows = []
        null_rows = iter(self.null)
        fixed = list(CONVENTION)
        for problem, report in (("all groups 5-6", self.svd), ("after the convention", self.reduced)):
            mask = report.null_mask()
            for k, (sv, rel) in enumerate(zip(report.singular_values, report.relative)):
                if mask[k] and problem == "all groups 5-6":
                    j = next(null_rows)
                    name = fixed[int(np.flatnonzero(j[[report.names.index(n) for n in fixed]])[0])]
                    direction, note = describe(j, report.names, normalise=False), CONVENTION[name]
                else:
                    direction, note = describe(report.directions[k], report.names), ""
                rows.append(
                    {
                        "problem": problem,
                        "index": k + 1,
                        "singular_value": float(sv),
                        "relative": float(rel),
                        "status": "null" if mask[k] else "observable",
                        "direction": direction,
                        "note": note,
                        "condition": report.condition,
                    }
                )
        return pd.DataFrame(rows)


def _cov_row(name: str, names: Sequence[str], cov: Array) -> Array | None:
    """Parameter ``name``'s row of ``cov : (len(names), len(names))`` laid out over
    :data:`COV_NAMES` (NaN for the parameters not in ``names``); None if ``name`` is not."""
    if name not in names:
        return None
    row = np.full(len(COV_NAMES), np.nan)
    row[[COV_NAMES.index(n) for n in names]] = cov[list(names).index(name)]
    return row
