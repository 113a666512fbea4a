"""The campaign's report (``report.html``) and its Rerun recording (``campaign.rrd``).

Both read the pipeline's results artifacts, never the raw campaign files (only
``campaign.yaml`` and the nominal model it names). Entry points:

- :func:`calib.report.html.write_report`
- :func:`calib.report.recording.write_recording`

each ``(out_path, campaign_dir, inputs)`` with ``inputs`` a mapping of input kinds to lists
of paths (docs/CAMPAIGN.md, "What the pipeline writes"):

========== ==================================================================
key        paths
========== ==================================================================
ingest     ``results/<c>/ingest/<key>.parquet``, one session table each
world      ``[results/<c>/world.parquet]`` (:meth:`WorldFrame.to_table`)
axes       ``results/<c>/axes/<key>.parquet`` (:meth:`SessionAxes.to_table`)
residuals  ``results/<c>/axes/<key>.residuals.parquet``
joints     ``results/<c>/joints/<m>.parquet`` (:meth:`JointPoints.to_table`)
estimates  ``results/<c>/joints/<m>.estimates.parquet``
fit_quality ``[results/<c>/fit_quality.parquet]``: every circle fit's warnings and notes
parameters ``[results/<c>/model/parameters.parquet]``
iso        ``results/<c>/iso/<model>.parquet``
iso_shots  ``results/<c>/iso/<model>.shots.parquet``: the ISO shots in Φ_W, with their approach
iso_directions ``results/<c>/iso/<model>.directions.parquet``: vAP per point
geometric  ``[results/<c>/model/calibrated_37.yaml]``: the best 37 for a controller without maps
model      ``results/<c>/model/calibrated.yaml`` and ``iso_program_calibrated.csv``: the YAML is
           the calibrated model; every file's SHA-256 is on the certificate
endeffector ``results/<c>/endeffector/<kind>.parquet``: parameters, residuals, identifiability,
           combinations, maps, lack_of_fit (campaigns with tool/ sessions only)
uncertainty ``results/<c>/uncertainty/budget.parquet`` and ``map.parquet`` (with tool/ sessions)
verdict    ``[results/<c>/verdict.parquet]``: the verdict, its rule and the U it used
validation ``[results/<c>/validation.parquet]`` (campaigns with validate/ sessions)
stations   ``results/<c>/ingest/<key>.station.parquet``, one per session
outliers   ``results/<c>/world.outliers.parquet``, ``results/<c>/axes/<key>.outliers.parquet``
========== ==================================================================

Every kind is optional: what is missing is left out of the report (and said so).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from calib import artifact, files, schemas
from calib.campaign import key_iso_model, load_config, load_nominal, session_order
from calib.identify.axes import SessionAxes
from calib.identify.fit_quality import from_table
from calib.identify.joints import JointPoints
from calib.identify.stations import Station
from calib.identify.world import WorldFrame
from calib.iso.acceptance import Verdict
from calib.model import Model, load_model

__all__ = ["CampaignResults", "atomic_output", "load_results", "session_order"]


@dataclass
class CampaignResults:
    """Everything the report and the recording show, read back from the artifacts.

    Attributes
    ----------
    root : the campaign folder; config : campaign.yaml (defaults filled); name : its name.
    sessions : ingest key (``world/nests``, ``joints/m2_q4``, ``iso/nominal/s01`` …) -> table.
    world : the world frame, or None.
    axes : session key -> :class:`SessionAxes` (with its residuals).
    axes_tables : session key -> the raw axis table (one row per nest estimate).
    joints : mechanism -> :class:`JointPoints` (with its estimates table).
    fit_quality : the quality stage's table (:func:`calib.identify.fit_quality.fit_quality`, its
        warnings and notes as lists), or None.
    parameters : ``parameters.parquet`` or None.
    iso : model name -> ISO metrics table (P1 … P9).
    iso_shots : model name -> its ISO shots in Φ_W with the point each was approached from.
    iso_directions : model name -> vAP and the approach directions per point.
    calibrated : the calibrated model, or None.
    model_files : the files of the calibrated model as given (``inputs["model"]``: the model's
        YAML and the controller's ISO program), for their checksums on the certificate.
    geometric_files : the best 37 parameters for a controller without error maps (``inputs["geometric"]``).
    endeffector : kind (``parameters``, ``residuals``, ``identifiability``, ``combinations``) ->
        the end-effector stage's table; empty for a campaign without tool/ sessions.
    stations : session key -> its tracker station (``ingest/<key>.station.parquet``).
    outliers : the shots the direct method's fits left out (``world.outliers.parquet`` and
        ``axes/<key>.outliers.parquet`` together), or None when they were not given.
    budget, uncertainty_map : the uncertainty stage's tables, or None.
    verdict : the verdict stage's, or None.
    validation : the validation stage's table, or None (no validate/ session).
    """

    root: Path
    config: dict[str, Any]
    name: str
    sessions: dict[str, pd.DataFrame] = field(default_factory=dict)
    world: WorldFrame | None = None
    axes: dict[str, SessionAxes] = field(default_factory=dict)
    axes_tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    joints: dict[str, JointPoints] = field(default_factory=dict)
    fit_quality: pd.DataFrame | None = None
    parameters: pd.DataFrame | None = None
    iso: dict[str, pd.DataFrame] = field(default_factory=dict)
    iso_shots: dict[str, pd.DataFrame] = field(default_factory=dict)
    iso_directions: dict[str, pd.DataFrame] = field(default_factory=dict)
    calibrated: Model | None = None
    model_files: list[Path] = field(default_factory=list)
    geometric_files: list[Path] = field(default_factory=list)
    endeffector: dict[str, pd.DataFrame] = field(default_factory=dict)
    stations: dict[str, Station] = field(default_factory=dict)
    outliers: pd.DataFrame | None = None
    budget: pd.DataFrame | None = None
    uncertainty_map: pd.DataFrame | None = None
    verdict: Verdict | None = None
    validation: pd.DataFrame | None = None

    def nominal(self) -> Model:
        """The nominal model named by campaign.yaml."""
        return load_nominal(self.root, self.config)

    def iso_sessions(self, model: str) -> dict[str, pd.DataFrame]:
        """Ingested ISO session tables of one model folder (``iso/<model>/…``)."""
        return {k: df for k, df in self.sessions.items() if key_iso_model(k) == model}

    def iso_models(self) -> list[str]:
        """Model names with metrics or ISO sessions: nominal, calibrated, then any other, sorted."""
        names = set(self.iso) | {m for m in map(key_iso_model, self.sessions) if m is not None}
        return sorted(names, key=lambda m: ({"nominal": 0, "calibrated": 1}.get(m, 2), m))


def _paths(inputs: Mapping[str, Sequence[Path]], kind: str) -> list[Path]:
    return [Path(p) for p in inputs.get(kind, ()) or ()]


def _by_column(inputs: Mapping[str, Sequence[Path]], kind: str, schema: str, column: str) -> dict[str, pd.DataFrame]:
    """Every ``kind`` table by the value of its ``column`` (its session or mechanism: the tables
    say what they are of, so the report needs no knowledge of the results layout)."""
    out = {}
    for p in _paths(inputs, kind):
        table = artifact.read_table(p, schema)
        if len(table):
            out[str(table[column].iloc[0])] = table
    return out


def _kind_of(path: Path) -> str:
    """The artifact kind of ``path``, by the results store's layout (:func:`calib.schemas.kind_for_path`)."""
    kind = schemas.kind_for_path(path)
    if kind is None:
        raise ValueError(f"{path}: not an artifact of the results layout")
    return kind.name


def _empty(kind: str) -> pd.DataFrame:
    """An empty table with the columns and types of an artifact kind."""
    return schemas.to_pandas(schemas.kind(kind).schema.empty_table())


def load_results(campaign_dir: Path, inputs: Mapping[str, Sequence[Path]]) -> CampaignResults:
    """Read campaign.yaml and every artifact listed in ``inputs``."""
    root = Path(campaign_dir)
    if root.is_file():  # campaign.yaml itself
        root = root.parent
    config = load_config(root)
    res = CampaignResults(root, config, str(config["name"]))

    for p in _paths(inputs, "ingest"):
        df = artifact.read_table(p)  # a session, ISO session or validation session table, by its provenance
        res.sessions[str(df["session"].iloc[0]) if "session" in df.columns and len(df) else p.stem] = df
    res.sessions = dict(sorted(res.sessions.items(), key=lambda kv: session_order(kv[0])))

    world = _paths(inputs, "world")
    if world:
        res.world = WorldFrame.from_table(artifact.read_table(world[0], "world"))

    residuals = _by_column(inputs, "residuals", "axes_residuals", "session")
    for key, table in _by_column(inputs, "axes", "axes", "session").items():
        res.axes[key] = SessionAxes.from_tables(table, residuals.get(key, _empty("axes_residuals")))
        res.axes_tables[key] = table
    res.axes = dict(sorted(res.axes.items(), key=lambda kv: session_order(kv[0])))
    res.axes_tables = {k: res.axes_tables[k] for k in res.axes}

    estimates = _by_column(inputs, "estimates", "joint_estimates", "mechanism")
    for mechanism, table in _by_column(inputs, "joints", "joints", "mechanism").items():
        jp = JointPoints.from_tables(table, estimates.get(mechanism, _empty("joint_estimates")))
        res.joints[jp.mechanism] = jp
    res.joints = dict(sorted(res.joints.items()))

    quality = _paths(inputs, "fit_quality")
    if quality:
        res.fit_quality = from_table(artifact.read_table(quality[0], "fit_quality"))

    params = _paths(inputs, "parameters")
    if params:
        res.parameters = artifact.read_table(params[0], "parameters")

    for p in _paths(inputs, "iso"):
        df = artifact.read_table(p, "iso")
        model = str(df["model"].iloc[0]) if "model" in df.columns and len(df) else p.stem
        res.iso[model] = df
    res.iso_directions = _by_column(inputs, "iso_directions", "iso_directions", "model")
    res.iso_shots = _by_column(inputs, "iso_shots", "iso_shots", "model")

    # the workflow lists the calibrated ISO program beside the model file: the model is the YAML
    res.model_files = _paths(inputs, "model")
    res.geometric_files = _paths(inputs, "geometric")
    model_files = [p for p in res.model_files if p.suffix.lower() in (".yaml", ".yml")]
    if model_files:
        res.calibrated = load_model(model_files[0])

    for p in _paths(inputs, "endeffector"):
        kind = _kind_of(p)
        res.endeffector[kind.removeprefix("endeffector_")] = artifact.read_table(p, kind)

    for p in _paths(inputs, "stations"):
        station = Station.from_table(artifact.read_table(p, "station"))
        res.stations[station.session] = station

    tables = [artifact.read_table(p, "outliers") for p in _paths(inputs, "outliers")]
    if tables:
        res.outliers = pd.concat(tables, ignore_index=True)

    for p in _paths(inputs, "uncertainty"):
        kind = _kind_of(p)
        if kind == "budget":
            res.budget = artifact.read_table(p, kind)
        elif kind == "uncertainty_map":
            res.uncertainty_map = artifact.read_table(p, kind)
    checks = _paths(inputs, "validation")
    if checks:
        res.validation = artifact.read_table(checks[0], "validation")
    verdicts = _paths(inputs, "verdict")
    if verdicts:
        res.verdict = Verdict.from_table(artifact.read_table(verdicts[0], "verdict"))
    return res


@contextlib.contextmanager
def atomic_output(out_path: Path, suffix: str = "") -> Iterator[Path]:
    """A temporary path beside ``out_path``, renamed onto it if the block succeeds.

    :func:`calib.files.atomic_path`, the one atomic writer: the temporary file is removed
    if the block raises, so a failed run leaves no partial output behind (and any earlier
    output untouched). It ends in ``suffix`` when given (Rerun wants ``.rrd``), else in
    ``out_path``'s own.
    """
    with files.atomic_path(Path(out_path), suffix or None) as tmp:
        yield tmp
