"""Tests of calib.campaign.CampaignConfig: campaign.yaml as a typed object, and its round trip."""

from __future__ import annotations

import copy
import dataclasses
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

from calib import campaign as cp
from calib.campaign import CampaignConfig, load_campaign_config, load_config

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "raw" / "fixture"

# Edits of raw/fixture/campaign.yaml: key -> new value (None: the key removed).
EDITS: dict[str, dict[str, Any]] = {
    "fixture": {},
    # in inches and radians; no iso box; a serial; the tracker partly described
    "inches": {
        "units": {"length": "in", "angle": "rad"},
        "smr_diameter": 1.5,
        "iso": None,
        "robot_serial": "MR-0001",
        "tracker": {"make": "Leica"},
    },
    # everything optional left out: the defaults are filled, the name is the folder's
    "minimal": {"name": None, "units": None, "tracker": None, "tracker_export": None, "iso": None},
    # another export dialect; the ISO box without cycles and gamma (defaults 30 and 180)
    "dialect": {
        "tracker_export": {"delimiter": ";", "decimal": ","},
        "tracker": {},
        "iso": {"centre": [0.0, 0.0, 100.0], "half_size": [50.0, 40.0, 30.0]},
        "acceptance": {"max_APA": 0.08, "max_RP": 0.03},
    },
}


def _copy(tmp_path: Path, edit: str) -> Path:
    """campaign.yaml of raw/fixture, edited, next to a copy of its model file (no sessions:
    load_config reads only these two)."""
    folder = tmp_path / edit
    folder.mkdir()
    shutil.copy(FIXTURE / "nominal.yaml", folder / "nominal.yaml")
    data = yaml.safe_load((FIXTURE / "campaign.yaml").read_text(encoding="utf-8"))
    for key, value in EDITS[edit].items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    (folder / cp.CONFIG_FILE).write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return folder


@pytest.mark.parametrize("edit", list(EDITS))
def test_snakemakes_validator_accepts_what_load_config_returns(tmp_path: Path, edit: str) -> None:
    # The workflow validates campaign.yaml with load_config only (Snakemake's validate() of the
    # same schema cost 60 ms a campaign at every parse); this is the guard that the two agree.
    from snakemake.utils import validate

    folder = FIXTURE if edit == "fixture" else _copy(tmp_path, edit)
    config = load_config(folder)
    checked = copy.deepcopy(config)
    validate(checked, str(cp.SCHEMA_PATH), set_default=True)
    assert checked == config  # nothing missing: load_config filled the same defaults


def _kinds(value: Any) -> Any:
    """The shape of ``value`` with each leaf replaced by its type: tells a tuple from a list."""
    if isinstance(value, dict):
        return {k: _kinds(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return (type(value), [_kinds(v) for v in value])
    return type(value)


@pytest.mark.parametrize("edit", list(EDITS))
def test_as_dict_is_what_load_config_returns(tmp_path: Path, edit: str) -> None:
    folder = FIXTURE if edit == "fixture" else _copy(tmp_path, edit)
    config = load_config(folder)
    settings = load_campaign_config(folder)
    assert settings == CampaignConfig.from_mapping(config)
    assert settings.as_dict() == config
    assert _kinds(settings.as_dict()) == _kinds(config)  # lists stay lists, text stays text
    assert CampaignConfig.from_mapping(settings.as_dict()) == settings


def test_typed_fields_of_the_fixture() -> None:
    settings = load_campaign_config(FIXTURE)
    assert (settings.name, settings.robot, settings.model) == ("fixture", "MedRUE", "nominal.yaml")
    assert settings.robot_serial is None
    assert settings.units == cp.Units(length="mm", angle="deg")
    assert settings.smr_diameter == 38.1
    assert settings.smr_radius_mm == 19.05  # 38.1 mm / 2
    assert (settings.length_to_mm, settings.angle_to_deg) == (1.0, 1.0)
    assert settings.tracker == cp.TrackerInfo(make="FARO", model="ION", serial="SIM-0001")
    assert settings.tracker_export == cp.TrackerExport(delimiter=",", decimal=".")
    assert settings.targets == cp.Targets(
        world=("PW1", "PW2", "PW3"), plate="PLATE*", origin="ORIGIN", base="SMR_BASE", tool="SMR_TOOL"
    )
    assert list(settings.nests) == ["m1", "m2"]
    assert settings.nests["m2"] == {
        "L21": ("N1", "N2", "N3"),
        "L22": ("N4",),
        "L23": ("N5", "N6", "N7"),
        "L24": ("N8", "N9", "N10"),
    }
    assert settings.iso == cp.IsoBox(centre=(15.0, -3.7, 106.6), half_size=(150.0, 60.0, 40.0), cycles=30, gamma=180.0)


def test_typed_fields_of_a_campaign_in_inches(tmp_path: Path) -> None:
    folder = _copy(tmp_path, "inches")
    settings = load_campaign_config(folder)
    assert settings.units == cp.Units(length="in", angle="rad")
    assert settings.length_to_mm == 25.4
    assert settings.angle_to_deg == 180.0 / math.pi
    # a 1.5 in ball: radius 0.75 in = 0.75 × 25.4 mm = 19.05 mm
    assert settings.smr_radius_mm == pytest.approx(19.05, abs=1e-12)
    assert settings.smr_radius_mm == cp.smr_radius_mm(load_config(folder))
    assert settings.robot_serial == "MR-0001"
    assert settings.tracker == cp.TrackerInfo(make="Leica")
    assert settings.iso is None


def test_defaults_are_filled_in_the_typed_fields(tmp_path: Path) -> None:
    minimal = load_campaign_config(_copy(tmp_path, "minimal"))
    assert minimal.name == "minimal"  # the folder's name
    assert minimal.units == cp.Units(length="mm", angle="deg")
    assert minimal.tracker_export == cp.TrackerExport(delimiter=",", decimal=".")
    assert (minimal.tracker, minimal.iso) == (None, None)
    dialect = load_campaign_config(_copy(tmp_path, "dialect"))
    assert dialect.tracker_export == cp.TrackerExport(delimiter=";", decimal=",")
    assert dialect.tracker == cp.TrackerInfo()
    assert dialect.acceptance == cp.Acceptance(max_APA=0.08, max_RP=0.03)
    assert minimal.acceptance == cp.Acceptance()  # acceptance: {} by default
    assert dialect.iso == cp.IsoBox(centre=(0.0, 0.0, 100.0), half_size=(50.0, 40.0, 30.0), cycles=30, gamma=180.0)


def _schema_object(schema: dict, *keys: str) -> dict:
    for key in keys:
        schema = schema["properties"][key]
    return schema


@pytest.mark.parametrize(
    ("cls", "keys"),
    [
        (CampaignConfig, ()),
        (cp.Units, ("units",)),
        (cp.TrackerInfo, ("tracker",)),
        (cp.TrackerExport, ("tracker_export",)),
        (cp.Targets, ("targets",)),
        (cp.IsoBox, ("iso",)),
        (cp.Acceptance, ("acceptance",)),
    ],
)
def test_a_field_for_every_key_of_the_schema(cls: type, keys: tuple[str, ...]) -> None:
    schema = yaml.safe_load(cp.SCHEMA_PATH.read_text(encoding="utf-8"))
    assert [f.name for f in dataclasses.fields(cls)] != []
    assert {f.name for f in dataclasses.fields(cls)} == set(_schema_object(schema, *keys)["properties"])


def test_the_typed_config_is_frozen() -> None:
    settings = load_campaign_config(FIXTURE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.smr_diameter = 1.0  # type: ignore[misc]


def test_campaign_settings_and_read_session_with_either_form() -> None:
    campaign = cp.read_campaign(FIXTURE)
    assert campaign.settings == CampaignConfig.from_mapping(campaign.config)
    assert campaign.settings.as_dict() == campaign.config
    assert campaign.smr_radius == campaign.settings.smr_radius_mm
    ref = campaign.refs["joints/m2_q4"]
    from_dict = cp.read_session(ref, campaign.config)
    from_settings = cp.read_session(ref, campaign.settings)
    assert from_dict.equals(from_settings) and from_dict.equals(campaign.sessions[ref.key])
