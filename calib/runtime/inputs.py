"""What each rule's job reads, from the campaign it is of: the workflow's input functions.

``workflow/rules/common.smk`` wraps each (``ingest_inputs(wildcards)`` calls
:func:`ingest_inputs` with the job's campaign), so that the rules only name them. Every path
is :mod:`calib.store.paths`'s; a campaign that lacks what a job needs is a Snakemake
``WorkflowError`` naming it, so that the run stops before any job.
"""

from __future__ import annotations

from typing import Any

from snakemake.exceptions import WorkflowError

from calib.campaign import iso_settings as campaign_iso_settings
from calib.campaign.layout import GUIDE_KEY, NESTS_KEY, WORLD_KEYS
from calib.runtime.campaigns import CampaignInfo, short
from calib.store.paths import (
    axes_outliers_path,
    axes_path,
    endeffector_paths,
    estimates_path,
    fit_quality_path,
    ingest_path,
    iso_directions_path,
    iso_path,
    iso_shots_path,
    joints_path,
    model_paths,
    program_path,
    report_paths,
    residuals_path,
    stage_path,
    station_path,
    uncertainty_paths,
    validation_path,
    verdict_path,
    world_outliers_path,
    world_path,
)

__all__ = [
    "CRITICAL_PATH",
    "INGEST_PRIORITY",
    "NESTS_KEY",
    "WORLD_KEYS",
    "all_results",
    "campaign_files",
    "endeffector_inputs",
    "ingest_inputs",
    "ingest_priority",
    "iso_inputs",
    "iso_settings",
    "mechanism_axes",
    "parameter_inputs",
    "plain_files",
    "quality_inputs",
    "report_inputs",
    "uncertainty_inputs",
    "validation_inputs",
    "verdict_inputs",
    "world_inputs",
]

#: the priority of the jobs on the long chain (the world frame, the joints, the end effector, the
#: model, the report): of the jobs ready at once Snakemake starts those of the highest priority,
#: so that the ISO runs and the recording fill the gaps instead of holding up the chain (cold
#: fixture ~1.5 s less)
CRITICAL_PATH = 10
#: an ingest job's priority by its session's kind: the world sessions first (every registration
#: needs world/nests) and the tool sessions (the end effector waits for them), the sweeps and
#: links next, the ISO sessions last
INGEST_PRIORITY = {
    "nests": CRITICAL_PATH + 1,
    "plate": CRITICAL_PATH,
    "origin": CRITICAL_PATH,
    "guide": CRITICAL_PATH,
    "tool": CRITICAL_PATH,
    "sweep": CRITICAL_PATH - 1,
    "link": CRITICAL_PATH - 1,
}


def ingest_priority(kind: str) -> int:
    """The priority of the ingest of a session of ``kind`` (:data:`INGEST_PRIORITY`, else 0)."""
    return INGEST_PRIORITY.get(kind, 0)


def ingest_inputs(c: str, info: CampaignInfo, key: str) -> dict[str, str]:
    """The raw files of one session, the campaign.yaml and the nominal model."""
    if key not in info.sessions:
        raise WorkflowError(f"campaign {info.name} ({info.folder}) has no session {key}")
    ref = info.sessions[key]
    files = {"tracker": short(ref.tracker_path), "campaign": info.campaign_yaml, "model": info.model}
    if ref.robot_path is not None:
        files["robot"] = short(ref.robot_path)
    if ref.key != NESTS_KEY:  # registered to the tracker frame of world/nests
        files["nests"] = ingest_path(c, NESTS_KEY)
    return files


def world_inputs(c: str) -> list[str]:
    return [ingest_path(c, key) for key in WORLD_KEYS]


def mechanism_axes(c: str, info: CampaignInfo, m: str) -> dict[str, Any]:
    """Axes tables and residuals of every sweep and link session of mechanism ``m``."""
    if m not in info.mechanisms:
        raise WorkflowError(f"campaign {info.name}: no nests.{m} in {info.campaign_yaml}")
    keys = info.mechanism_keys(m)
    return {
        "world": world_path(c),
        "axes": [axes_path(c, k) for k in keys],
        "residuals": [residuals_path(c, k) for k in keys],
        "stations": [station_path(c, k) for k in keys],
        "nominal": info.model,
    }


def quality_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """Every sweep's and link session's axes table, and every mechanism's joint estimates."""
    keys = [k for m in info.mechanisms for k in info.mechanism_keys(m)]
    return {"axes": [axes_path(c, k) for k in keys], "estimates": [estimates_path(c, m) for m in info.mechanisms]}


def _require_tool(info: CampaignInfo) -> None:
    if not info.tool_keys:
        raise WorkflowError(f"campaign {info.name}: no tool/ session in {info.folder}")


def endeffector_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """The world frame, every mechanism's joint points and the tool sessions; for the error
    maps, the sweeps with their circle fits and the guide session; for the lack of fit, the link
    sessions with the shots their circle fits left out."""
    _require_tool(info)
    sweeps = [k for k, ref in info.sessions.items() if ref.kind == "sweep"]
    links = [k for k, ref in info.sessions.items() if ref.kind == "link"]
    return {
        "world": world_path(c),
        "joints": [joints_path(c, m) for m in info.mechanisms],
        "estimates": [estimates_path(c, m) for m in info.mechanisms],
        "sessions": [ingest_path(c, k) for k in info.tool_keys],
        "stations": [station_path(c, k) for k in info.tool_keys],
        "nominal": info.model,
        "sweeps": [ingest_path(c, k) for k in sweeps],
        "axes": [axes_path(c, k) for k in sweeps],
        "sweep_outliers": [axes_outliers_path(c, k) for k in sweeps],
        "guide": ingest_path(c, GUIDE_KEY),
        "world_outliers": world_outliers_path(c),
        "links": [ingest_path(c, k) for k in links],
        "link_outliers": [axes_outliers_path(c, k) for k in links],
    }


def uncertainty_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """The calibrated model, the end-effector fit (with its lack of fit: the guide rows), the
    sweeps' circle fits (the tracker's noise), the ISO runs of the nominal program (the robot's
    repeatability), their stations."""
    _require_tool(info)
    sweeps = [k for k, ref in info.sessions.items() if ref.kind == "sweep"]
    iso = info.kind_keys("iso", "nominal")
    ee = endeffector_paths(c)
    return {
        "model": model_paths(c)["model"],
        "parameters": ee["parameters"],
        "residuals": ee["residuals"],
        "lack_of_fit": ee["lack_of_fit"],
        "world": world_path(c),
        "sweeps": [ingest_path(c, k) for k in sweeps],
        "axes": [axes_path(c, k) for k in sweeps],
        "axes_residuals": [residuals_path(c, k) for k in sweeps],
        "iso_sessions": [ingest_path(c, k) for k in iso],
        "stations": [station_path(c, k) for k in (*sweeps, *iso, *info.tool_keys)],
    }


def parameter_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """World frame, groups 2–4 of every mechanism and, with tool sessions, groups 5–6 and the
    error maps."""
    tables = [stage_path(c, stage, m) for m in info.mechanisms for stage in ("offsets", "assembly", "lengths")]
    refined, maps = [], []
    if info.tool_keys:
        refined.append(endeffector_paths(c)["parameters"])
        maps.append(endeffector_paths(c)["maps"])
    return {"world": world_path(c), "parameters": tables, "refined": refined, "maps": maps, "nominal": info.model}


def iso_inputs(c: str, info: CampaignInfo, model: str) -> dict[str, Any]:
    keys = info.kind_keys("iso", model)
    if not keys:
        raise WorkflowError(f"campaign {info.name}: no sessions under {info.folder}/iso/{model}/")
    return {
        "world": world_path(c),
        "sessions": [ingest_path(c, k) for k in keys],
        "stations": [station_path(c, k) for k in keys],
    }


def iso_settings(info: CampaignInfo) -> dict[str, Any]:
    """campaign.yaml ``iso:`` in mm (its lengths are in units.length; gamma is in degrees)."""
    iso = campaign_iso_settings(info.config)
    if iso is None:
        raise WorkflowError(f"campaign {info.name}: {info.campaign_yaml} has no iso: block")
    return iso


def validation_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """The validate/ sessions (their stations), the world frame, the model and its budget."""
    keys = info.kind_keys("validate")
    if not keys or not info.tool_keys:
        raise WorkflowError(f"campaign {info.name}: no validate/ session, or no tool/ session for its budget")
    return {
        "world": world_path(c),
        "sessions": [ingest_path(c, k) for k in keys],
        "stations": [station_path(c, k) for k in keys],
        "model": model_paths(c)["model"],
        "budget": uncertainty_paths(c)["budget"],
        "parameters": endeffector_paths(c)["parameters"],
    }


def verdict_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """The after-calibration ISO table, the current ISO program and the runs it must match, and the
    before-calibration runs none of them may be a copy of."""
    runs = info.kind_keys("iso", "calibrated")
    inputs: dict[str, Any] = {"campaign": info.campaign_yaml}
    if runs:
        inputs |= {"iso": iso_path(c, "calibrated"), "runs": [ingest_path(c, k) for k in runs]}
        inputs["before"] = [ingest_path(c, k) for k in info.kind_keys("iso", "nominal")]
        if "iso" in info.config:
            inputs["program"] = program_path(c)
    return inputs


def report_inputs(c: str, info: CampaignInfo) -> dict[str, Any]:
    """Everything the report and the recording show, by kind (calib.report's ``inputs``)."""
    axes_keys = [k for m in info.mechanisms for k in info.mechanism_keys(m)]
    model = [model_paths(c)["model"]]
    if "iso" in info.config:
        model.append(program_path(c))
    return {
        "campaign": info.campaign_yaml,
        "ingest": [ingest_path(c, k) for k in info.sessions],
        "world": [world_path(c)],
        "axes": [axes_path(c, k) for k in axes_keys],
        "residuals": [residuals_path(c, k) for k in axes_keys],
        "joints": [joints_path(c, m) for m in info.mechanisms],
        "estimates": [estimates_path(c, m) for m in info.mechanisms],
        "fit_quality": [fit_quality_path(c)] if info.mechanisms else [],
        "parameters": [model_paths(c)["parameters"]],
        "iso": [iso_path(c, model) for model in info.iso_models],
        "iso_shots": [iso_shots_path(c, model) for model in info.iso_models],
        "iso_directions": [iso_directions_path(c, model) for model in info.iso_models],
        "model": model,
        "geometric": [model_paths(c)["geometric"]],
        "endeffector": list(endeffector_paths(c).values()) if info.tool_keys else [],
        "uncertainty": list(uncertainty_paths(c).values()) if info.tool_keys else [],
        "verdict": [verdict_path(c)],
        "validation": [validation_path(c)] if info.tool_keys and info.kind_keys("validate") else [],
        "outliers": [world_outliers_path(c)] + [axes_outliers_path(c, k) for k in axes_keys],
        "stations": [station_path(c, k) for k in info.sessions],
    }


def all_results(c: str, info: CampaignInfo) -> list[str]:
    """Every results/ artifact of campaign ``c``."""
    files = [ingest_path(c, k) for k in info.sessions] + [station_path(c, k) for k in info.sessions]
    files += [world_path(c), world_outliers_path(c)]
    if info.mechanisms:
        files.append(fit_quality_path(c))
    for m in info.mechanisms:
        for k in info.mechanism_keys(m):
            files += [axes_path(c, k), residuals_path(c, k), axes_outliers_path(c, k)]
        files += [joints_path(c, m), estimates_path(c, m)]
        files += [stage_path(c, stage, m) for stage in ("offsets", "assembly", "lengths")]
    if info.tool_keys:
        files += list(endeffector_paths(c).values())
        files += list(uncertainty_paths(c).values())
        if info.kind_keys("validate"):
            files.append(validation_path(c))
    files += list(model_paths(c).values())
    if "iso" in info.config:
        files.append(program_path(c))
    files += [p(c, model) for model in info.iso_models for p in (iso_path, iso_shots_path, iso_directions_path)]
    files.append(verdict_path(c))
    return files


def campaign_files(c: str, info: CampaignInfo) -> dict[str, Any]:
    """What a history or the index reads of campaign ``c`` (calib.report.history.CampaignFiles)."""
    return {
        "name": c,
        "serial": info.config.get("robot_serial"),
        "robot": info.config.get("robot", ""),
        "parameters": model_paths(c)["parameters"],
        "iso": {model: iso_path(c, model) for model in info.iso_models},
        "sessions": [ingest_path(c, key) for key in info.sessions],
        "acceptance": info.config.get("acceptance"),
        "report": report_paths(c)["html"],
        "verdict": verdict_path(c),
    }


def plain_files(c: str, info: CampaignInfo, with_parameters: bool = True) -> list[str]:
    """The files of :func:`campaign_files` (the parameter table only ``with_parameters``)."""
    f = campaign_files(c, info)
    return ([f["parameters"]] if with_parameters else []) + list(f["iso"].values()) + f["sessions"] + [f["verdict"]]
