"""What the error maps explain and what they leave (the report's "Lack of fit").

For each map, the data it was fitted to and what remains after it, and the map itself with its
band:

- a joint's map: per pose of its sweep and its link sessions, the angle's deviation from the commanded travel (the
  fit's constant taken out, relative to home as the map is), and what the map leaves;
- the carriage's map: each translation along the guide;
- the tool shots, against q1: each residual component of the end-effector fit, and the same
  with the maps' shift of the SMR put back (what the fitted model would leave without the maps);
- the guide session's shots, against q1: the guide SMR's residual about the carriage's fitted
  path, without the carriage's map (a straight guide) and with it;
- each link session's shots, against each of its mechanism's proximal joints (q1 stays at home
  in a link session): what the fitted model leaves at the nests, without the maps and with them
  (:mod:`calib.identify.link_lack`).

One table (:data:`COLUMNS`), rows by ``row``: ``data`` (one per pose or shot: ``value`` before
the map, ``residual`` after), ``map`` (the map on a grid over what it was identified on, ``U``
its expanded uncertainty, k = 2), ``summary`` (one per map: the RMS before, ``value``, and
after, ``residual``).

Examples
--------
>>> import numpy as np
>>> from calib.identify.error_maps import MapFit
>>> fit = MapFit("q2", 0, (), (), (), 0.001, 0.001, 3, "deg", np.array([0.0, 10.0, 20.0]),
...              np.array([0.001, -0.001, 0.0]), np.array([0.001, -0.001, 0.0]), np.zeros((0, 0)))
>>> rows = joint_rows(fit, home=0.0)
>>> sorted(set(rows["row"])), float(rows.loc[rows["row"] == "map", "value"].abs().max())
(['data', 'map', 'summary'], 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.error_maps import MAP_JOINTS, ErrorMaps
from calib.identify.carriage_map import FITTED, basis
from calib.identify.error_maps import CARRIAGE_MAPS, MapFit, harmonics
from calib.identify.link_lack import link_lack_rows
from calib.limits import K
from calib.model import Model

__all__ = [
    "COLUMNS",
    "GRID",
    "carriage_rows",
    "guide_lack_rows",
    "guide_rows_of",
    "joint_rows",
    "lack_of_fit",
    "link_rows",
    "tool_rows",
]

Array = NDArray[np.float64]

#: the table's columns: the map (``q2`` …, ``carriage x`` …, ``tool x`` …, ``guide x`` …), the row's kind, its
#: abscissa (the commanded angle, deg, or q1, mm) and the values in ``unit``
COLUMNS = ("map", "row", "x", "value", "residual", "U", "unit", "x_unit")
#: points of a map's curve
GRID = 61


def _rms(v: Array) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if len(v) else float("nan")


def _frame(rows: list[tuple]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    return df.astype({c: float for c in ("x", "value", "residual", "U")})


def joint_rows(fit: MapFit, home: float) -> pd.DataFrame:
    """One joint map's rows (module docstring); ``home``: the joint's angle at home (deg)."""
    H, coef = fit.order, np.asarray(fit.value, dtype=float)
    at_home = (harmonics(np.array([home]), H) @ coef)[0] if H else 0.0
    rows = [
        (fit.map, "data", float(q), float(d - at_home), float(r), np.nan, fit.unit, "deg")
        for q, d, r in zip(fit.q, fit.deviation, fit.residual, strict=True)
    ]
    if len(fit.q):
        grid = np.linspace(float(np.min(fit.q)), float(np.max(fit.q)), GRID)
        B = harmonics(grid, H) - harmonics(np.array([home]), H) if H else np.zeros((GRID, 0))
        value = B @ coef if H else np.zeros(GRID)
        U = K * np.sqrt(np.einsum("ij,jk,ik->i", B, fit.cov, B)) if H else np.zeros(GRID)
        rows += [
            (fit.map, "map", float(g), float(v), np.nan, float(u), fit.unit, "deg") for g, v, u in zip(grid, value, U)
        ]
    rows.append(
        (
            fit.map,
            "summary",
            np.nan,
            _rms(np.asarray(fit.deviation)),
            _rms(np.asarray(fit.residual)),
            np.nan,
            fit.unit,
            "",
        )
    )
    return _frame(rows)


def carriage_rows(maps: ErrorMaps, cov: Array) -> pd.DataFrame:
    """The carriage's fitted translations on a grid over the travel they were identified on, each
    with its band (``cov``: their coefficients' covariance, series by series)."""
    g, rows, first = maps.guide, [], 0
    grid = np.linspace(g.centre - g.half, g.centre + g.half, GRID)
    for i in FITTED:
        c = np.asarray(g.series[i][1:], dtype=float)
        if not len(c):
            continue
        B = basis((g.centre, g.half), g.home, grid, len(c))
        block = cov[first : first + len(c), first : first + len(c)] if cov.size else np.zeros((len(c), len(c)))
        U = K * np.sqrt(np.einsum("ij,jk,ik->i", B, block, B))
        rows += [
            (CARRIAGE_MAPS[i], "map", float(q), float(v), np.nan, float(u), "mm", "mm")
            for q, v, u in zip(grid, B @ c, U)
        ]
        first += len(c)
    return _frame(rows)


def tool_rows(residuals: pd.DataFrame, shift_W: Array) -> pd.DataFrame:
    """The tool shots' residuals against q1 (the inliers of the end-effector fit): each component
    after the maps (``residual``) and with the maps' shift of the SMR put back (``value``); and
    their length against the commanded angle of each joint that can carry a map (``tool vs q2``
    … ``tool vs q5``, where ``residuals`` has the joint's column), with no summary of its own
    (it is the components').

    ``residuals``: the fit's (``rx, ry, rz``, ``q1``, ``q2`` …, ``outlier``); ``shift_W : (n, 3)``
    what the maps move each shot's predicted SMR by (mm, Φ_W).
    """
    keep = ~residuals["outlier"].to_numpy(dtype=bool)
    q1 = residuals["q1"].to_numpy(dtype=float)[keep]
    after = residuals[["rx", "ry", "rz"]].to_numpy(dtype=float)[keep]
    before = after + np.asarray(shift_W, dtype=float)[keep]
    rows = []
    for a, axis in enumerate("xyz"):
        name = f"tool {axis}"
        rows += [
            (name, "data", float(q), float(b), float(r), np.nan, "mm", "mm")
            for q, b, r in zip(q1, before[:, a], after[:, a])
        ]
        rows.append((name, "summary", np.nan, _rms(before[:, a]), _rms(after[:, a]), np.nan, "mm", ""))
    length_before, length_after = np.linalg.norm(before, axis=1), np.linalg.norm(after, axis=1)
    for joint in (j for j in MAP_JOINTS if j in residuals.columns):
        q = residuals[joint].to_numpy(dtype=float)[keep]
        rows += [
            (f"tool vs {joint}", "data", float(x), float(b), float(r), np.nan, "mm", "deg")
            for x, b, r in zip(q, length_before, length_after)
        ]
    return _frame(rows)


def guide_lack_rows(guide: Array) -> pd.DataFrame:
    """The guide SMR's residuals against q1 (``guide : (m, 7)``, as
    :attr:`calib.identify.endeffector_fit.EndEffectorFit.guide`): each component without the
    carriage's map (``value``) and with it (``residual``); no rows without guide rows."""
    g = np.asarray(guide, dtype=float).reshape(-1, 7)
    rows: list[tuple] = []
    if not len(g):
        return _frame(rows)
    for a, axis in enumerate("xyz"):
        name = f"guide {axis}"
        rows += [
            (name, "data", float(q), float(b), float(r), np.nan, "mm", "mm")
            for q, b, r in zip(g[:, 0], g[:, 1 + a], g[:, 4 + a])
        ]
        rows.append((name, "summary", np.nan, _rms(g[:, 1 + a]), _rms(g[:, 4 + a]), np.nan, "mm", ""))
    return _frame(rows)


def guide_rows_of(table: pd.DataFrame) -> Array:
    """``(m, 4)``: q1 and the guide rows' residual without the carriage's map (x, y, z, mm, Φ_0),
    back from a ``lack_of_fit`` table's guide rows (:func:`guide_lack_rows`); (0, 4) without them.
    Raises ValueError for guide rows whose axes are not shot at the same q1 (a table this module
    did not write): the uncertainty budget would otherwise lose its term without a word."""
    parts = []
    for axis in "xyz":
        rows = table[(table["map"] == f"guide {axis}") & (table["row"] == "data")]
        parts.append(rows[["x", "value"]].to_numpy(dtype=float))
    if not any(len(p) for p in parts):
        return np.zeros((0, 4))
    if len({len(p) for p in parts}) != 1 or not all(np.array_equal(p[:, 0], parts[0][:, 0]) for p in parts):
        counts = ", ".join(f"guide {a}: {len(p)}" for a, p in zip("xyz", parts, strict=True))
        raise ValueError(f"lack of fit: the guide rows' axes are not at the same q1 ({counts} rows)")
    return np.column_stack([parts[0][:, 0], *(p[:, 1] for p in parts)])


def link_rows(
    model: Model, session: str, mech: str, p_0: Array, q: Array, nests: Sequence[str], layout: dict[str, str]
) -> pd.DataFrame:
    """One link session's rows: :func:`calib.identify.link_lack.link_lack_rows` as a table."""
    return _frame(link_lack_rows(model, session, mech, p_0, q, nests, layout))


def lack_of_fit(
    maps: ErrorMaps,
    map_cov: Array,
    joint_fits: Sequence[MapFit],
    home: dict[str, float],
    tool: pd.DataFrame | None = None,
    guide: pd.DataFrame | None = None,
    links: Sequence[pd.DataFrame] = (),
) -> pd.DataFrame:
    """Every map's rows (module docstring): the joints' (``home``: each joint's angle at home), the
    carriage's, the tool shots' (``tool``: :func:`tool_rows`), the guide's (``guide``:
    :func:`guide_lack_rows`; each None without) and the link sessions' (``links``: :func:`link_rows`)."""
    parts = [joint_rows(f, home[f.map]) for f in joint_fits]
    parts.append(carriage_rows(maps, map_cov))
    parts += [p for p in (tool, guide) if p is not None]
    parts += list(links)
    parts = [p for p in parts if len(p)]
    return pd.concat(parts, ignore_index=True) if parts else _frame([])
