"""The ISO 9283 assessment of measured ISO runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from calib import artifact
from calib.runtime.stage_log import stage
from calib.stages.common import (
    PathLike,
    _read_keyed,
    _read_stations,
    _read_world,
    log,
)


@stage("iso")
def iso(
    world: PathLike,
    sessions: Sequence[PathLike],
    out: PathLike,
    out_shots: PathLike,
    out_directions: PathLike,
    *,
    model: str,
    stations: Sequence[PathLike] = (),
    mpe: Mapping[str, float] | None = None,
) -> tuple[Path, Path, Path]:
    """ISO 9283 metrics per point of the ISO sessions of one model folder, with their U (k = 2).

    Also writes what the report and the recording show of the run: its shots in Φ_W with the
    point each pose was approached from (``out_shots``) and vAP per point (``out_directions``,
    :mod:`calib.iso.shots`). ``stations``: the sessions' registrations; ``mpe``: campaign.yaml's
    ``tracker.mpe`` (None: the default).
    """
    from calib.iso.assess import assess, summary
    from calib.iso.shots import directions, iso_shots
    from calib.limits import tracker_mpe

    tables = _read_keyed(sessions)
    a, b, source = tracker_mpe(mpe)
    registrations = _read_stations(stations)
    frame = _read_world(world)
    table = assess(frame, tables, model, registrations, (a, b)).reset_index(drop=True)
    shots = iso_shots(frame, tables, model)
    by_point = directions(shots, model)
    log.info("%s: %s", model, ", ".join(f"{k} {v:.4f} mm" for k, v in summary(table).items()))
    log.info("%s: vAP at P1 %.4f mm", model, float(by_point["vAP"].iloc[0]))
    log.info("tracker MPE ±(%.1f µm + %.1f µm/m): %s", a * 1e3, b * 1e6, source)
    inputs = [world, *sessions, *stations]
    params = {"model": model, "sessions": list(tables), "mpe": None if mpe is None else dict(mpe)}
    artifact.write_table(shots, out_shots, kind="iso_shots", stage="iso", inputs=inputs, params=params)
    artifact.write_table(by_point, out_directions, kind="iso_directions", stage="iso", inputs=inputs, params=params)
    written = artifact.write_table(table, out, kind="iso", stage="iso", inputs=inputs, params=params)
    return Path(written), Path(out_shots), Path(out_directions)


@stage("verdict")
def verdict(
    out: PathLike,
    *,
    campaign: PathLike,
    iso: PathLike | None,
    program: PathLike | None,
    runs: Sequence[PathLike],
    acceptance: Mapping[str, Any] | None,
    before: Sequence[PathLike] = (),
) -> Path:
    """``verdict.parquet``: the after-calibration ISO figures against campaign.yaml's acceptance.

    ``campaign``: campaign.yaml (its ``acceptance``); ``iso``: ``iso/calibrated.parquet`` (None
    without an after-calibration run); ``program``:
    the current ``iso_program_calibrated.csv`` and ``runs`` the ingested after-calibration runs,
    whose commanded joints must be the program's (else the verdict is PENDING); ``before``: the
    ingested before-calibration runs, none of which an after-calibration run may be a copy of.
    """
    import pandas as pd

    from calib.iso.acceptance import acceptance_limits, acceptance_rule, copied_runs, stale_runs, verdict

    table = artifact.read_table(iso, "iso") if iso is not None else None
    copied = copied_runs(_read_keyed(runs), _read_keyed(before)) if table is not None else {}
    stale: list[str] = []
    if table is not None and program is not None:
        stale = stale_runs(pd.read_csv(program, comment="#"), _read_keyed(runs))
    elif table is not None:
        stale = list(_read_keyed(runs))  # no current program (no iso: block): nothing to validate
    v = verdict(table, acceptance_limits(acceptance), acceptance_rule(acceptance), stale, copied)
    log.info("verdict %s (%s rule)%s", v.status, v.rule, f": {v.reason}" if v.reason else "")
    for c in v.checks:
        log.info(
            "  max %s %.4f mm (U %.4f mm at %s) against %.4f mm: %s", c.metric, c.value, c.U, c.point, c.limit, c.state
        )
    inputs = [p for p in (campaign, iso, program, *runs, *before) if p is not None]
    return artifact.write_table(
        v.to_table(), out, kind="verdict", stage="verdict", inputs=inputs,
        params={"acceptance": dict(acceptance or {}), "stale": stale, "copied": copied},
    )  # fmt: skip
