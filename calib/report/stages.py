"""The report's and the recording's stages: views of the artifacts, run by the workflow like every
other stage (:func:`calib.runtime.stage_log.stage`), kept here so that nothing below the report
imports it."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from calib import artifact
from calib.runtime.stage_log import stage
from calib.stages.common import PathLike


def _inputs(inputs: Mapping[str, Iterable[PathLike]]) -> dict[str, list[Path]]:
    # the workflow's REPORT_KEYS decide the kinds; calib.report reads those it knows
    return {str(k): [Path(p) for p in v] for k, v in inputs.items()}


@stage("report")
def report(out: PathLike, campaign: PathLike, inputs: Mapping[str, Iterable[PathLike]]) -> Path:
    """``reports/<c>/report.html`` by ``calib.report.html.write_report`` (written atomically)."""
    from calib.report.html import write_report

    folder = Path(campaign)
    folder = folder.parent if folder.is_file() else folder
    return artifact.atomic_write(out, lambda tmp: write_report(tmp, folder, _inputs(inputs)))


@stage("rerun")
def recording(out: PathLike, campaign: PathLike, inputs: Mapping[str, Iterable[PathLike]]) -> Path:
    """``reports/<c>/campaign.rrd`` by ``calib.report.recording.write_recording`` (atomically)."""
    from calib.report.recording import write_recording

    folder = Path(campaign)
    folder = folder.parent if folder.is_file() else folder
    return artifact.atomic_write(out, lambda tmp: write_recording(tmp, folder, _inputs(inputs)))
