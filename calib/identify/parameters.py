"""Groups 2–4 from the joint points (MODEL.md §2–§4), each with a propagated uncertainty."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.identify.joints import POINTS, JointPoints
from calib.identify.propagate import propagate
from calib.identify.world import WORLD_PARAMS, WorldFrame
from calib.kinematics import PROXIMAL, angle_of, wrap_deg
from calib.model import Model
from calib.params import BY_NAME, NAMES, GROUP_NAMES

Array = NDArray[np.float64]
COLUMNS = ["parameter", "group", "unit", "nominal", "identified", "std", "method"]


def _angle(v: Array) -> float:
    """φ (deg) with Ψ(φ) ∥ v, for v = (y, z) of the mechanism plane."""
    return float(angle_of(np.array([0.0, v[0], v[1]])))


def _table(jp: JointPoints, nominal: Model, names: Sequence[str], methods: Sequence[str],
           h: Callable[[Array], Array]) -> pd.DataFrame:
    value, cov = propagate(lambda b: h(b[0].reshape(5, 2)), [jp.yz.ravel()], [jp.cov], [1e-5])
    return pd.DataFrame({"parameter": list(names), "group": [BY_NAME[n].group for n in names],
                         "unit": [BY_NAME[n].unit for n in names], "nominal": [nominal[n] for n in names],
                         "identified": value, "std": np.sqrt(np.diag(cov)), "method": list(methods)})


def joint_offsets(jp: JointPoints, nominal: Model) -> pd.DataFrame:
    """q̃_a = angle(B − A) − q̂_a and q̃_c = angle(D − C) − q̂_c at home (eq. 31–32)."""
    ja, jc = PROXIMAL[jp.mechanism]
    qa, qc = f"q{ja + 1}", f"q{jc + 1}"
    i = jp.mechanism[1]

    def h(p: Array) -> Array:
        A, B, C, D = (p[POINTS.index(n)] for n in "ABCD")
        return np.array([wrap_deg(_angle(B - A) - nominal.home[qa]), wrap_deg(_angle(D - C) - nominal.home[qc])])

    methods = [f"atan2(−(y_B{i} − y_A{i}), z_B{i} − z_A{i}) − home {qa}",
               f"atan2(−(y_D{i} − y_C{i}), z_D{i} − z_C{i}) − home {qc}"]
    return _table(jp, nominal, [f"dq{ja + 1}", f"dq{jc + 1}"], methods, h)


def assembly(jp: JointPoints, nominal: Model) -> pd.DataFrame:
    """y_Oi, z_Oi = midpoint of A_i C_i; θ_i = atan2(y_C − y_A, z_A − z_C) (eq. 33–35)."""
    i = jp.mechanism[1]

    def h(p: Array) -> Array:
        A, C = p[0], p[2]
        mid = 0.5 * (A + C)
        return np.array([mid[0], mid[1], np.degrees(np.arctan2(C[0] - A[0], A[1] - C[1]))])

    methods = [f"midpoint of A{i} C{i} (y)", f"midpoint of A{i} C{i} (z)", f"atan2(y_C{i} − y_A{i}, z_A{i} − z_C{i})"]
    return _table(jp, nominal, [f"y_O{i}", f"z_O{i}", f"theta_{i}"], methods, h)


LENGTHS = {"0": ("A", "C"), "1": ("A", "B"), "2": ("B", "E"), "3": ("C", "D"), "4": ("D", "E")}


def link_lengths(jp: JointPoints, nominal: Model) -> pd.DataFrame:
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
    return _table(jp, nominal, [f"l_{i}{j}" for j in LENGTHS], methods, h)


def world_parameters(world: WorldFrame, nominal: Model) -> pd.DataFrame:
    """Group 1 rows from the world frame stage."""
    std = np.sqrt(np.diag(world.cov))[:6]
    return pd.DataFrame({"parameter": WORLD_PARAMS, "group": 1, "unit": [BY_NAME[n].unit for n in WORLD_PARAMS],
                         "nominal": [nominal[n] for n in WORLD_PARAMS],
                         "identified": [world.params[n] for n in WORLD_PARAMS], "std": std,
                         "method": "frame of PW1–3; plate plane −r; guide line; origin hole"})


def parameter_table(nominal: Model, identified: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """All 36 parameters in MODEL.md order; what was not identified keeps its nominal value (std NaN)."""
    found = pd.concat(list(identified), ignore_index=True).set_index("parameter")
    dup = found.index[found.index.duplicated()].tolist()
    if dup:
        raise ValueError(f"parameters identified twice: {dup}")
    rows = []
    for name in NAMES:
        if name in found.index:
            rows.append({"parameter": name, **found.loc[name].to_dict()})
        else:
            spec = BY_NAME[name]
            rows.append({"parameter": name, "group": spec.group, "unit": spec.unit, "nominal": nominal[name],
                         "identified": nominal[name], "std": np.nan,
                         "method": f"nominal ({GROUP_NAMES[spec.group]}: not identified by direct measurement)"})
    df = pd.DataFrame(rows, columns=COLUMNS)
    df["group"] = df["group"].astype(np.int64)
    return df


def calibrated_model(nominal: Model, table: pd.DataFrame) -> Model:
    """The nominal model with the identified values."""
    return nominal.replace(**{str(r.parameter): float(r.identified) for r in table.itertuples(index=False)})
