"""Groups 2–4 from the joint points (docs/MODEL.md §2–§4), each with a propagated uncertainty."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.identify.joints import POINTS, JointPoints
from calib.identify.propagate import propagate
from calib.identify.world import WORLD_PARAMS, WorldFrame
from calib.kinematics import PROXIMAL, angle_of, wrap_deg
from calib.model import Model
from calib.params import BY_NAME, END_EFFECTOR_GROUPS, GROUP_NAMES, NAMES

Array = NDArray[np.float64]
COLUMNS = ["parameter", "group", "unit", "nominal", "identified", "std", "method"]
#: why groups 5 and 6 stay nominal in a campaign without end-effector sessions
WHY_NO_TOOL = dict.fromkeys(
    END_EFFECTOR_GROUPS,
    "nominal: the campaign has no tool/ session, which the end-effector identification of groups 5 and 6 needs",
)


def _angle(v: Array) -> float:
    """φ (deg) with Ψ(φ) ∥ v, for v = (y, z) of the mechanism plane."""
    return float(angle_of(np.array([0.0, v[0], v[1]])))


#: h(points (5, 2) as (y, z) of A … E) -> values of one group of one mechanism
GroupFunction = Callable[[Array], Array]


def _table(
    jp: JointPoints, nominal: Model, names: Sequence[str], methods: Sequence[str], h: GroupFunction
) -> pd.DataFrame:
    value, cov = propagate(lambda b: h(b[0].reshape(5, 2)), [jp.yz.ravel()], [jp.cov], [1e-5])
    return pd.DataFrame(
        {
            "parameter": list(names),
            "group": [BY_NAME[n].group for n in names],
            "unit": [BY_NAME[n].unit for n in names],
            "nominal": [nominal[n] for n in names],
            "identified": value,
            "std": np.sqrt(np.diag(cov)),
            "method": list(methods),
        }
    )


def _offsets(jp: JointPoints, nominal: Model) -> tuple[list[str], list[str], GroupFunction]:
    """q̃_a = angle(B − A) − q̂_a and q̃_c = angle(D − C) − q̂_c at home (eq. 31–32)."""
    ja, jc = PROXIMAL[jp.mechanism]
    qa, qc = f"q{ja + 1}", f"q{jc + 1}"
    i = jp.mechanism[1]

    def h(p: Array) -> Array:
        A, B, C, D = (p[POINTS.index(n)] for n in "ABCD")
        return np.array([wrap_deg(_angle(B - A) - nominal.home[qa]), wrap_deg(_angle(D - C) - nominal.home[qc])])

    methods = [
        f"atan2(−(y_B{i} − y_A{i}), z_B{i} − z_A{i}) − home {qa}",
        f"atan2(−(y_D{i} − y_C{i}), z_D{i} − z_C{i}) − home {qc}",
    ]
    return [f"dq{ja + 1}", f"dq{jc + 1}"], methods, h


def _assembly(jp: JointPoints, nominal: Model) -> tuple[list[str], list[str], GroupFunction]:
    """y_Oi, z_Oi = midpoint of A_i C_i; θ_i = atan2(y_C − y_A, z_A − z_C) (eq. 33–35)."""
    i = jp.mechanism[1]

    def h(p: Array) -> Array:
        A, C = p[0], p[2]
        mid = 0.5 * (A + C)
        return np.array([mid[0], mid[1], np.degrees(np.arctan2(C[0] - A[0], A[1] - C[1]))])

    methods = [f"midpoint of A{i} C{i} (y)", f"midpoint of A{i} C{i} (z)", f"atan2(y_C{i} − y_A{i}, z_A{i} − z_C{i})"]
    return [f"y_O{i}", f"z_O{i}", f"theta_{i}"], methods, h


LENGTHS = {"0": ("A", "C"), "1": ("A", "B"), "2": ("B", "E"), "3": ("C", "D"), "4": ("D", "E")}


def _lengths(jp: JointPoints, nominal: Model) -> tuple[list[str], list[str], GroupFunction]:
    """l_ij as distances between joint axes, perpendicular to the axes' mean direction."""
    i = jp.mechanism[1]
    idx = {p: POINTS.index(p) for p in POINTS}

    def h(p: Array) -> Array:
        out = []
        for a, b in LENGTHS.values():
            n = jp.normals[idx[a]] + jp.normals[idx[b]]
            n /= np.linalg.norm(n)
            d = np.array([0.0, *(p[idx[b]] - p[idx[a]])])
            out.append(np.linalg.norm(d - np.dot(d, n) * n))
        return np.array(out)

    methods = [f"|{a}{i}{b}{i}| ⟂ joint axes" for a, b in LENGTHS.values()]
    return [f"l_{i}{j}" for j in LENGTHS], methods, h


def joint_offsets(jp: JointPoints, nominal: Model) -> pd.DataFrame:
    """Group 2 of one mechanism: q̃_a, q̃_c from the joint points at home (eq. 31–32)."""
    return _table(jp, nominal, *_offsets(jp, nominal))


def assembly(jp: JointPoints, nominal: Model) -> pd.DataFrame:
    """Group 3 of one mechanism: y_Oi, z_Oi, θ_i (eq. 33–35)."""
    return _table(jp, nominal, *_assembly(jp, nominal))


def link_lengths(jp: JointPoints, nominal: Model) -> pd.DataFrame:
    """Group 4 of one mechanism: l_i0 … l_i4 between joint axes."""
    return _table(jp, nominal, *_lengths(jp, nominal))


def mechanism_functions(jp: JointPoints, nominal: Model) -> list[tuple[list[str], GroupFunction]]:
    """``(names, h)`` of groups 2, 3 and 4 of one mechanism: h(points (5, 2)) -> their values.

    The same functions as :func:`joint_offsets`, :func:`assembly` and :func:`link_lengths`,
    without their propagation: for a caller that propagates through several mechanisms at once.
    """
    return [(names, h) for names, _, h in (group(jp, nominal) for group in (_offsets, _assembly, _lengths))]


def mechanism_values(jp: JointPoints, nominal: Model, yz: Array | None = None) -> dict[str, float]:
    """Groups 2–4 of one mechanism from its joint points ``yz : (5, 2)`` (default: ``jp.yz``)."""
    points = jp.yz if yz is None else np.asarray(yz, dtype=float).reshape(5, 2)
    out: dict[str, float] = {}
    for names, h in mechanism_functions(jp, nominal):
        out.update(zip(names, map(float, h(points))))
    return out


def world_parameters(world: WorldFrame, nominal: Model) -> pd.DataFrame:
    """Group 1 rows from the world frame stage."""
    std = np.sqrt(np.diag(world.cov))[:6]
    return pd.DataFrame(
        {
            "parameter": WORLD_PARAMS,
            "group": 1,
            "unit": [BY_NAME[n].unit for n in WORLD_PARAMS],
            "nominal": [nominal[n] for n in WORLD_PARAMS],
            "identified": [world.params[n] for n in WORLD_PARAMS],
            "std": std,
            "method": "frame of PW1–3; plate plane −r; guide line; origin hole",
        }
    )


def parameter_table(
    nominal: Model,
    identified: Sequence[pd.DataFrame],
    why_nominal: Mapping[int, str] | None = None,
    refined: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """All parameters in docs/MODEL.md order; what was not identified keeps its nominal value (std NaN).

    ``identified`` are the direct stages' tables (each parameter at most once); ``refined``,
    the end-effector stage's table, replaces the rows it has (groups 5 and 6, and groups 1–4
    when it refined them). ``why_nominal`` gives, per group, the method text of parameters
    left at nominal.
    """
    found = pd.concat(list(identified), ignore_index=True).set_index("parameter")
    dup = found.index[found.index.duplicated()].tolist()
    if dup:
        raise ValueError(f"parameters identified twice: {dup}")
    if refined is not None and len(refined):
        better = refined.set_index("parameter")
        found = pd.concat([found.drop(index=[n for n in better.index if n in found.index]), better])
    rows = []
    for name in NAMES:
        if name in found.index:
            rows.append({"parameter": name, **found.loc[name].to_dict()})
        else:
            spec = BY_NAME[name]
            rows.append(
                {
                    "parameter": name,
                    "group": spec.group,
                    "unit": spec.unit,
                    "nominal": nominal[name],
                    "identified": nominal[name],
                    "std": np.nan,
                    "method": (why_nominal or {}).get(spec.group)
                    or f"nominal ({GROUP_NAMES[spec.group]}: not identified by direct measurement)",
                }
            )
    df = pd.DataFrame(rows, columns=COLUMNS)
    df["group"] = df["group"].astype(np.int64)
    return df


def calibrated_model(nominal: Model, table: pd.DataFrame) -> Model:
    """The nominal model with the identified values."""
    return nominal.replace(**{str(r.parameter): float(r.identified) for r in table.itertuples(index=False)})
