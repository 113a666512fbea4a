"""Campaign folders to plan: campaign.yaml and a nominal model, nothing measured yet."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from calib.model import Model, load_model, save_model
from calib.plan.make import Plan, make_plan
from calib.simulate import make_scenario
from calib.simulate.scenario import DEFAULT_ISO
from calib.simulate.writer import campaign_yaml
from tests.support.paths import NOMINAL_PATH
from tests.support.shared import value_once

#: nominal-model variants a plan must work for: name -> changes to the spec's nominal (mm, deg)
NOMINAL_VARIANTS: dict[str, dict[str, float]] = {
    "spec": {},
    "longer distal links": {"l_12": 540.0, "l_14": 540.0, "l_22": 540.0, "l_24": 540.0},
    "shorter proximal links": {"l_11": 380.0, "l_13": 380.0, "l_21": 380.0, "l_23": 380.0},
    "tilted and offset base": {"theta_1": 148.0, "theta_2": 152.0, "z_O1": 300.0, "z_O2": 300.0, "d_f2": 200.0},
}
#: ISO boxes a plan must work for
ISO_BOXES: dict[str, dict[str, Any]] = {
    "spec": dict(DEFAULT_ISO),
    "smaller, shifted": {"centre": [60.0, 10.0, 100.0], "half_size": [100.0, 40.0, 30.0], "cycles": 30, "gamma": 180.0},
    "rolled wrist": {**DEFAULT_ISO, "gamma": 190.0},
}


def nominal_variant(name: str) -> Model:
    """The spec's nominal model with :data:`NOMINAL_VARIANTS`'s changes."""
    return load_model(NOMINAL_PATH).replace(**NOMINAL_VARIANTS[name])


def plan_folder(folder: Path, nominal: Model | None = None, iso: Mapping[str, Any] | None = None) -> Path:
    """A campaign folder with only campaign.yaml and ``nominal`` (default: the spec's)."""
    folder.mkdir(parents=True, exist_ok=True)
    model = nominal or load_model(NOMINAL_PATH)
    scenario = make_scenario(model, 0, iso=dict(iso or DEFAULT_ISO))
    (folder / "campaign.yaml").write_text(campaign_yaml(scenario, folder.name))
    save_model(model, folder / "nominal.yaml")
    return folder


def spec_plan(root: Path) -> Plan:
    """The plan (80 tool poses, no advice) of a campaign of the spec's nominal model and ISO box,
    made once per session below ``root`` (a session's shared folder) and shared by the workers."""
    folder = root / "plan-spec-campaign"
    return value_once(root, "plan-spec", lambda: make_plan(plan_folder(folder), poses=80, advise=False))
