"""Tests of calib.settings: the workflow settings' defaults have one owner, the settings schema."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import yaml
from snakemake.utils import validate

from calib import identify
from calib.identify import FitLimits
from calib.identify.joints import MAX_CHI2
from calib.settings import CONFIG_SCHEMA_PATH, DEFAULTS, read_defaults

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ("min_arc_deg", "max_fit_rms", "max_chi2")


def _schema() -> dict:
    return yaml.safe_load(CONFIG_SCHEMA_PATH.read_text(encoding="utf-8"))


def test_the_defaults_are_the_schemas() -> None:
    assert CONFIG_SCHEMA_PATH == ROOT / "workflow" / "schemas" / "config.schema.yaml"
    properties = _schema()["properties"]
    assert {name: getattr(DEFAULTS, name) for name in SETTINGS} == {
        name: properties[name]["default"] for name in SETTINGS
    }
    assert (DEFAULTS.min_arc_deg, DEFAULTS.max_fit_rms, DEFAULTS.max_chi2) == (20.0, 0.25, 40.0)


def test_the_library_defaults_come_from_there() -> None:
    assert FitLimits() == FitLimits(DEFAULTS.min_arc_deg, DEFAULTS.max_fit_rms)
    assert MAX_CHI2 == DEFAULTS.max_chi2
    parameters = inspect.signature(identify.identify).parameters
    assert parameters["limits"].default == FitLimits()
    assert parameters["max_chi2"].default == DEFAULTS.max_chi2


def test_config_yaml_leaves_them_to_the_schema() -> None:
    config = yaml.safe_load((ROOT / "config" / "config.yaml").read_text(encoding="utf-8"))
    assert not set(SETTINGS) & set(config)
    validate(config, str(CONFIG_SCHEMA_PATH))  # as the Snakefile does (set_default=True)
    assert {name: config[name] for name in SETTINGS} == {name: getattr(DEFAULTS, name) for name in SETTINGS}


@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("default", [None, "20", True])
def test_a_schema_without_a_numeric_default_is_refused(tmp_path: Path, setting: str, default: object) -> None:
    schema = _schema()
    if default is None:
        del schema["properties"][setting]["default"]
    else:
        schema["properties"][setting]["default"] = default
    path = tmp_path / "config.schema.yaml"
    path.write_text(yaml.safe_dump(schema), encoding="utf-8")
    with pytest.raises(ValueError, match=rf"properties\.{setting} needs a numeric default:, got {default!r}$"):
        read_defaults(path)
