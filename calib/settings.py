"""Defaults of the workflow's settings, read from their one owner: the settings schema.

``workflow/schemas/config.schema.yaml`` gives every setting of ``config/config.yaml`` its
``default:``; the Snakefile's ``validate(config, ...)`` (snakemake, ``set_default=True``)
fills a key left out of config.yaml from it. The library's own defaults (``FitLimits()``,
:data:`calib.identify.joints.MAX_CHI2`, :func:`calib.identify.identify`) are the same
numbers, read here once from the same file, so that the two can never disagree.

Attributes
----------
CONFIG_SCHEMA_PATH : Path
    The settings schema (found through :func:`calib.workflow_files.workflow_dir`, as the campaign
    schema is).
DEFAULTS : WorkflowDefaults
    The defaults, e.g. ``DEFAULTS.min_arc_deg``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from calib.model import parse_yaml
from calib.workflow_files import workflow_dir

__all__ = ["CONFIG_SCHEMA_PATH", "DEFAULTS", "WorkflowDefaults", "read_defaults"]

CONFIG_SCHEMA_PATH = workflow_dir() / "workflow" / "schemas" / "config.schema.yaml"


@dataclass(frozen=True)
class WorkflowDefaults:
    """The library's workflow settings' defaults (config.schema.yaml's ``default:``).

    Attributes
    ----------
    min_arc_deg : float
        Shortest arc a nest must trace for its circle fit to be accepted, degrees.
    max_fit_rms : float
        Largest RMS of a circle fit, mm.
    max_chi2 : float
        Largest chi-square (2 dof) of one joint-point estimate against the combined point.
    error_maps : bool
        Whether the error maps outside the 37 parameters are identified and used.
    plausible : Mapping[str, float]
        How far an identified value may be from nominal, per ``<group>_<unit>`` (mm, deg).
    """

    min_arc_deg: float
    max_fit_rms: float
    max_chi2: float
    error_maps: bool
    plausible: Mapping[str, float]


def read_defaults(path: Path) -> WorkflowDefaults:
    """The :class:`WorkflowDefaults` of the settings schema at ``path``.

    Raises
    ------
    FileNotFoundError
        If there is no schema at ``path`` (calib installed without its workflow files).
    ValueError
        If the schema gives one of the settings no numeric ``default:``.
    """
    schema: Any = parse_yaml(path.read_text(encoding="utf-8"), "the workflow settings schema")
    properties = schema.get("properties", {}) if isinstance(schema, dict) else {}
    values: dict[str, Any] = {}
    for f in fields(WorkflowDefaults):
        name = f.name
        if name == "plausible":
            values[name] = _bounds(path, properties.get(name))
            continue
        default = properties.get(name, {}).get("default") if isinstance(properties.get(name), dict) else None
        if f.type == "bool":
            if not isinstance(default, bool):
                raise ValueError(f"{path}: properties.{name} needs a true/false default:, got {default!r}")
            values[name] = default
            continue
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise ValueError(f"{path}: properties.{name} needs a numeric default:, got {default!r}")
        values[name] = float(default)
    return WorkflowDefaults(**values)


def _bounds(path: Path, spec: Any) -> dict[str, float]:
    """``plausible``'s bound per key: each property's numeric ``default:``."""
    keys = spec.get("properties", {}) if isinstance(spec, dict) else {}
    out = {}
    for key, prop in keys.items():
        default = prop.get("default") if isinstance(prop, dict) else None
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise ValueError(f"{path}: properties.plausible.properties.{key} needs a numeric default:, got {default!r}")
        out[str(key)] = float(default)
    if not out:
        raise ValueError(f"{path}: properties.plausible gives no bounds")
    return out


DEFAULTS = read_defaults(CONFIG_SCHEMA_PATH)
