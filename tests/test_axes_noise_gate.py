"""The circle fits and link frames judged against the noise (issue 16, item 1).

A nest that wobbles in its seat (20–30 µm per coordinate on top of the tracker's ~7 µm) leaves
a circle, or a link's rigid shape, that no robust rejection catches: every shot is a little
off, none far. The fit's RMS is judged against the tracker's stated σ (times the anisotropy
and with a seating allowance, :func:`calib.fit.gate.judge_fits`), or, in an export without
``sigma``, against the session's other fits pooled. The fixture's clean sessions pass with a
margin; the wobbling nest stops the run naming the file, the fit, the RMS against the noise
and the likely cause.
"""

from __future__ import annotations

import functools
import re

import numpy as np
import pandas as pd
import pytest
from scipy.stats import chi2

import calib.identify.circle_fits as circle_fits
from calib.campaign import read_campaign
from calib.fit.gate import ANISOTROPY, GATE_ALPHA, judge, judge_fits
from calib.identify import AxisError, session_axes
from tests.support.paths import FIXTURE

#: what a wobbling nest adds to each coordinate of each of its shots (mm): in a link frame one
#: nest of three, its wobble shared with the other two by the rigid fit, must wobble more
WOBBLE = {"circle": 0.020, "link frame": 0.030}


@functools.cache
def _campaign():
    return read_campaign(FIXTURE)


def _axes(key: str, df: pd.DataFrame):
    c = _campaign()
    return session_axes(df, key, c.config["nests"], c.nominal)


def _wobble(df: pd.DataFrame, nest: str, size: float, seed: int = 16) -> pd.DataFrame:
    out = df.copy()
    at = (out["target"] == nest) & out["pose"].notna()
    out.loc[at, ["x", "y", "z"]] += np.random.default_rng(seed).normal(0.0, size, (int(at.sum()), 3))
    return out


def _no_sigma(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(sigma=np.nan)


def test_the_known_noise_gate_by_hand() -> None:
    """s² = 2σ² over 30 dof against σ² known: the limit is σ² χ²⁻¹(1 − α; 30)/30 + a²."""
    sigma, a = 0.007, 0.010
    j = judge(30 * 2 * sigma**2, 30, sigma**2, None, a, "stated")
    limit = sigma**2 * chi2.ppf(1 - GATE_ALPHA, 30) / 30 + a**2
    assert j.allowed == pytest.approx(np.sqrt(limit), rel=1e-12)
    assert j.ratio == pytest.approx(np.sqrt(2.0), rel=1e-12)
    assert j.passed == (2 * sigma**2 <= limit)
    assert j.reference == "stated"


def test_judge_fits_takes_the_stated_noise_times_the_anisotropy() -> None:
    fits = {"a": (40 * 0.007**2, 40), "b": (40 * 0.030**2, 40)}
    judged = judge_fits(fits, 0.007**2)
    assert judged["a"].noise == pytest.approx(0.007 * np.sqrt(ANISOTROPY))
    assert judged["a"].passed and not judged["b"].passed
    # without a stated noise, each against the other: one fit alone is not judged
    assert set(judge_fits({"a": fits["a"]}, None)) == set()
    assert {k: j.reference for k, j in judge_fits(fits, None).items()} == {"a": "others", "b": "others"}


@pytest.mark.parametrize("stated", [True, False], ids=["stated sigma", "no sigma column"])
def test_the_clean_sessions_pass_with_a_margin(stated: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    worst: list[float] = []

    def spy(fits, stated_var, allowance):
        out = judge_fits(fits, stated_var, allowance)
        worst.extend(j.rms / j.allowed for j in out.values())
        return out

    monkeypatch.setattr(circle_fits, "judge_fits", spy)
    for key, df in _campaign().sessions.items():
        if key.startswith(("joints/", "links/")):
            _axes(key, df if stated else _no_sigma(df))
    assert len(worst) >= 36  # every circle and link frame of the six sessions
    assert max(worst) < 0.8


@pytest.mark.parametrize(
    ("fit", "key", "nest", "expected"),
    [
        (
            "circle",
            "joints/m1_q2",
            "M1N1",
            r"joints/m1_q2\.tracker\.csv: the circle of nest M1N1 about A1 \(tracker frame\) leaves an RMS of "
            r"0\.0[12]\d\d mm, \d\.\d× {noise} \(0\.00\d\d mm\); the noise and a seating of 0\.010 mm allow "
            r"0\.01\d\d mm at most: is M1N1 loose, or not fixed to L11 as campaign\.yaml says\?",
        ),
        (
            "link frame",
            "links/m1",
            "M1N1",
            r"links/m1\.tracker\.csv: the rigid shape of L11's nests \(M1N1, M1N2, M1N3\) leaves an RMS of "
            r"0\.0[12]\d\d mm, \d\.\d× {noise} \(0\.00\d\d mm\); the noise and a seating of 0\.010 mm allow "
            r"0\.01\d\d mm at most: a loose nest, or an SMR not seated in it\?",
        ),
    ],
    ids=["circle", "link frame"],
)
@pytest.mark.parametrize("stated", [True, False], ids=["stated sigma", "no sigma column"])
def test_a_wobbling_nest_stops_its_session(fit: str, key: str, nest: str, expected: str, stated: bool) -> None:
    df = _wobble(_campaign().sessions[key], nest, WOBBLE[fit])
    noise = "the tracker's stated noise" if stated else "the noise of the session's other fits"
    with pytest.raises(AxisError) as info:
        _axes(key, df if stated else _no_sigma(df))
    assert re.fullmatch(expected.format(noise=re.escape(noise)), str(info.value)), str(info.value)
