"""ISO 9283 on the fixture: the calibrated model's validation run against the nominal one."""

from __future__ import annotations

import numpy as np
import pandas as pd

from calib.iso.assess import assess, summary
from tests.support.campaigns import Simulated


def _metrics(result: Simulated, model: str) -> pd.DataFrame:
    sessions = {k: v for k, v in result.campaign.sessions.items() if k.startswith(f"iso/{model}/")}
    return assess(result.ident.world, sessions, model)


def test_calibration_improves_apa_twentyfold(fixture_result: Simulated) -> None:
    before, after = _metrics(fixture_result, "nominal"), _metrics(fixture_result, "calibrated")
    with pd.option_context("display.width", 200):
        print("\nISO 9283 before calibration (iso/nominal), mm\n", before.round(3).to_string(index=False))
        print("\nISO 9283 after calibration (iso/calibrated), mm\n", after.round(3).to_string(index=False))
    b, a = summary(before), summary(after)
    print(f"\nmax APA {b['max_APA']:.3f} -> {a['max_APA']:.3f} mm; max RPA {b['max_RPA']:.3f} -> {a['max_RPA']:.3f} mm")
    assert a["max_APA"] < 0.03 and a["max_RPA"] < 0.03
    assert b["max_APA"] >= 20 * a["max_APA"]
    # MODEL.md: with Table 4's identified column as the truth, APA before is about 25–41 mm
    assert 20.0 < b["max_APA"] < 45.0
    assert list(after["n"]) == [240] + [30] * 8
    assert np.isnan(after.loc[0, "RPA"]) and (after["RPA"].iloc[1:] < 0.5).all()


def test_repeatability_matches_the_simulated_noise(fixture_result: Simulated) -> None:
    """RP reflects tracker noise and backlash only; compensating the backlash shrinks P1's x spread."""
    before, after = _metrics(fixture_result, "nominal"), _metrics(fixture_result, "calibrated")
    # P1 is approached from both x directions, so before compensation the 76 μm backlash spreads it in x
    assert 0.04 < before.loc[0, "RPx"] < 0.09
    # with the compensated program the carriage lands on the same spot from either side
    assert after.loc[0, "RPx"] < 0.6 * before.loc[0, "RPx"]
    assert (after["RP"] < 0.05).all()
    assert np.allclose(before["RP"].iloc[1:], after["RP"].iloc[1:], atol=0.02)
