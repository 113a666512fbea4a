"""A calibrated campaign read back from its results folder: what a program of the calibrated
robot needs (``medrue compensate``).

The folder's layout is :mod:`calib.store.paths`'s; a folder without one of the files says which
and why it is missing.
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from calib.files import file_sha256
from calib.iso.compensate import Calibration, CompensateError
from calib.store.paths import below_campaign, endeffector_paths, model_paths, uncertainty_paths
from calib.uncertainty import Budget

__all__ = ["read_calibration"]

#: the files a program needs, relative to results/<c>/, and why each can be missing
_NEEDED = (
    (
        "model",
        below_campaign(model_paths("c")["model"]),
        "the calibrated model: run the calibration workflow on the campaign first",
    ),
    (
        "budget",
        below_campaign(uncertainty_paths("c")["budget"]),
        "the uncertainty budget: the campaign needs a tool/ session (without one the tool, the carriage "
        "and the backlash stay nominal and no U can be stated)",
    ),
    (
        "parameters",
        below_campaign(endeffector_paths("c")["parameters"]),
        "the end-effector fit's parameters: the campaign needs a tool/ session",
    ),
)


def read_calibration(results: str | Path) -> Calibration:
    """The calibration in ``results`` (a ``results/<campaign>`` folder), as a program needs it.

    Raises
    ------
    CompensateError
        A folder without a calibrated model or without an uncertainty budget (no tool session:
        groups 5 and 6 nominal), or one of them unreadable.
    """
    from calib import artifact
    from calib.identify.tool_names import COV_NAMES
    from calib.model import ModelError, load_model
    from calib.uncertainty import parameter_covariance

    results = Path(results)
    files = {name: results / PurePosixPath(rel) for name, rel, _ in _NEEDED}
    for name, rel, why in _NEEDED:
        if not files[name].is_file():
            raise CompensateError(f"{results}: no {rel} ({why})")
    try:
        model = load_model(files["model"])
        names, cov = parameter_covariance(artifact.read_table(files["parameters"], "endeffector_parameters"), COV_NAMES)
        table = artifact.read_table(files["budget"], "budget")
    except (ModelError, ValueError) as exc:
        raise CompensateError(f"{results}: {exc}") from None
    sources = {k: f"{files[k].as_posix()} sha256 {file_sha256(files[k])}" for k in ("model", "budget")}
    return Calibration(model, Budget.from_table(table, names, cov), table, sources)
