"""The ISO 9283 assessment of measured ISO runs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from calib import artifact
from calib.runtime.stage_log import stage
from calib.stages.common import (
    PathLike,
    _read_keyed,
    _read_world,
    log,
)


@stage("iso")
def iso(world: PathLike, sessions: Sequence[PathLike], out: PathLike, *, model: str) -> Path:
    """ISO 9283 metrics per point of the ISO sessions of one model folder."""
    from calib.iso.assess import assess, summary

    tables = _read_keyed(sessions)
    table = assess(_read_world(world), tables, model).reset_index(drop=True)
    log.info("%s: %s", model, ", ".join(f"{k} {v:.4f} mm" for k, v in summary(table).items()))
    return artifact.write_table(
        table,
        out,
        kind="iso",
        stage="iso",
        inputs=[world, *sessions],
        params={"model": model, "sessions": list(tables)},
    )
