"""The joints' maps refined in the end-effector fit, with the tool shots.

A sweep sees its joint's transmission error at its nests' radius, a few tens of mm, where the
tracker's few µm are several mdeg: its map (:func:`calib.identify.error_maps.joint_map`) is
often too noisy to keep, or keeps the wrong mix of harmonics. The tool shots see the same error
at the links' length. So the refinement can fit each swept joint's harmonics 1 and 2 again,
with the sweep's map as the prior's centre and :data:`HARMONIC_PRIOR` as its spread per
coefficient. Whether it does is the criterion's (:func:`calib.identify.refinement.refine_chosen`):
only where the tool shots gain the coefficients' worth.

Coefficients here are ``(j, TERMS)`` arrays, one row per swept joint in the order of the
model's maps, in the order of :attr:`calib.identify.error_maps.MapFit.terms`
(sin1, cos1, sin2, cos2; deg).

Examples
--------
>>> from calib.error_maps import ErrorMaps, JointMap
>>> maps = ErrorMaps(joints={"q2": JointMap(home=0.0, sin=(0.002,), cos=(0.001,)), "q3": JointMap()})
>>> joints, coef = start(maps)
>>> joints, coef.tolist()
(('q2', 'q3'), [[0.002, 0.001, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
>>> with_coefficients(maps, joints, coef).joints["q2"].sin
(0.002, 0.0)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from calib.error_maps import ErrorMaps, JointMap
from calib.identify.error_maps import HARMONIC_PRIOR, MAX_HARMONIC, MapFit, harmonics

__all__ = [
    "DETERMINED",
    "HARMONIC_PRIOR",
    "TERMS",
    "determined",
    "refitted",
    "refitted_fits",
    "start",
    "with_coefficients",
]

Array = NDArray[np.float64]

#: coefficients per joint: sin and cos of every harmonic up to the sweeps' highest
TERMS = 2 * MAX_HARMONIC
#: a direction of a joint's coefficients is determined by the data where its variance after the
#: fit is under this share of the prior's: the shots then weigh more in it than the prior does
DETERMINED = 0.5


def start(maps: ErrorMaps) -> tuple[tuple[str, ...], Array]:
    """The swept joints (every joint with a map, an empty one included) and their maps'
    coefficients ``(j, TERMS)``, the harmonics the sweep did not choose at zero."""
    joints = tuple(maps.joints)
    coef = np.zeros((len(joints), TERMS))
    for i, joint in enumerate(joints):
        m = maps.joints[joint]
        coef[i, 0 : 2 * len(m.sin) : 2] = m.sin
        coef[i, 1 : 2 * len(m.cos) : 2] = m.cos
    return joints, coef


def with_coefficients(maps: ErrorMaps, joints: tuple[str, ...], coef: Array) -> ErrorMaps:
    """``maps`` with the maps of ``joints`` of ``coef : (j, TERMS)`` (each keeps its home and span)."""
    new = dict(maps.joints)
    for joint, c in zip(joints, np.asarray(coef, dtype=float).reshape(len(joints), TERMS), strict=True):
        sin, cos = tuple(map(float, c[0::2])), tuple(map(float, c[1::2]))
        new[joint] = dataclasses.replace(maps.joints[joint], sin=sin, cos=cos)
    return ErrorMaps(maps.guide, new)


def refitted(fit: MapFit, m: JointMap, cov: Array) -> MapFit:
    """The sweep's ``fit`` against the refined map ``m`` (of :data:`TERMS` coefficients, their
    covariance ``cov``): the same data, the map's terms, values and uncertainties, and what it
    leaves of the sweep's angles (the constant taken out again)."""
    coef = np.array([v for pair in zip(m.sin, m.cos) for v in pair], dtype=float)
    H = len(m.sin)
    q = np.asarray(fit.q, dtype=float)
    left = np.asarray(fit.deviation, dtype=float) - harmonics(q, H) @ coef
    left = left - left.mean() if len(left) else left
    return dataclasses.replace(
        fit,
        order=H,
        terms=tuple(f"{f}{h}" for h in range(1, H + 1) for f in ("sin", "cos")),
        value=tuple(map(float, coef)),
        std=tuple(map(float, np.sqrt(np.diag(cov)))),
        rms_with=float(np.sqrt(np.mean(left**2))) if len(left) else float("nan"),
        residual=left,
        cov=np.asarray(cov, dtype=np.float64),
        determined=determined(cov),
    )


def determined(cov: Array, prior: float = HARMONIC_PRIOR) -> int:
    """How many directions of a joint's coefficients (their covariance ``cov : (c, c)``, deg²)
    the data determine: the eigenvalues of ``cov`` under :data:`DETERMINED` · ``prior``².

    >>> determined(np.diag([1e-6, 2e-6, 20e-6, 24e-6]))
    2
    """
    return int(np.sum(np.linalg.eigvalsh(np.asarray(cov, dtype=float)) < DETERMINED * prior**2))


def refitted_fits(fits: Sequence[MapFit], maps: ErrorMaps, cov: Array) -> list[MapFit]:
    """Every sweep's fit against the refined maps (:func:`refitted`); ``cov``: the refined
    coefficients' covariance over the swept joints of ``maps`` (:func:`start`'s order)."""
    joints = start(maps)[0]
    out = []
    for fit in fits:
        i = joints.index(fit.map)
        block = cov[i * TERMS : (i + 1) * TERMS, i * TERMS : (i + 1) * TERMS]
        out.append(refitted(fit, maps.joints[fit.map], block))
    return out
