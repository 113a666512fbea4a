"""The end-effector identification's vocabulary: the parameters of groups 5 and 6, what the
tool SMR cannot see and is held by convention, what the fit estimates, and the observable
combinations (docs/MODEL.md). A leaf, so that the artifact schemas and the report can name
them without importing the fit.
"""

from __future__ import annotations

from calib.params import DIRECT_GROUPS, names_in_group

__all__ = ["COMBINATIONS", "CONVENTION", "COV_NAMES", "DIRECT_NAMES", "FREE", "PARAMS"]

#: every parameter of groups 5 and 6, in table order: the columns of the identifiability SVD
PARAMS: tuple[str, ...] = (*names_in_group(5), *names_in_group(6))
#: the directions the tool SMR cannot see, held at nominal, and why (docs/MODEL.md)
CONVENTION: dict[str, str] = {
    "d_e1": "held at nominal: d_e1 does not enter the tool SMR's position",
    "d_e2": "held at nominal: d_e2 does not enter the tool SMR's position",
    "dq1": "held at 0: only d_f1 + q̃1 and d_f2 + q̃1 are seen, so d_f1 and d_f2 carry q̃1",
    "d_fw": "held at nominal: only d_fw + smr_x is seen (both along F1→F2), so smr_x carries the sum",
}
#: what the fit estimates
FREE: tuple[str, ...] = tuple(n for n in PARAMS if n not in CONVENTION)
#: groups 1–4, which the refinement fits again with their direct estimate as a prior
DIRECT_NAMES: tuple[str, ...] = tuple(n for g in DIRECT_GROUPS for n in names_in_group(g))
#: what the covariance row of the end-effector parameter table runs over, whether groups 1–4
#: were refined or held (NaN where not estimated): one fixed layout for every campaign
COV_NAMES: tuple[str, ...] = (*DIRECT_NAMES, *PARAMS)
#: the observable combinations, as coefficients over PARAMS, and how they read
COMBINATIONS: dict[str, dict[str, float]] = {
    "d_f1 + dq1": {"d_f1": 1.0, "dq1": 1.0},
    "d_f2 − d_f1": {"d_f2": 1.0, "d_f1": -1.0},
    "d_fw + smr_x": {"d_fw": 1.0, "smr_x": 1.0},
    "smr_y": {"smr_y": 1.0},
    "smr_z": {"smr_z": 1.0},
    "dq6": {"dq6": 1.0},
    "b_q1": {"b_q1": 1.0},
}
