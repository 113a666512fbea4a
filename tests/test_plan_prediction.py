"""A plan measured on true robots that are not the nominal: the pipeline calibrates from it,
the calibrated ISO program closes the loop, and the predicted σ is what the runs report and
what Monte Carlo over many robots gives (issue "medrue plan", acceptance)."""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.campaign import read_campaign
from calib.identify import identify
from calib.identify.tool_names import COMBINATIONS, CONVENTION
from calib.iso.assess import assess, summary
from calib.iso.program import iso_program
from calib.model import Model, load_model
from calib.plan.make import Plan, make_plan
from calib.plan.predict import measure_plan
from calib.simulate import make_scenario, random_truth, simulate_program
from calib.simulate.writer import write_session
from tests.support.paths import NOMINAL_PATH
from tests.support.plans import plan_folder, spec_plan

pytestmark = pytest.mark.slow

#: the robots measured on the plan (seeds of their truth and of their noise)
ROBOT_SEEDS = tuple(range(201, 207))
MAX_APA = MAX_RPA = 0.03


def carried_truth(truth: Model, nominal: Model, name: str) -> float:
    """What the identified ``name`` should equal: its truth, plus what it carries of a parameter
    held by the convention (smr_x carries d_fw − its nominal, docs/MODEL.md)."""
    for combination in COMBINATIONS.values():
        held = [h for h in combination if h in CONVENTION]
        if name in combination and held and len(combination) == 2:
            return truth[name] + sum(combination[h] * (truth[h] - nominal[h]) for h in held) / combination[name]
    return truth[name]


def _plan(root: str) -> Plan:
    return spec_plan(Path(root))


@functools.cache
def _measured(root: str, seed: int) -> pd.DataFrame:
    """The parameters the pipeline reports for the plan measured on the seed's true robot, with the truth."""
    plan = _plan(root)
    nominal = load_model(NOMINAL_PATH)
    truth = random_truth(nominal, np.random.default_rng(seed))
    folder = Path(tempfile.mkdtemp(prefix="medrue-plan-test-")) / f"robot{seed}"
    campaign = measure_plan(nominal, plan.config, plan.iso, plan.programs, seed, folder, truth=truth)
    ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    table = ident.parameters[np.isfinite(ident.parameters["std"].to_numpy(float))].copy()
    table["truth"] = [carried_truth(truth, nominal, n) for n in table["parameter"]]
    table["error"] = table["identified"] - table["truth"]
    program = iso_program(ident.calibrated, plan.iso)
    write_session(folder, simulate_program(make_scenario(truth, seed), program, "iso/calibrated/s01"))
    sessions = read_campaign(folder).sessions
    after = summary(assess(ident.world, {k: v for k, v in sessions.items() if k.startswith("iso/calibrated/")}, "c"))
    table.attrs["iso"] = after
    return table


@pytest.fixture(scope="module")
def root(shared_dir: Path) -> str:
    return str(shared_dir)


@pytest.mark.parametrize("seed", ROBOT_SEEDS[:2])
def test_a_plan_calibrates_a_robot_that_is_not_the_nominal(seed: int, root: str) -> None:
    measured = _measured(root, seed)
    after = measured.attrs["iso"]
    assert after["max_APA"] <= MAX_APA and after["max_RPA"] <= MAX_RPA, after
    predicted = _plan(root).prediction.parameters.set_index("parameter")["std"]
    ratio = measured.set_index("parameter")["std"] / predicted.reindex(measured["parameter"]).to_numpy()
    print(ratio.round(2).to_string())
    assert ratio.notna().all()
    assert ((ratio > 0.5) & (ratio < 2.0)).mean() >= 0.9


def test_the_predicted_sigma_is_the_monte_carlo_spread(root: str) -> None:
    tables = [_measured(root, s) for s in ROBOT_SEEDS]
    errors = pd.concat(tables).groupby("parameter")["error"]
    spread = np.sqrt(errors.apply(lambda e: float(np.mean(np.square(e)))))
    predicted = _plan(root).prediction.parameters.set_index("parameter")["std"]
    ratio = (spread / predicted.reindex(spread.index)).dropna()
    print(ratio.round(2).sort_values().to_string())
    assert len(ratio) == len(predicted)
    assert ((ratio > 0.5) & (ratio < 2.0)).mean() >= 0.9, ratio


def test_target_u_takes_the_fewest_poses_that_reach_it(tmp_path: Path) -> None:
    folder = plan_folder(tmp_path / "c")
    loose = make_plan(folder, target_u=0.05, advise=False, stations=1)
    assert len(loose.programs["tool/ee1"]) == 40  # the first count of the ladder reaches it
    worst = loose.prediction.u_map.loc[loose.prediction.u_map["region"] == "ISO box", "U"].max()
    assert worst <= 0.05
