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
    sweeps: Sequence[PathLike] = (),
    axes: Sequence[PathLike] = (),
    sweep_outliers: Sequence[PathLike] = (),
    guide: PathLike | None = None,
    world_outliers: PathLike | None = None,
    maps: bool = False,
    links: Sequence[PathLike] = (),
    link_outliers: Sequence[PathLike] = (),
    nests: Mapping[str, Mapping[str, Sequence[str]]] | None = None,
) -> dict[str, Path]:
    """Groups 5 and 6 from the ``tool/`` sessions, groups 1–4 refined with them.

    ``out`` maps :data:`calib.store.paths.ENDEFFECTOR_KINDS` to their paths
    (``results/<c>/endeffector/<kind>.parquet``). With ``maps``, the error maps too
    (:mod:`calib.identify.error_maps`): the joints' from the ``sweeps`` (ingested; less the shots
    their circle fits left out, ``sweep_outliers``) and their circle fits (``axes``), the
    carriage's in the refinement with the ``guide`` session's shots (ingested; less the world
    stage's ``world_outliers``); else ``maps`` is an empty table.
    The ``links`` sessions (ingested; less the shots their circle fits left out, ``link_outliers``)
    join the sweeps' joint maps (with ``maps``), and with campaign.yaml's ``nests`` add what the
    fitted model leaves at the nests to the lack of fit.
    """
    import pandas as pd

    from calib.identify.axes import SessionAxes
    from calib.identify.endeffector import FREE
    from calib.identify.error_maps import maps_table
    from calib.identify.steps import endeffector_step

    world_frame = _read_world(world)
    sweep_tables, estimates_by_session = None, None
    guide_table, outlier_table = None, None
    if maps:
        circles = [SessionAxes.from_tables(artifact.read_table(p, "axes"), pd.DataFrame()) for p in axes]
        sweep_tables = _without_outliers(_read_keyed(sweeps), sweep_outliers)
        estimates_by_session = {a.session: a.estimates for a in circles}
        if guide is not None and world_outliers is not None:
            guide_table, outlier_table = artifact.read_table(guide), artifact.read_table(world_outliers, "outliers")
    link_tables = _without_outliers(_read_keyed(links), link_outliers)
    jps = {}
    for table_path, est_path in zip(joints, estimates):
        jp = _read_joints(table_path, est_path)
        jps[jp.mechanism] = jp
    step = endeffector_step(
        world_frame,
        jps,
        _load_model(nominal),
        _read_keyed(sessions),
        tool_target,
        _read_stations(stations),
        sweeps=sweep_tables,
        sweep_estimates=estimates_by_session,
        guide=guide_table,
        world_outliers=outlier_table,
        links=link_tables,
        nests=nests,
    )
    fit, nominal_model, joint_fits = step.fit, step.nominal, list(step.joint_fits)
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
    inputs = [world, *joints, *estimates, *sessions, *stations, nominal, *links, *link_outliers]
    if maps:
        inputs += [*sweeps, *axes, *sweep_outliers, *(p for p in (guide, world_outliers) if p is not None)]
    params = {
        "maps": maps,
        "sessions": list(fit.sessions),
        "nests": {m: {link: list(names) for link, names in layout.items()} for m, layout in (nests or {}).items()},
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
        ("maps", maps_table(fit.maps, fit.map_cov, joint_fits)),
        ("lack_of_fit", step.lack_of_fit),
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


def _without_outliers(tables: dict[str, Any], outliers: Sequence[PathLike]) -> dict[str, Any]:
    """Each session's table without the shots its circle fits left out (``outliers``: the axes
    stage's tables, each of one session)."""
    from calib.identify.link_lack import without_left_out

    left_out = {}
    for path in outliers:
        table = artifact.read_table(path, "outliers")
        for key, rows in table.groupby("session"):
            left_out[str(key)] = rows
    return {k: without_left_out(df, left_out.get(k)) for k, df in tables.items()}


@stage("model")
def model(
    world: PathLike,
    parameters: Sequence[PathLike],
    out_model: PathLike,
    out_parameters: PathLike,
    out_geometric: PathLike | None = None,
    *,
    nominal: PathLike,
    plausible: Mapping[str, float] | None = None,
    refined: Sequence[PathLike] = (),
    maps: Sequence[PathLike] = (),
    iso: Mapping[str, Any] | None = None,
) -> tuple[Path, Path]:
    """The parameter table (every parameter, docs/CAMPAIGN.md) and the calibrated model file.

    ``parameters`` are the group 2–4 tables; ``refined``, when the campaign has tool sessions,
    the end-effector stage's parameter table (at most one; without it groups 5 and 6 stay
    nominal); ``maps``: the end-effector stage's error maps (at most one table), carried into
    the model file.

    ``out_geometric``: the best 37 parameters for a controller that takes no error maps
    (:mod:`calib.identify.geometric`), refitted over the ISO box (``iso``: campaign.yaml's
    ``iso:`` in mm); without maps, or without an ``iso:`` block, the calibrated 37 as they are.
    """
    from calib.identify.error_maps import maps_from_table
    from calib.identify.plausibility import Bounds
    from calib.identify.steps import model_step
    from calib.model import dump_model

    fitted = [artifact.read_table(p, "endeffector_parameters") for p in refined]
    found = [maps_from_table(artifact.read_table(p, "endeffector_maps")) for p in maps]
    # nothing is written for a model that cannot be this robot's
    table, calibrated = model_step(
        _read_world(world),
        _load_model(nominal),
        [artifact.read_table(p, "parameters") for p in parameters],
        fitted[0] if fitted else None,
        found[-1] if found else None,
        Bounds.from_config(plausible),
    )
    inputs = [world, *parameters, *refined, *maps, nominal]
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
    if out_geometric is not None:
        _write_geometric(calibrated, table, iso, record, out_geometric)
    identified = table[table["std"].notna()]
    log.info("%d of %d parameters identified", len(identified), len(table))
    artifact.write_table(table, out_parameters, kind="parameters", stage="model", inputs=inputs, params={})
    return Path(out_model), Path(out_parameters)


def _write_geometric(
    calibrated: Any, table: Any, iso: Mapping[str, Any] | None, record: Mapping[str, Any], out: PathLike
) -> None:
    from calib.campaign.units import UM_PER_MM
    from calib.error_maps import ErrorMaps
    from calib.identify.geometric import BOX_SCALE, best_geometric
    from calib.model import dump_model

    if iso is None:
        best, why = calibrated.with_maps(ErrorMaps()), "the campaign has no iso: block: the calibrated 37 as they are"
    else:
        best, stats = best_geometric(calibrated, table, iso)
        best = best.with_maps(ErrorMaps())
        why = (
            "the calibrated model has no error maps: the same 37 parameters"
            if stats["poses"] == 0
            else f"refitted to the calibrated model with its error maps over {BOX_SCALE:g}× the ISO box "
            f"({stats['poses']} poses): RMS {UM_PER_MM * stats['rms_dropped']:.1f} µm with the maps dropped, "
            f"{UM_PER_MM * stats['rms_best']:.1f} µm refitted"
        )
    log.info("best 37 parameters without the maps: %s", why)
    header = "\n".join(
        [
            "The best 37 parameters for a controller that takes no error maps (stage model;",
            "docs/MODEL.md, 8.7): " + why + ".",
            f"code version: {record['code_version']}, created {record['created']}",
            "from:",
            *(f"  {name}  sha256 {digest}" for name, digest in record["inputs"].items()),
        ]
    )
    artifact.write_text(dump_model(best, header), out)


@stage("iso_program")
def iso_program(model: PathLike, out: PathLike, *, iso: Mapping[str, Any]) -> Path:
    """The ISO 9283 path as a controller log computed with the calibrated model.

    ``iso`` is campaign.yaml's ``iso:`` block in mm (centre, half_size, cycles, gamma).
    """
    from calib.iso.program import iso_program as program

    table = program(_load_model(model), dict(iso))
    log.info("%d poses, %d cycles", len(table), int(table["cycle"].max()))
    return artifact.write_text(table.to_csv(index=False, lineterminator="\n"), out)
