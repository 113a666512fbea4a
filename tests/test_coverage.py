"""The stated U holds on the robot: Monte Carlo over simulated campaigns whose truth is known.

As a lab would check it (issue 15): 300 random targets over twice the ISO box become a program
of the calibrated robot with its U (what ``medrue compensate`` does: the calibrated inverse
kinematics, the backlash compensated for the visiting order, the campaign's uncertainty
budget), the program runs on the true robot (its joints' jitter included), and the SMR's true
error is compared with U. Over the campaigns, 90–99 % of the errors must lie within U, and U
must not be inflated: its median at most twice the errors' 95th percentile. Both for robots
that are exactly the geometric model and for robots with errors outside it (MODEL.md: a guide
that is not straight, transmission errors of the joints), at their realistic sizes and at twice
them, each at its own seeds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from calib.iso.program import target_program
from calib.simulate.robot import true_smr_positions
from calib.uncertainty import position_uncertainty
from tests.support.campaigns import Simulated, budget_of, random_targets, scenario_of, simulated_seeds
from tests.support.paths import SEEDS

#: targets per campaign, spread uniformly over twice the ISO box (the acceptance check's)
TARGETS = 300
BOX_SCALE = 2.0
#: the share of errors within U over all campaigns of one kind, and U's allowed size
COVERAGE_WINDOW = (0.90, 0.99)
MAX_U_OVER_P95 = 2.0
#: no single campaign may be far off. A campaign's own coverage is not 95 %: its targets share
#: one realisation of the parameters' errors, so most campaigns cover all their targets and a
#: few, whose parameters came out 1.5–2 σ off, cover 60–85 % of them (20 exact campaigns:
#: 0.63 the lowest). U promises 95 % over campaigns; half is the floor of a sane one.
MIN_CAMPAIGN_COVERAGE = 0.5
#: the share of campaigns whose targets with the larger half of U have the larger errors
MIN_TRACKING = 0.8
#: the robots with errors outside the model: seeds of their own (the exact robots are SEEDS), 10
#: of each size: a campaign's targets share one realisation of its errors, so 5 campaigns gave
#: 94–99.4 % as the seeds fell (issue 15: at least 20 campaigns, both kinds; 40 in all here)
OUTSIDE_SEEDS = tuple(range(201, 211))


def errors_and_u(sim: Simulated, level: str, seed: int) -> pd.DataFrame:
    """Per target: the true SMR's distance from it when the program runs (mm), U (mm) and
    whether the target is outside the measured volume."""
    model = sim.ident.calibrated
    p_W = random_targets(sim, seed, TARGETS, BOX_SCALE)
    gamma = np.full(len(p_W), float(sim.campaign.config["iso"].get("gamma", 180.0)))
    labels = [f"target {k + 1}" for k in range(len(p_W))]
    made = target_program(model, p_W, gamma, labels, float(model.home["q1"]), np.arange(1, len(p_W) + 1))
    budget, _ = budget_of(sim)
    U, extrapolated = position_uncertainty(budget, model, made.q_ik, p_W, made.s)
    scenario = scenario_of(seed, level)
    q = made.table[[f"q{j}" for j in range(1, 7)]].to_numpy(dtype=float)
    p_true = true_smr_positions(scenario, q, np.random.default_rng([seed, 555]), float(scenario.truth.home["q1"]))
    error = np.linalg.norm(p_true - p_W, axis=1)
    return pd.DataFrame({"seed": seed, "error": error, "U": U, "extrapolated": extrapolated})


KINDS = {
    "exactly the geometric model": ("none", SEEDS),
    "errors outside the model": ("realistic", OUTSIDE_SEEDS),
    # issue 18: twice the realistic sizes (a 48 µm bow of the guide), the same robots' shapes
    "twice the errors outside the model": ("double", OUTSIDE_SEEDS),
}


@pytest.mark.slow
@pytest.mark.parametrize(("level", "seeds"), KINDS.values(), ids=KINDS.keys())
def test_u_covers_the_true_errors(level: str, seeds: tuple[int, ...], campaigns_dir) -> None:
    sims = simulated_seeds(seeds, campaigns_dir, level)
    table = pd.concat([errors_and_u(sim, level, seed) for sim, seed in zip(sims, seeds, strict=True)])
    within = table["error"] <= table["U"]
    per_campaign = within.groupby(table["seed"]).mean()
    p95 = float(np.percentile(table["error"], 95))
    ratio = float(table["U"].median()) / p95
    summary = (
        f"{len(seeds)} campaigns × {TARGETS} targets: {within.mean():.1%} within U "
        f"(extrapolated {within[table['extrapolated']].mean():.1%} of {int(table['extrapolated'].sum())}), "
        f"median U {1e3 * table['U'].median():.1f} µm, p95 error {1e3 * p95:.1f} µm, ratio {ratio:.2f}; "
        f"per campaign {per_campaign.round(3).to_dict()}"
    )
    print(summary)
    assert COVERAGE_WINDOW[0] <= within.mean() <= COVERAGE_WINDOW[1], summary
    assert ratio <= MAX_U_OVER_P95, summary
    assert per_campaign.min() >= MIN_CAMPAIGN_COVERAGE, summary
    # U is no blanket: where it is larger (outside the measured volume, far from the tool
    # poses), the errors are larger too. Within each campaign: pooled, a campaign whose U is
    # large and errors small (a well-measured robot stated cautiously) would hide the shape
    tracks = {
        seed: bool(rows.loc[big, "error"].median() > rows.loc[~big, "error"].median())
        for seed, rows in table.groupby("seed")
        for big in [rows["U"] > rows["U"].median()]
    }
    assert sum(tracks.values()) >= MIN_TRACKING * len(tracks), f"{summary}; U tracks the errors: {tracks}"


def rejected_shots(sim: Simulated) -> int:
    """The shots a clean campaign's fits left out: the world's, every circle fit's, the tool's."""
    ident = sim.ident
    n = len(ident.world.outliers) + sum(len(axes.outliers) for axes in ident.axes.values())
    if ident.end_effector is not None:
        n += int(ident.end_effector.residuals["outlier"].sum())
    return n


@pytest.mark.slow
def test_clean_campaigns_lose_almost_no_shots(campaigns_dir) -> None:
    # the outlier rule's family-wise rate (calib.fit.robust.FAMILY_ALPHA, 1 % of clean
    # campaigns lose any shot): over 20 clean campaigns about 0.2 lose one; 3 or more in all
    # is a chance below 0.2 % (Poisson, mean 0.2)
    sims = simulated_seeds(SEEDS, campaigns_dir)
    lost = {seed: rejected_shots(sim) for sim, seed in zip(sims, SEEDS, strict=True)}
    assert sum(lost.values()) <= 2, lost
