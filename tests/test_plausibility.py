"""Wrong declarations stop the run with the likely cause, before any model is written."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.campaign import read_campaign
from calib.identify import PlausibilityError, identify
from calib.identify.plausibility import DEFAULT_BOUNDS, Bounds, check_guide_travel, check_parameters
from tests.support.campaigns import simulated_seed
from tests.support.corpus import map_rows, scaled
from tests.support.paths import SEEDS


def _yaml(old: str, new: str) -> Callable[[Path], None]:
    def edit(folder: Path) -> None:
        path = folder / "campaign.yaml"
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new))

    return edit


def _tracker_in_metres(folder: Path) -> None:
    """Every tracker export written in metres while campaign.yaml still says mm."""
    for path in folder.rglob("*.tracker.csv"):
        map_rows(path, scaled(("x", "y", "z", "sigma"), 1e-3, decimals=8))


def _q1_negated(folder: Path) -> None:
    """The guide's controller log with q1 of the other sign (a controller whose q1 counts the other way)."""
    map_rows(folder / "world" / "guide.robot.csv", scaled("q1", -1.0, decimals=6))


def _y_negated(folder: Path) -> None:
    """Every tracker export with y negated: a tracker software writing a left-handed frame."""
    for path in folder.rglob("*.tracker.csv"):
        map_rows(path, scaled("y", -1.0))


CASES = {
    "two world nests swapped": (
        _yaml("world: [PW1, PW2, PW3]", "world: [PW2, PW1, PW3]"),
        r"gamma_W = 179\.\d+ deg, nominal 0\.0000: \+179\.\d+ deg off \(bound ±10\)(.|\n)*"
        r"Likely cause: the world frame "
        r"is turned by 180° against the nominal one: are the world nests listed in targets\.world of campaign\.yaml "
        r"in the order PW1, PW2, "
        r"PW3",
    ),
    "world nests rotated": (
        _yaml("world: [PW1, PW2, PW3]", "world: [PW3, PW1, PW2]"),
        r"Likely cause: the world frame is turned by \d+° against the nominal one",
    ),
    "q1 of the other sign": (
        _q1_negated,
        r"alpha_W = -?179\.\d+ deg, nominal 0\.0000(.|\n)*Two swapped nests also mirror the frame; or is q1 logged "
        r"with the opposite sign \(x_0 is the direction in which the carriage moves as q1 grows, "
        r"world/guide\.robot\.csv\)\?",
    ),
    "a mirrored tracker frame": (
        _y_negated,
        r"Two swapped nests also mirror the frame; or is the tracker's export mirrored \(one of x, y, z negated, a "
        r"left-handed frame\)\?",
    ),
    "tracker in metres": (
        _tracker_in_metres,
        r"^world/guide\.tracker\.csv: the SMR on the carriage moved 0\.6 while q1 moved 600 \(in units\.length = mm, "
        r"both converted to mm\): a ratio of 0\.001, not 1 \(a factor of 0\.001: metres read as millimetres\?\)",
    ),
    "units declared inches": (
        _yaml("units: {length: mm", "units: {length: in"),
        r"x_W = -\d+\.\d+ mm, nominal -110\.0000(.|\n)*\(a factor of 25\.4: millimetres read as inches\?\): check "
        r"units\.length",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_wrong_declaration_is_named(case: str, campaigns_dir: str, tmp_path: Path) -> None:
    edit, pattern = CASES[case]
    sim = simulated_seed(SEEDS[0], campaigns_dir)
    folder = tmp_path / "campaign"
    shutil.copytree(sim.campaign.root, folder)
    edit(folder)
    c = read_campaign(folder)
    with pytest.raises(PlausibilityError, match=pattern):
        identify(c.sessions, c.config, c.nominal, c.smr_radius)


@pytest.mark.slow
def test_clean_campaigns_are_plausible(campaigns_dir: str) -> None:
    for seed in SEEDS[:5]:
        sim = simulated_seed(seed, campaigns_dir)
        check_parameters(sim.ident.parameters, sim.campaign.nominal)


def test_bounds_can_be_configured(campaigns_dir: str) -> None:
    sim = simulated_seed(SEEDS[0], campaigns_dir)
    with pytest.raises(PlausibilityError, match=r"l_\d\d = .* \(bound ±0\.001\)"):
        check_parameters(sim.ident.parameters, sim.campaign.nominal, Bounds.from_config({"lengths_mm": 0.001}))
    with pytest.raises(ValueError, match=r"plausible: unknown bound\(s\) \['length_mm'\]"):
        Bounds.from_config({"length_mm": 1.0})
    assert Bounds().values == DEFAULT_BOUNDS


def test_guide_in_the_same_unit_passes() -> None:
    q1 = np.linspace(-300, 300, 25)
    table = pd.DataFrame({"q1": q1, "x": q1 * 0.999, "y": 0.02 * q1, "z": 5.0, "reference": False})
    check_guide_travel(table, "mm")
    with pytest.raises(
        PlausibilityError,
        match=r"a ratio of 0\.03937, not 1 \(a factor of 0\.0393701: inches read "
        r"as millimetres\?\)",
    ):
        check_guide_travel(table.assign(x=q1 / 25.4, y=0.0), "mm")
