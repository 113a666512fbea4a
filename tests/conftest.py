"""Shared, cached simulated campaigns: simulating and identifying one takes a couple of seconds."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.campaign import Campaign, read_campaign
from calib.identify import Identification, identify
from calib.identify.endeffector import COMBINATIONS
from calib.model import Model, load_model
from calib.simulate import make_scenario, random_truth, simulate_campaign
from calib.simulate.writer import write_campaign

ROOT = Path(__file__).resolve().parents[1]
NOMINAL_PATH = ROOT / "raw" / "nominal.yaml"
FIXTURE = ROOT / "raw" / "fixture"
FIXTURE_TRUTH = ROOT / "tests" / "data" / "fixture_truth.yaml"
#: the 20 seeds of the uncertainty check; the first five are also the acceptance campaigns
SEEDS = tuple(range(101, 121))


@dataclass(frozen=True)
class Simulated:
    """A simulated campaign read back from its folder, its truth and what was identified."""

    truth: Model
    campaign: Campaign
    ident: Identification

    def errors(self) -> pd.DataFrame:
        """Groups 1–4 as the campaign's model has them (refined when there are tool sessions),
        with the true value, the error and error/std."""
        t = self.ident.parameters[self.ident.parameters["group"] < 5].copy()
        t["truth"] = [self.truth[n] for n in t["parameter"]]
        t["error"] = t["identified"] - t["truth"]
        t["z"] = t["error"] / t["std"]
        return t

    def direct_errors(self) -> pd.DataFrame:
        """Groups 1–4 as the direct method gave them, before any refinement."""
        t = self.errors()
        fit = self.ident.end_effector
        if fit is not None and fit.refined:
            t["identified"] = [fit.direct[n] for n in t["parameter"]]
            t["std"] = [fit.direct_std[n] for n in t["parameter"]]
            t["error"] = t["identified"] - t["truth"]
            t["z"] = t["error"] / t["std"]
        return t

    def combination_errors(self) -> pd.DataFrame:
        """The observable combinations of groups 5 and 6 against the truth."""
        fit = self.ident.end_effector
        assert fit is not None, "a campaign without tool sessions"
        t = fit.combinations()
        t["truth"] = [sum(c * self.truth[n] for n, c in COMBINATIONS[k].items()) for k in t["combination"]]
        t["error"] = t["value"] - t["truth"]
        t["z"] = t["error"] / t["std"]
        return t


def identify_folder(folder: Path, truth: Model) -> Simulated:
    campaign = read_campaign(folder)
    ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    return Simulated(truth, campaign, ident)


@functools.cache
def simulated_seed(seed: int, root: str) -> Simulated:
    """A campaign with a random true robot (deviations as large as the paper's) for ``seed``."""
    nominal = load_model(NOMINAL_PATH)
    truth = random_truth(nominal, np.random.default_rng(seed))
    scenario = make_scenario(truth, seed)
    folder = Path(root) / f"seed{seed}"
    write_campaign(folder, scenario, simulate_campaign(scenario, nominal, iso_sessions=1), NOMINAL_PATH)
    return identify_folder(folder, truth)


@functools.cache
def old_format_seed(seed: int, root: str) -> Simulated:
    """A campaign as they were before end-effector sessions: no tool/, no reference shots,
    a nominal model file without tool.q1_backlash."""
    nominal = load_model(NOMINAL_PATH)
    truth = random_truth(nominal, np.random.default_rng(seed))
    scenario = make_scenario(truth, seed, reference_shots=False)
    folder = Path(root) / f"old{seed}"
    model_file = Path(root) / f"old{seed}-nominal.yaml"
    model_file.write_text(
        "".join(line for line in NOMINAL_PATH.read_text().splitlines(keepends=True) if "q1_backlash" not in line)
    )
    write_campaign(folder, scenario, simulate_campaign(scenario, nominal, iso_sessions=0, tool_sessions=0), model_file)
    return identify_folder(folder, truth)


@pytest.fixture(scope="session")
def campaigns_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("campaigns"))


@pytest.fixture(scope="session")
def fixture_result() -> Simulated:
    return identify_folder(FIXTURE, load_model(FIXTURE_TRUTH))


@pytest.fixture(scope="session")
def nominal() -> Model:
    return load_model(NOMINAL_PATH)
