"""Simulated campaigns, read back from their folders, with their truth and what was identified.

Simulating and identifying one campaign takes several seconds; each is made once per pytest
session (:mod:`tests.support.shared`) and shared by the tests and workers that need it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from calib.campaign import Campaign, read_campaign
from calib.identify import Identification, identify
from calib.identify.tool_names import COMBINATIONS
from calib.kinematics import UnreachableError, inverse
from calib.model import Model, load_model
from calib.simulate import make_scenario, random_truth, simulate_campaign
from calib.simulate.nonideal import outside_for_level
from calib.simulate.scenario import Scenario
from calib.simulate.writer import write_campaign
from tests.support.paths import NOMINAL_PATH
from tests.support.shared import value_once, values_once

#: identification tolerances of groups 1–4 (issue #2): 0.04 mm (distal lengths 0.10 mm) or 0.01°
DISTAL = {"l_12", "l_14", "l_22", "l_24"}


def tolerance(parameter: str, unit: str) -> float:
    """How far an identified group 1–4 parameter may be from the truth (mm or deg)."""
    if unit == "deg":
        return 0.01
    return 0.10 if parameter in DISTAL else 0.04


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
    """Read a campaign folder and identify it in memory, with ``truth`` beside it."""
    campaign = read_campaign(folder)
    ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    return Simulated(truth, campaign, ident)


def scenario_of(seed: int, level: str = "none") -> Scenario:
    """The simulated robot and campaign of ``seed``: its true model (:func:`random_truth`) and,
    for ``level`` ``"realistic"`` or ``"double"``, errors outside the model
    (calib.simulate.nonideal.LEVELS) drawn from the seed's own stream."""
    truth = random_truth(load_model(NOMINAL_PATH), np.random.default_rng(seed))
    outside = outside_for_level(level, seed)
    return make_scenario(truth, seed) if outside is None else make_scenario(truth, seed, outside=outside)


def _folder_name(seed: int, level: str) -> str:
    return f"seed{seed}" if level == "none" else f"seed{seed}-{level}"


def _make_seed(seed: int, root: str, level: str = "none") -> Simulated:
    nominal = load_model(NOMINAL_PATH)
    scenario = scenario_of(seed, level)
    truth = scenario.truth
    folder = Path(root) / _folder_name(seed, level)
    write_campaign(folder, scenario, simulate_campaign(scenario, nominal, iso_sessions=1), NOMINAL_PATH)
    return identify_folder(folder, truth)


@functools.cache
def simulated_seed(seed: int, root: str, level: str = "none") -> Simulated:
    """A campaign with a random true robot (deviations as large as the paper's) for ``seed``,
    written below ``root`` (a session's shared folder: :func:`tests.support.shared.shared_root`);
    ``level``: its errors outside the model (:func:`scenario_of`)."""
    return value_once(Path(root), _folder_name(seed, level), lambda: _make_seed(seed, root, level))


def simulated_seeds(seeds: tuple[int, ...], root: str, level: str = "none") -> list[Simulated]:
    """:func:`simulated_seed` of every seed, the workers sharing the work (each makes some)."""
    names = {s: _folder_name(s, level) for s in seeds}
    made = values_once(Path(root), {names[s]: functools.partial(_make_seed, s, root, level) for s in seeds})
    return [made[names[s]] for s in seeds]


def _make_old_format(seed: int, root: str) -> Simulated:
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


@functools.cache
def old_format_seed(seed: int, root: str) -> Simulated:
    """A campaign as they were before end-effector sessions: no tool/, no reference shots,
    a nominal model file without tool.q1_backlash."""
    return value_once(Path(root), f"old{seed}", lambda: _make_old_format(seed, root))


def budget_of(sim: Simulated, scale: float = 3e-6):
    """The uncertainty budget of a campaign identified in memory, as the workflow's
    ``uncertainty`` stage makes it from the artifacts (calib.uncertainty.estimate): ``(Budget,
    SightNoise)``. ``scale``: the tracker's length-proportional u (mm per mm; the default MPE's)."""
    from calib.plan.predict import campaign_budget

    return campaign_budget(sim.ident, sim.campaign.sessions, scale, with_noise=True)


def random_targets(sim: Simulated, seed: int, n: int = 300, box_scale: float = 2.0) -> np.ndarray:
    """``(n, 3)`` targets (mm, Φ_W) uniform over ``box_scale`` × the ISO box that the calibrated
    model reaches at the campaign's wrist roll, drawn from the seed's own stream."""
    iso = sim.campaign.config["iso"]
    centre, half = np.array(iso["centre"], float), np.array(iso["half_size"], float)
    gamma = float(iso.get("gamma", 180.0))
    rng = np.random.default_rng([seed, 9283])
    kept: list[np.ndarray] = []
    while len(kept) < n:
        p = centre + rng.uniform(-1.0, 1.0, 3) * half * box_scale
        try:
            inverse(sim.ident.calibrated, p, gamma)
        except UnreachableError:
            continue
        kept.append(p)
    return np.array(kept)
