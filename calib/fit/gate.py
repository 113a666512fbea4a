"""Every direct fit judged against the tracker's noise before its result is used.

A fit of tracker shots (the plate's plane, the origin's repeated shots) leaves residuals whose
variance ``s²`` (``ν`` degrees of freedom) must match the noise ``σ²`` the campaign's repeated
shots measure (``ν_n`` degrees of freedom): for clean shots ``s² / σ²`` follows Fisher's
F(ν, ν_n). A fit is refused when

    s² > σ² · F⁻¹(1 − GATE_ALPHA; ν, ν_n) + allowance²

``GATE_ALPHA`` is the false-alarm rate per fit (a campaign has a handful of such fits: about
0.05 % of clean campaigns would stop), and ``allowance`` the physical deviation the fit may
carry besides the noise (a plate's flatness, :data:`PLATE_FLATNESS`). The residuals the fit
is judged by are those left after its outliers (:mod:`calib.fit.robust`): a beam break is an
outlier, a warped plate or shots of the wrong points are a fit far beyond the noise.

Examples
--------
>>> j = judge(residual_ss=17 * 0.0065**2, dof=17, noise_var=0.0065**2, noise_dof=40)
>>> j.passed, round(j.ratio, 2)
(True, 1.0)
>>> judge(residual_ss=17 * 0.29**2, dof=17, noise_var=0.0065**2, noise_dof=40).passed
False
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from calib.fit.quantiles import chi2_ppf, f_ppf

__all__ = [
    "ANISOTROPY",
    "GATE_ALPHA",
    "PLATE_FLATNESS",
    "SEATING",
    "Judgement",
    "judge",
    "judge_fits",
    "judge_groups",
]

#: the chance that a clean fit is refused (per fit)
GATE_ALPHA = 1e-4
#: how much more than the tracker's stated σ (the RMS of its three coordinates' σ) one direction
#: of a residual may see: the transverse σ of a distant shot, with a precise range, is
#: sqrt(3/2) of that RMS
ANISOTROPY = 1.5
#: the flatness a plate's top surface may have besides the noise (mm): a grade-1 surface
#: plate of about 1 m is flat to about 10 µm (ISO 8512-2)
PLATE_FLATNESS = 0.010
#: what one SMR nest's repeated shots may scatter by besides the pooled noise (mm, per
#: coordinate): the SMR reseated in its nest between shots (a few µm), and the tracker's noise
#: at that nest's distance, which differs from the others' by tens of percent
SEATING = 0.010


@dataclass(frozen=True)
class Judgement:
    """A fit's residual RMS against what the noise allows.

    rms : the fit's residual RMS, ``sqrt(s²)`` (mm).
    noise : the noise's σ along the residuals (mm).
    allowed : the largest RMS the gate accepts (mm).
    ratio : ``rms / noise``.
    passed : ``rms <= allowed``.
    reference : what the noise is: ``"repeats"`` (a pooled estimate), ``"stated"`` (the
        tracker's own σ of the shots) or ``"others"`` (the other fits of the session, pooled).
    """

    rms: float
    noise: float
    allowed: float
    ratio: float
    passed: bool
    reference: str = "repeats"


def judge(
    residual_ss: float,
    dof: int,
    noise_var: float,
    noise_dof: int | None,
    allowance: float = 0.0,
    reference: str = "repeats",
) -> Judgement:
    """Judge a fit whose residuals' sum of squares is ``residual_ss`` over ``dof`` degrees of
    freedom against the noise variance ``noise_var`` estimated with ``noise_dof`` (module
    docstring); ``noise_dof=None``: a variance taken as known (the χ² test,
    ``s² ≤ σ² χ²⁻¹(1 − GATE_ALPHA; ν) / ν + allowance²``). Raises ValueError for a fit
    without degrees of freedom."""
    if dof < 1 or (noise_dof is not None and noise_dof < 1):
        raise ValueError(f"a fit is judged with at least 1 degree of freedom, got {dof} (noise: {noise_dof})")
    s2 = float(residual_ss) / dof
    quantile = chi2_ppf(1.0 - GATE_ALPHA, dof) / dof if noise_dof is None else f_ppf(1.0 - GATE_ALPHA, dof, noise_dof)
    limit = float(noise_var) * float(quantile) + allowance**2
    noise = float(np.sqrt(noise_var))
    rms = float(np.sqrt(s2))
    return Judgement(rms, noise, float(np.sqrt(limit)), rms / noise, s2 <= limit, reference)


def judge_fits(
    fits: Mapping[str, tuple[float, int]], stated_var: float | None, allowance: float = SEATING
) -> dict[str, Judgement]:
    """Each of a session's fits (name -> ``(residual sum of squares (mm²), dof)``) judged
    against the noise: the tracker's stated variance per coordinate when the export gives one
    (``stated_var``; taken as known, times :data:`ANISOTROPY`), else the other fits' pooled
    residual variance (Fisher's F). A fit with no other beside it and no stated noise is left
    out, as are fits without degrees of freedom.

    >>> rng = np.random.default_rng(2)
    >>> fits = {k: (float(np.sum(rng.normal(0, 0.007, 40) ** 2)), 34) for k in "abc"}
    >>> fits["loose"] = (float(np.sum(rng.normal(0, 0.04, 40) ** 2)), 34)
    >>> {k: j.passed for k, j in judge_fits(fits, None).items()}
    {'a': True, 'b': True, 'c': True, 'loose': False}
    >>> {k: j.passed for k, j in judge_fits(fits, 0.007**2).items()}
    {'a': True, 'b': True, 'c': True, 'loose': False}
    """
    usable = {k: (float(ss), int(dof)) for k, (ss, dof) in fits.items() if dof >= 1}
    out = {}
    for k, (ss, dof) in usable.items():
        if stated_var is not None:
            out[k] = judge(ss, dof, stated_var * ANISOTROPY, None, allowance, "stated")
            continue
        others = [o for o in usable if o != k]
        if others:
            noise_dof = sum(usable[o][1] for o in others)
            out[k] = judge(ss, dof, sum(usable[o][0] for o in others) / noise_dof, noise_dof, allowance, "others")
    return out


def judge_groups(groups: dict[str, NDArray[np.float64]], allowance: float = SEATING) -> dict[str, Judgement]:
    """Each group of repeated shots (name -> ``(n_i, 3)``, mm) judged against the noise the
    others pool: a nest whose shots scatter far more than the others' (a loose nest, an SMR
    not seated) would inflate the noise every other fit is judged by. Groups of one shot, or
    with no other group beside them, are left out.

    >>> rng = np.random.default_rng(1)
    >>> groups = {k: rng.normal(0, 0.0065, (10, 3)) for k in "abc"}
    >>> groups["d"] = rng.normal(0, 0.05, (10, 3))
    >>> {k: j.passed for k, j in judge_groups(groups).items()}
    {'a': True, 'b': True, 'c': True, 'd': False}
    """
    ss = {k: float(np.sum((g - g.mean(axis=0)) ** 2)) for k, g in groups.items() if len(g) > 1}
    dof = {k: 3 * (len(groups[k]) - 1) for k in ss}
    out = {}
    for k in ss:
        others = [o for o in ss if o != k]
        if others:
            noise_dof = sum(dof[o] for o in others)
            out[k] = judge(ss[k], dof[k], sum(ss[o] for o in others) / noise_dof, noise_dof, allowance)
    return out
