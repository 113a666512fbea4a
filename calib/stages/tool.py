"""The end-effector identification, the calibrated model and the ISO program."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from calib import artifact
from calib.runtime.stage_log import stage
from calib.stages.common import (
    PathLike,
    _load_model,
    _read_joints,
    _read_keyed,
    _read_stations,
    _read_world,
    log,
)


@stage("endeffector")
def endeffector(
    world: PathLike,
    joints: Sequence[PathLike],
    estimates: Sequence[PathLike],
    sessions: Sequence[PathLike],
    out: Mapping[str, PathLike],
    *,
    nominal: PathLike,
    tool_target: str,
    stations: Sequence[PathLike] = (),
) -> dict[str, Path]:
    """Groups 5 and 6 from the ``tool/`` sessions, groups 1–4 held at their direct values.

    ``out`` maps ``parameters``, ``residuals``, ``identifiability`` and ``combinations`` to
    their paths (``results/<c>/endeffector/<kind>.parquet``).
    """
    from calib.identify.endeffector import FREE, direct_inputs, identify_end_effector
    from calib.identify.tool_shots import tool_shots

    nominal_model = _load_model(nominal)
    jps = {}
    for table_path, est_path in zip(joints, estimates):
        jp = _read_joints(table_path, est_path)
        jps[jp.mechanism] = jp
    tables = _read_keyed(sessions)
    shots = tool_shots(tables, tool_target, nominal_model.home["q1"])
    fit = identify_end_effector(direct_inputs(_read_world(world), jps, nominal_model, _read_stations(stations)), shots)
    params_table = fit.parameter_rows(nominal_model)
    outliers = fit.residuals[fit.residuals["outlier"]]
    for r in outliers.itertuples(index=False):
        log.warning(
            "outlier left out: %s.tracker.csv line %d (pose %d), residual %.3f mm", r.session, r.line, r.pose, r.r
        )
    for r in fit.combinations().itertuples(index=False):
        log.info("%s = %.6g ± %.2g %s", r.combination, r.value, r.std, r.unit)
    log.info(
        "tool fit: %d shots, rms %.4f mm, %d outlier(s), condition %.3g",
        len(fit.residuals),
        fit.rms,
        len(outliers),
        fit.reduced.condition,
    )
    inputs = [world, *joints, *estimates, *sessions, *stations, nominal]
    params = {
        "sessions": list(fit.sessions),
        "tool_target": tool_target,
        "free": list(FREE),
        "refined": sorted(fit.refined),
        "rms": fit.rms,
        "sigma": fit.sigma,
        "robust_scale": fit.scale,
        "condition": fit.reduced.condition,
    }
    written = {}
    for name, table in (
        ("parameters", params_table),
        ("residuals", fit.residuals),
        ("identifiability", fit.identifiability_table()),
        ("combinations", fit.combinations()),
    ):
        written[name] = artifact.write_table(
            table.reset_index(drop=True),
            out[name],
            kind=f"endeffector_{name}",
            stage="endeffector",
            inputs=inputs,
            params=params,
        )
    return written


@stage("model")
def model(
    world: PathLike,
    parameters: Sequence[PathLike],
    out_model: PathLike,
    out_parameters: PathLike,
    *,
    nominal: PathLike,
    plausible: Mapping[str, float] | None = None,
) -> tuple[Path, Path]:
    """The parameter table (every parameter, docs/CAMPAIGN.md) and the calibrated model file.

    ``parameters`` are the group 2–4 tables and, when the campaign has tool sessions, the
    end-effector stage's parameter table; without it groups 5 and 6 stay nominal.
    """
    from calib.identify import calibrated_model, parameter_table, world_parameters
    from calib.identify.parameters import WHY_NO_TOOL
    from calib.identify.plausibility import Bounds, check_parameters
    from calib.model import dump_model

    nominal_model = _load_model(nominal)
    tables = [world_parameters(_read_world(world), nominal_model)]
    direct = [p for p in parameters if Path(p).parent.name != "endeffector"]
    tables += [artifact.read_table(p, "parameters") for p in direct]
    refined = [
        artifact.read_table(p, "endeffector_parameters") for p in parameters if Path(p).parent.name == "endeffector"
    ]
    table = parameter_table(nominal_model, tables, {} if refined else WHY_NO_TOOL, refined[0] if refined else None)
    # nothing is written for a model that cannot be this robot's
    check_parameters(table, nominal_model, Bounds.from_config(plausible))
    calibrated = calibrated_model(nominal_model, table)
    inputs = [world, *parameters, nominal]
    record = artifact.provenance(stage="model", inputs=inputs, params={}, units={})
    header = "\n".join(
        [
            "Calibrated MedRUE model, written by the calibration workflow (stage model).",
            f"code version: {record['code_version']}, created {record['created']}",
            "from:",
            *(f"  {name}  sha256 {digest}" for name, digest in record["inputs"].items()),
        ]
    )
    artifact.write_text(dump_model(calibrated, header), out_model)
    identified = table[table["std"].notna()]
    log.info("%d of %d parameters identified", len(identified), len(table))
    artifact.write_table(table, out_parameters, kind="parameters", stage="model", inputs=inputs, params={})
    return Path(out_model), Path(out_parameters)


@stage("iso_program")
def iso_program(model: PathLike, out: PathLike, *, iso: Mapping[str, Any]) -> Path:
    """The ISO 9283 path as a controller log computed with the calibrated model.

    ``iso`` is campaign.yaml's ``iso:`` block in mm (centre, half_size, cycles, gamma).
    """
    from calib.iso.program import iso_program as program

    table = program(_load_model(model), dict(iso))
    log.info("%d poses, %d cycles", len(table), int(table["cycle"].max()))
    return artifact.write_text(table.to_csv(index=False, lineterminator="\n"), out)
