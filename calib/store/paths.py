"""The layout of the results, reports and logs folders: every path the workflow writes.

Every artifact's path is a function of the campaign ``c`` (its ``name:``) and the session key,
mechanism or model it is of; the rules' outputs are the same functions given wildcards
(``ingest_path("{c}", "{key}")``). Light on purpose (the workflow reads it when it reads its
rules, at every start).

>>> ingest_path("fixture", "joints/m1_q2")
'results/fixture/ingest/joints/m1_q2.parquet'
>>> endeffector_paths("{c}")["parameters"]
'results/{c}/endeffector/parameters.parquet'
"""

from __future__ import annotations

import hashlib
import re
from pathlib import PurePath, PurePosixPath

__all__ = [
    "CAMPAIGN_RECORD",
    "ENDEFFECTOR_KINDS",
    "INDEX",
    "INDEX_LOG",
    "LOGS",
    "MAX_SLUG",
    "REPORTS",
    "REPORT_KEYS",
    "RESERVED_NAMES",
    "RESULTS",
    "RUN_RECORD",
    "axes_outliers_path",
    "axes_path",
    "below_campaign",
    "campaign_record",
    "endeffector_paths",
    "estimates_path",
    "fit_quality_path",
    "history_paths",
    "in_results",
    "ingest_path",
    "iso_directions_path",
    "iso_path",
    "iso_shots_path",
    "joints_path",
    "log_path",
    "model_paths",
    "program_path",
    "report_paths",
    "residuals_path",
    "serial_slug",
    "stage_path",
    "station_path",
    "uncertainty_paths",
    "validation_path",
    "verdict_path",
    "world_outliers_path",
    "world_path",
]

#: results/<name>/CAMPAIGN_RECORD holds the campaign folder those results are made from
CAMPAIGN_RECORD = "campaign_folder.txt"
#: a campaign job's record (a run of many campaigns, one job each), relative to results/<c>/
RUN_RECORD = "campaign_run.json"

#: longest serial kept as it is in a file name; longer ones are cut and hashed
MAX_SLUG = 64
_SAFE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
#: hex digits of the hash that keeps two sanitised serials apart
_HASH_DIGITS = 8


def serial_slug(serial: str) -> str:
    """The file name of robot ``serial`` (``robot_serial`` is free text).

    A serial that is already a safe name (letters, digits, ``.``, ``_``, ``-``, not starting
    with a dot or dash, at most :data:`MAX_SLUG` characters) is kept; any other has each run
    of other characters replaced by ``_``, is cut to :data:`MAX_SLUG` and gets ``-`` and the
    first 8 hex digits of its SHA-256, so that two serials never share a file.

    >>> serial_slug("MR-0001")
    'MR-0001'
    >>> serial_slug("MR 0001")
    'MR_0001-e42262a4'
    """
    if len(serial) <= MAX_SLUG and _SAFE.fullmatch(serial):
        return serial
    digest = hashlib.sha256(serial.encode("utf-8")).hexdigest()[:_HASH_DIGITS]
    safe = _UNSAFE.sub("_", serial).strip("._-")[:MAX_SLUG] or "robot"
    return f"{safe}-{digest}"


#: the fleet's index of every campaign and robot, and its job's log
INDEX = "reports/index.html"
INDEX_LOG = "logs/index.log"
#: campaign names that would share a path with the fleet's outputs
RESERVED_NAMES = ("fleet", "robots", "index.html", "index.log")
#: the end-effector stage's tables (results/<c>/endeffector/<kind>.parquet)
ENDEFFECTOR_KINDS = ("parameters", "residuals", "identifiability", "combinations", "maps", "lack_of_fit")
#: the kinds of input the report and the recording read (calib.report's ``inputs``)
REPORT_KEYS = (
    "ingest",
    "world",
    "axes",
    "residuals",
    "joints",
    "estimates",
    "fit_quality",
    "parameters",
    "iso",
    "iso_shots",
    "iso_directions",
    "model",
    "geometric",
    "endeffector",
    "uncertainty",
    "verdict",
    "validation",
    "stations",
    "outliers",
)


#: the project's folders of results and of reports (every path below starts with one)
RESULTS, REPORTS, LOGS = "results", "reports", "logs"


def log_path(c: str, stage: str, part: str | None = None) -> str:
    """A job's log: ``logs/<c>/<stage>.log``, or ``logs/<c>/<stage>/<part>.log`` for a stage of
    many jobs per campaign (a session, a mechanism, a model).

    >>> log_path("{c}", "joints", "{m}"), log_path("{c}", "model")
    ('logs/{c}/joints/{m}.log', 'logs/{c}/model.log')
    """
    return f"{LOGS}/{c}/{stage}.log" if part is None else f"{LOGS}/{c}/{stage}/{part}.log"


def below_campaign(path: str) -> str:
    """A layout path relative to its campaign's folder: ``results/<c>/model/x`` -> ``model/x``.

    >>> below_campaign(program_path("fixture"))
    'model/iso_program_calibrated.csv'
    """
    return PurePosixPath(path).relative_to(*PurePosixPath(path).parts[:2]).as_posix()


def in_results(results: str | PurePath, path: str) -> PurePath:
    """A layout path (``results/<c>/…``) below a project's own results folder ``results``.

    >>> in_results("/data/results", iso_path("fixture", "nominal")).as_posix()
    '/data/results/fixture/iso/nominal.parquet'
    """
    return PurePath(results) / PurePosixPath(path).relative_to(RESULTS)


def ingest_path(c: str, key: str) -> str:
    return f"results/{c}/ingest/{key}.parquet"


def station_path(c: str, key: str) -> str:
    return f"results/{c}/ingest/{key}.station.parquet"


def axes_path(c: str, key: str) -> str:
    return f"results/{c}/axes/{key}.parquet"


def residuals_path(c: str, key: str) -> str:
    return f"results/{c}/axes/{key}.residuals.parquet"


def axes_outliers_path(c: str, key: str) -> str:
    """The shots the circle and link-frame fits of one session left out."""
    return f"results/{c}/axes/{key}.outliers.parquet"


def world_outliers_path(c: str) -> str:
    """The shots the world frame's fits left out."""
    return f"results/{c}/world.outliers.parquet"


def world_path(c: str) -> str:
    return f"results/{c}/world.parquet"


def joints_path(c: str, m: str) -> str:
    return f"results/{c}/joints/{m}.parquet"


def estimates_path(c: str, m: str) -> str:
    return f"results/{c}/joints/{m}.estimates.parquet"


def stage_path(c: str, stage: str, m: str) -> str:
    """offsets, assembly or lengths of mechanism ``m``."""
    return f"results/{c}/{stage}/{m}.parquet"


def iso_path(c: str, model: str) -> str:
    return f"results/{c}/iso/{model}.parquet"


def iso_shots_path(c: str, model: str) -> str:
    return f"results/{c}/iso/{model}.shots.parquet"


def iso_directions_path(c: str, model: str) -> str:
    return f"results/{c}/iso/{model}.directions.parquet"


def endeffector_paths(c: str) -> dict[str, str]:
    return {kind: f"results/{c}/endeffector/{kind}.parquet" for kind in ENDEFFECTOR_KINDS}


def model_paths(c: str) -> dict[str, str]:
    """The model stage's: the calibrated model, its parameter table, and the best 37 parameters
    for a controller without error maps (calib.identify.geometric)."""
    return {
        "model": f"results/{c}/model/calibrated.yaml",
        "parameters": f"results/{c}/model/parameters.parquet",
        "geometric": f"results/{c}/model/calibrated_37.yaml",
    }


def program_path(c: str) -> str:
    return f"results/{c}/model/iso_program_calibrated.csv"


def uncertainty_paths(c: str) -> dict[str, str]:
    return {"budget": f"results/{c}/uncertainty/budget.parquet", "map": f"results/{c}/uncertainty/map.parquet"}


def fit_quality_path(c: str) -> str:
    return f"results/{c}/fit_quality.parquet"


def validation_path(c: str) -> str:
    return f"results/{c}/validation.parquet"


def verdict_path(c: str) -> str:
    return f"results/{c}/verdict.parquet"


def report_paths(c: str) -> dict[str, str]:
    return {"html": f"reports/{c}/report.html", "rrd": f"reports/{c}/campaign.rrd"}


def campaign_record(c: str) -> str:
    """The record a campaign's job ends with: results/<c>/campaign_run.json."""
    return f"results/{c}/{RUN_RECORD}"


def history_paths(slug: str) -> dict[str, str]:
    """A robot's history page and tables (``slug``: :func:`serial_slug` of its serial)."""
    return {
        "drift": f"results/fleet/{slug}.drift.parquet",
        "accuracy": f"results/fleet/{slug}.accuracy.parquet",
        "html": f"reports/robots/{slug}.html",
    }
