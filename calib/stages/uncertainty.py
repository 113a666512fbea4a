"""The uncertainty budget of the calibrated robot, and its map over the ISO box."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from calib import artifact
from calib.runtime.stage_log import stage
from calib.stages.common import PathLike, _load_model, _read_keyed, _read_stations, _read_world, log


@stage("uncertainty")
def uncertainty(
    model: PathLike,
    parameters: PathLike,
    residuals: PathLike,
    world: PathLike,
    sweeps: Sequence[PathLike],
    axes: Sequence[PathLike],
    axes_residuals: Sequence[PathLike],
    iso_sessions: Sequence[PathLike],
    stations: Sequence[PathLike],
    out_budget: PathLike,
    out_map: PathLike,
    *,
    iso: Mapping[str, Any] | None,
    mpe: Mapping[str, float] | None,
    lack_of_fit: PathLike | None = None,
) -> tuple[Path, Path]:
    """``uncertainty/budget.parquet`` and ``uncertainty/map.parquet`` (calib.uncertainty.budget).

    ``sweeps``, ``axes``, ``axes_residuals``: the sweep sessions' ingested shots and circle fits,
    in the same order; ``iso_sessions``: the ISO runs of the nominal program (the robot's
    repeatability); ``stations``: the registrations of all of them and of the tool sessions;
    ``lack_of_fit``: the end-effector stage's, whose guide rows give the term of the carriage
    beyond the tool poses' travel (:mod:`calib.uncertainty.beyond`; none without).
    """
    from calib.identify.lack_of_fit import guide_rows_of
    from calib.identify.tool_names import COV_NAMES
    from calib.limits import tracker_mpe
    from calib.uncertainty import parameter_covariance
    from calib.uncertainty.estimate import IsoRun, Sweep, estimate_budget, tracker_position
    from calib.uncertainty.map import uncertainty_map

    calibrated = _load_model(model)
    names, cov = parameter_covariance(artifact.read_table(parameters, "endeffector_parameters"), COV_NAMES)
    resid = artifact.read_table(residuals, "endeffector_residuals")
    sigma = float(artifact.read_provenance(residuals)["params"]["sigma"])
    kept = resid[~resid["outlier"].astype(bool)]
    dof = float(np.sum(kept[["rx", "ry", "rz"]].to_numpy() ** 2) / sigma**2)
    frame = _read_world(world)
    trackers = {
        str(t["session"].iloc[0]): tracker_position(t["T_L0_Ls"].iloc[0])
        for t in (artifact.read_table(p, "station") for p in stations)
    }
    shots = _read_keyed(sweeps)
    from calib.campaign import pose_rows

    sweep_list = [
        Sweep(
            pose_rows(shots[key]),
            artifact.read_table(a, "axes"),
            artifact.read_table(r, "axes_residuals"),
            trackers.get(key, np.zeros(3)),
        )
        for key, a, r in zip(shots, axes, axes_residuals)
    ]
    runs = [IsoRun(pose_rows(df), trackers.get(key, np.zeros(3))) for key, df in _read_keyed(iso_sessions).items()]
    a_mm, b_per_mm, mpe_source = tracker_mpe(mpe)
    guide = (
        guide_rows_of(artifact.read_table(lack_of_fit, "endeffector_lack_of_fit")) if lack_of_fit is not None else None
    )
    budget, noise, rep_dof = estimate_budget(
        names, cov, sweep_list, runs, resid, dof, frame.T_W_L, trackers, scale=b_per_mm / 2.0, guide=guide
    )
    n_tool = len(kept)
    sources = {
        "unmodelled": f"the end-effector fit's residuals ({n_tool} shots, {dof:.0f} degrees of freedom), less the "
        "tracker's noise and the robot's repeatability",
        "repeatability": f"the ISO runs of the nominal program at P2 … P9 ({rep_dof} degrees of freedom), less the "
        "tracker's noise"
        if rep_dof
        else "no ISO run of the nominal program: in the unmodelled term",
        "tool shot noise": "the tracker's noise at the tool shots (σ_r, σ_t below)",
        "tracker scale": f"half the b of the tracker's MPE, per mm of distance from the measured volume ({mpe_source})",
        "volume": "the box the end-effector fit's shots span (Φ_W)",
        "span": "the q1 range of the end-effector fit's shots, where the carriage's map ends",
        "carriage beyond": "how far the guide session's path moves on beyond the tool poses' q1 range (the largest, "
        "per coordinate, over the guide's travel), where the carriage's map is held: its standard uncertainty there",
    }
    extra = [
        ("sigma_r", "mm", noise.sigma_r, f"the sweeps' circle residuals ({noise.dof:.0f} degrees of freedom)"),
        ("sigma_t", "mm", noise.sigma_t, f"the sweeps' circle residuals ({noise.dof:.0f} degrees of freedom)"),
        ("tracker mpe a", "mm", a_mm, mpe_source),
        ("tracker mpe b", "", b_per_mm, mpe_source),
        ("parameters", "", float(len(names)), "the end-effector fit's joint covariance (groups 1–6)"),
    ]
    if iso is not None:
        extra.append(("gamma", "deg", float(iso.get("gamma", 180.0)), "campaign.yaml iso.gamma"))
    table = budget.to_table(sources, extra)
    inputs = [model, parameters, residuals, world, *sweeps, *axes, *axes_residuals, *iso_sessions, *stations]
    inputs += [lack_of_fit] if lack_of_fit is not None else []
    params = {"iso": dict(iso) if iso is not None else None, "mpe": dict(mpe) if mpe is not None else None}
    for row in table[table["term"] != "guide path"].itertuples(index=False):
        log.info("%s: %.6g %s (%s)", row.term, row.value, row.unit, row.source)
    written = artifact.write_table(table, out_budget, kind="budget", stage="uncertainty", inputs=inputs, params=params)
    grid = uncertainty_map(calibrated, budget, iso) if iso is not None else None
    if grid is None or grid.empty:
        import pandas as pd

        from calib.uncertainty.map import MAP_COLUMNS

        grid = pd.DataFrame(columns=MAP_COLUMNS)
    else:
        for region, rows in grid.groupby("region", sort=False):
            log.info("%s: U %.4f – %.4f mm over %d points", region, rows["U"].min(), rows["U"].max(), len(rows))
    mapped = artifact.write_table(
        grid.reset_index(drop=True), out_map, kind="uncertainty_map", stage="uncertainty", inputs=inputs, params=params
    )
    return written, mapped


@stage("validation")
def validation(
    world: PathLike,
    sessions: Sequence[PathLike],
    stations: Sequence[PathLike],
    model: PathLike,
    budget: PathLike,
    parameters: PathLike,
    out: PathLike,
) -> Path:
    """``validation.parquet``: every pose of the ``validate/`` sessions against the U the budget
    predicts for it (calib.iso.validation)."""
    from calib.identify.tool_names import COV_NAMES
    from calib.iso.validation import validate_runs
    from calib.uncertainty import Budget, parameter_covariance

    names, cov = parameter_covariance(artifact.read_table(parameters, "endeffector_parameters"), COV_NAMES)
    b = Budget.from_table(artifact.read_table(budget, "budget"), names, cov)
    registrations = _read_stations(stations)
    table = validate_runs(_read_world(world), _read_keyed(sessions), registrations, _load_model(model), b)
    for key, rows in table.groupby("session", sort=False):
        counted = rows[rows["current"]]
        log.info(
            "%s: %d poses, largest error %.4f mm, %d of %d within U%s",
            key, len(rows), rows["error"].max(), int(counted["within"].sum()), len(counted),
            "" if len(counted) == len(rows) else " (measured with another program: not counted)",
        )  # fmt: skip
    inputs = [world, *sessions, *stations, model, budget, parameters]
    return artifact.write_table(table, out, kind="validation", stage="validation", inputs=inputs, params={})
