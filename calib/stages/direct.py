"""The direct method's stages: ingest, world frame, circle fits, joint points, groups 2–4."""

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


@stage("ingest")
def ingest(
    campaign_yaml: PathLike, key: str, out: PathLike, out_station: PathLike, *, nests: PathLike | None = None
) -> Path:
    """One session of the campaign whose ``campaign.yaml`` is given, validated, in mm and deg.

    Reads the session's tracker export and controller log, campaign.yaml and the nominal
    model it names (the robot must match), and writes the session table of
    ``calib.campaign.read_session``, registered to the tracker frame of ``world/nests`` by
    its reference shots (``calib.identify.stations``; ``nests`` is that session's ingested
    table, None for world/nests itself). ``out_station`` records the registration.
    """
    from calib.campaign import CampaignError, discover_sessions, load_config, load_nominal, read_session
    from calib.conditions import read_conditions
    from calib.identify.plausibility import PlausibilityError, check_guide_travel
    from calib.identify.stations import StationError, identity_station, register_session, registered

    folder = Path(campaign_yaml).parent
    try:
        config = load_config(folder)
        load_nominal(folder, config)
        refs = {ref.key: ref for ref in discover_sessions(folder)}
        if key not in refs:
            raise CampaignError(
                f"{key}.tracker.csv: no such session (sessions: {', '.join(refs)})", file=f"{key}.tracker.csv"
            )
        ref = refs[key]
        df = read_session(ref, config)
    except CampaignError as exc:
        # calib names files relative to the campaign folder; name them as the user sees them
        prefix = artifact.input_name(folder)
        raise CampaignError(
            [f"{prefix}/{p}" for p in exc.problems], file=exc.file and f"{prefix}/{exc.file}", line=exc.line
        ) from None
    try:
        if ref.kind == "guide":
            check_guide_travel(df, config["units"]["length"])
        if nests is None:
            station = identity_station(key, "defines")
        else:
            station = register_session(df, artifact.read_table(nests, "session"), config["targets"]["world"], key)
            df = registered(df, station)
    except (PlausibilityError, StationError) as exc:
        # they name the session's file relative to the campaign folder, like the reader
        raise type(exc)(f"{artifact.input_name(folder)}/{exc}") from None
    inputs = [
        ref.tracker_path,
        *([ref.robot_path] if ref.robot_path else []),
        Path(campaign_yaml),
        folder / config["model"],
        *([nests] if nests is not None else []),
    ]
    params = {
        "campaign": config["name"],
        "session": key,
        "kind": ref.kind,
        "units": config["units"],
        "tracker_export": config["tracker_export"],
        "station": station.status,
        # the air as the tracker's weather station read it (its export's header): the
        # certificate states it (calib.report.html.conditions_text)
        "conditions": read_conditions(ref.tracker_path).as_dict(),
    }
    log.info(
        "%s: %d shots, %d poses, kind %s; station %s (%d reference shots)",
        key,
        len(df),
        df["pose"].nunique(),
        ref.kind,
        station.status,
        station.n_reference,
    )
    if station.drift:
        log.info("reference shots start vs end: %s mm", ", ".join(f"{k} {v:.4f}" for k, v in station.drift.items()))
    for line, target, distance in station.rejected:
        log.warning(
            "outlier left out: %s.tracker.csv line %d (%s): reference shot %.3f mm from the nest's other shots",
            key,
            line,
            target,
            distance,
        )
    artifact.write_table(station.to_table(), out_station, kind="station", stage="ingest", inputs=inputs, params=params)
    kind = {"iso": "iso_session", "validate": "validate_session"}.get(ref.kind, "session")
    return artifact.write_table(df, out, kind=kind, stage="ingest", inputs=inputs, params=params)


@stage("world")
def world(
    sessions: Sequence[PathLike],
    out: PathLike,
    out_outliers: PathLike,
    *,
    targets: Mapping[str, Any],
    smr_radius: float,
    nominal: PathLike | None = None,
    plausible: Mapping[str, float] | None = None,
    stations: Sequence[PathLike] = (),
) -> tuple[Path, Path]:
    """Group 1 (world frame and Φ_0) from the ingested world/* sessions.

    With ``nominal``, the world parameters are checked against it first
    (``calib.identify.plausibility``): a world frame that cannot be this robot's (the order of
    targets.world, a mirrored frame, the units) stops here, before anything is built on it.

    Also writes the shots the world's fits left out (``out_outliers``; empty, with its columns,
    when there are none); each is logged as a warning by ``calib.identify.world``.
    """
    from calib.identify.plausibility import Bounds
    from calib.identify.steps import world_step

    tables = _read_keyed(sessions)
    nominal_model = _load_model(nominal) if nominal is not None else None
    frame = world_step(
        tables, targets, float(smr_radius), _read_stations(stations), nominal_model, Bounds.from_config(plausible)
    )
    table = frame.to_table()
    for name, value in frame.params.items():
        log.info("%s = %.6g", name, value)
    params = {"targets": targets, "smr_radius": float(smr_radius)}
    outliers = frame.outliers.reset_index(drop=True)
    log.info("world: %d shot(s) left out as outliers", len(outliers))
    inputs = [*sessions, *stations, *([nominal] if nominal is not None else [])]
    written = artifact.write_table(table, out, kind="world", stage="world", inputs=inputs, params=params)
    artifact.write_table(outliers, out_outliers, kind="outliers", stage="world", inputs=inputs, params=params)
    return Path(written), Path(out_outliers)


@stage("axes")
def axes(
    session: PathLike,
    out: PathLike,
    out_residuals: PathLike,
    out_outliers: PathLike,
    *,
    key: str,
    nests: Mapping[str, Mapping[str, list[str]]],
    nominal: PathLike,
    min_arc_deg: float,
    max_fit_rms: float,
) -> tuple[Path, Path, Path]:
    """Circle fits of one ``joints/…`` or ``links/…`` session (one row per nest estimate).

    Also writes the shots the fits left out (``out_outliers``; empty, with its columns, when
    there are none); each is logged as a warning by ``calib.identify.axes``.
    """
    from calib.identify import FitLimits, session_axes

    df = artifact.read_table(session, "session")
    limits = FitLimits(float(min_arc_deg), float(max_fit_rms))
    result = session_axes(df, key, nests, _load_model(nominal), limits)
    table, residuals = result.to_table(), result.residuals.reset_index(drop=True)
    for e in result.estimates:
        log.info(
            "%s nest %s (frame %s): %d points, rms %.4f mm, arc %.1f deg",
            e.joint,
            e.nest,
            e.frame,
            e.n_points,
            e.rms,
            e.arc_deg,
        )
    params = {"session": key, "nests": nests, "min_arc_deg": limits.min_arc_deg, "max_fit_rms": limits.max_rms}
    inputs = [session, nominal]
    artifact.write_table(table, out, kind="axes", stage="axes", inputs=inputs, params=params)
    artifact.write_table(residuals, out_residuals, kind="axes_residuals", stage="axes", inputs=inputs, params=params)
    outliers = result.outliers.reset_index(drop=True)
    log.info("%s: %d shot(s) left out as outliers", key, len(outliers))
    artifact.write_table(outliers, out_outliers, kind="outliers", stage="axes", inputs=inputs, params=params)
    return Path(out), Path(out_residuals), Path(out_outliers)


@stage("joints")
def joints(
    world: PathLike,
    axes: Sequence[PathLike],
    residuals: Sequence[PathLike],
    out: PathLike,
    out_estimates: PathLike,
    *,
    mechanism: str,
    nominal: PathLike,
    max_chi2: float,
    stations: Sequence[PathLike] = (),
    nests: Mapping[str, Sequence[str]] | None = None,
) -> tuple[Path, Path]:
    """Joint points A…E of ``mechanism`` from the world frame and all its sessions' axes.

    ``stations`` are the sessions' registrations (``ingest/<key>.station.parquet``), whose
    uncertainty is carried into the points'.
    """
    from calib.identify import SessionAxes
    from calib.identify.steps import joints_step

    if len(axes) != len(residuals):
        raise ValueError(f"joints {mechanism}: {len(axes)} axes tables but {len(residuals)} residual tables")
    sessions = []
    for table_path, res_path in zip(axes, residuals):
        sessions.append(
            SessionAxes.from_tables(
                artifact.read_table(table_path, "axes"), artifact.read_table(res_path, "axes_residuals")
            )
        )
    jp = joints_step(
        _read_world(world), sessions, _load_model(nominal), mechanism, float(max_chi2), _read_stations(stations), nests
    )
    sessions.sort(key=lambda s: s.session)  # as joints_step took them
    table, est = jp.to_table(), jp.estimates.reset_index(drop=True)
    for name, value, std in zip(table["quantity"], table["value"], table["std"]):
        log.info("%s %s = %.4f ± %.4f mm", mechanism, name, value, std)
    inputs = [world, *axes, *stations, nominal]
    params = {"mechanism": mechanism, "sessions": [s.session for s in sessions], "max_chi2": float(max_chi2)}
    artifact.write_table(table, out, kind="joints", stage="joints", inputs=inputs, params=params)
    artifact.write_table(est, out_estimates, kind="joint_estimates", stage="joints", inputs=inputs, params=params)
    return Path(out), Path(out_estimates)


def _group(stage: str, joints_table: PathLike, estimates: PathLike, out: PathLike, nominal: PathLike) -> Path:
    from calib.identify.steps import GROUPS

    jp = _read_joints(joints_table, estimates)
    table = GROUPS[stage](jp, _load_model(nominal)).reset_index(drop=True)
    for r in table.itertuples(index=False):
        log.info("%s = %.6g ± %.2g %s (nominal %.6g)", r.parameter, r.identified, r.std, r.unit, r.nominal)
    return artifact.write_table(
        table,
        out,
        kind="parameters",
        stage=stage,
        inputs=[joints_table, estimates, nominal],
        params={"mechanism": jp.mechanism},
    )


@stage("offsets")
def offsets(joints: PathLike, estimates: PathLike, out: PathLike, *, nominal: PathLike) -> Path:
    """Group 2: joint offsets of the mechanism's proximal joints."""
    return _group("offsets", joints, estimates, out, nominal)


@stage("assembly")
def assembly(joints: PathLike, estimates: PathLike, out: PathLike, *, nominal: PathLike) -> Path:
    """Group 3: y_Oi, z_Oi, θ_i."""
    return _group("assembly", joints, estimates, out, nominal)


@stage("lengths")
def lengths(joints: PathLike, estimates: PathLike, out: PathLike, *, nominal: PathLike) -> Path:
    """Group 4: link lengths l_i0 … l_i4."""
    return _group("lengths", joints, estimates, out, nominal)


@stage("quality")
def quality(axes: Sequence[PathLike], estimates: Sequence[PathLike], out: PathLike) -> Path:
    """Every circle fit judged over the whole campaign (:mod:`calib.identify.fit_quality`): its
    weight and χ² in its joint point, and the warnings and notes the report shows.

    ``axes``: every sweep's and link session's axes table; ``estimates``: every mechanism's
    joint estimates.
    """
    from calib.campaign import session_order
    from calib.identify.fit_quality import fit_quality, to_table

    tables = {}
    for p in axes:
        table = artifact.read_table(p, "axes")
        tables[str(table["session"].iloc[0]) if len(table) else Path(p).stem] = table
    joint_estimates = [artifact.read_table(p, "joint_estimates") for p in estimates]
    q = fit_quality(dict(sorted(tables.items(), key=lambda kv: session_order(kv[0]))), joint_estimates)
    n_warned, n_noted = int(sum(map(bool, q["warnings"]))), int(sum(map(bool, q["notes"])))
    log.info("%d circle fits: %d with warnings, %d with notes", len(q), n_warned, n_noted)
    for r in q.itertuples(index=False):
        for w in r.warnings:
            log.warning("%s %s (%s): %s", r.session, r.joint, r.nest, w)
    return artifact.write_table(
        to_table(q), out, kind="fit_quality", stage="quality", inputs=[*axes, *estimates], params={}
    )
