"""The carriage's map (:class:`calib.error_maps.GuideMap`) as a block of the end-effector refinement.

The carriage moves rigidly off the ideal guide: a translation t(q1) and a rotation ω(q1) of
tens of µrad (docs/MODEL.md, 8.7). Two kinds of shots see it: the tool shots, at lever arms
from the carriage that vary by the tool box, and the guide session's SMR, at one lever arm
over the whole travel. The rotations' own effect (beyond what they do at the tool's mean lever
arm) is below what these shots can tell, so the map fits the translations as the tool sees
them (:data:`FITTED`), each a Legendre series of degrees 1 … d over the tool poses' q1 span
with a Gaussian prior per coefficient (:data:`PRIOR`); d is chosen by the Bayesian information
criterion (:func:`calib.identify.endeffector.identify_end_effector`).

The guide rows are taken at the direct world frame: the world frame was fitted to these same
shots, and letting them move it again would count them twice. The carriage lags its command by
half the guide's lost motion in the direction of the last move (:mod:`calib.backlash`), in the
guide session as in the tool sessions: the session's first pose, reached from home the other
way, sits b_q1 from where the others would put it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.polynomial import legendre
from numpy.typing import NDArray

from calib.backlash import backlash_direction, backlash_lag
from calib.campaign import pose_rows
from calib.campaign.layout import GUIDE_KEY
from calib.error_maps import CARRIAGE_TERMS, ErrorMaps, GuideMap, carriage_shift
from calib.identify.world import WorldFrame
from calib.rotations import apply

Array = NDArray[np.float64]

#: each coefficient's prior standard deviation, per series of :data:`CARRIAGE_TERMS`: 20 µm
#: for a translation, 0.005° (87 µrad) for a rotation; the straightest guides' maps stay
#: inside them by a factor of three, the most bent ones (60 µm, 80 µrad) reach them
PRIOR = np.array([0.02, 0.02, 0.02, 0.005, 0.005, 0.005])
#: the series the refinement fits, indices into :data:`CARRIAGE_TERMS`: the translations
#: (the rotations' own effect is below what these sessions can tell: docs/METHOD.md)
FITTED = (0, 1, 2)
#: the series' count
SERIES = len(FITTED)
# the map's score statistic takes its columns as linear: a translation's shift is linear in
# its coefficients, a rotation's is not
assert all(i < 3 for i in FITTED), "the carriage map's fitted series must be translations"


@dataclass(frozen=True)
class GuideRows:
    """The guide SMR's shots as rows of the refinement: ``p_0 (n, 3)`` in Φ_0 at the direct
    world frame, at commanded ``q1 (n,)``, reached by a last move of direction ``s (n,)``
    (:func:`calib.backlash.backlash_direction`, from home in the session's visiting order)."""

    p_0: Array
    q1: Array
    s: Array

    @classmethod
    def from_session(cls, world: WorldFrame, guide: pd.DataFrame, outliers: pd.DataFrame, home_q1: float) -> GuideRows:
        """The registered world/guide session's shots that the world stage kept (its
        ``outliers``, the ``world.outliers`` table, left out); ``home_q1``: where the session
        starts (the directions are those of every pose, the left-out ones included)."""
        df = pose_rows(guide).sort_values("pose", kind="stable")
        s = backlash_direction(df["q1"].to_numpy(dtype=float), home_q1)
        session = str(df["session"].iloc[0]) if "session" in df.columns else GUIDE_KEY
        gone = outliers.loc[outliers["session"] == session, "pose"].to_numpy() if len(outliers) else []
        keep = ~df["pose"].isin(gone).to_numpy()
        p_0 = apply(world.T_0_L(), df[["x", "y", "z"]].to_numpy(dtype=float)[keep])
        return cls(p_0, df["q1"].to_numpy(dtype=float)[keep], np.asarray(s, dtype=float)[keep])

    def carriage(self, b_q1: float) -> Array:
        """``(n,)`` where the carriage is: the commanded q1 and the backlash lag (mm)."""
        return np.asarray(self.q1 + backlash_lag(b_q1, self.s), dtype=np.float64)

    def start(self) -> Array:
        """``(3,)`` the SMR's place on the carriage at q1 = 0 (the geometric model's Φ_0), the mean."""
        lever = self.p_0.copy()
        lever[:, 0] -= self.q1
        return np.asarray(lever.mean(axis=0), dtype=np.float64)

    def residuals(self, maps: ErrorMaps, c_g: Array, b_q1: float) -> Array:
        """``(n, 3)``: measured less predicted, the SMR at ``c_g + [q1', 0, 0]`` moved by
        ``maps``, q1' the carriage's place with the backlash ``b_q1`` (:meth:`carriage`)."""
        q1 = self.carriage(b_q1)
        p = np.repeat(c_g[None, :], len(q1), axis=0)
        p[:, 0] += q1
        return np.asarray(self.p_0 - (p + carriage_shift(maps, q1, p)), dtype=np.float64)


def span_of(q1: Array) -> tuple[float, float]:
    """``(centre, half)`` of the q1 values ``q1 : (n,)`` (mm): the map is held beyond them."""
    lo, hi = float(np.min(q1)), float(np.max(q1))
    return 0.5 * (lo + hi), max(0.5 * (hi - lo), 1.0)


def carriage_maps(base: ErrorMaps, span: tuple[float, float], home_q1: float, coef: Array) -> ErrorMaps:
    """``base`` (its joint maps kept) with the carriage's map of ``coef : (s, d)``, degrees 1 … d
    of each fitted series (:data:`FITTED`), over ``span`` (:func:`span_of`)."""
    series: list[tuple[float, ...]] = [()] * len(CARRIAGE_TERMS)
    for i, c in zip(FITTED, coef, strict=True):
        series[i] = (0.0, *map(float, c))
    return ErrorMaps(GuideMap(span[0], span[1], home_q1, *series), base.joints)


def basis(span: tuple[float, float], home_q1: float, q1: Array, degree: int) -> Array:
    """``(n, d)``: P_j(u) − P_j(u_home), j = 1 … d, at ``q1 : (n,)`` (u clipped as the map is):
    a fitted series' shift is ``basis @ coef``."""
    u = np.clip((np.asarray(q1, dtype=float) - span[0]) / span[1], -1.0, 1.0)
    u0 = np.clip((home_q1 - span[0]) / span[1], -1.0, 1.0)
    return np.asarray(legendre.legvander(u, degree)[:, 1:] - legendre.legvander(np.array([u0]), degree)[:, 1:])


def prior_scale(degree: int) -> Array:
    """``(6 d,)`` each coefficient's prior σ, in the order of ``coef.ravel()``."""
    return np.repeat(PRIOR[list(FITTED)], degree)
