"""campaign.yaml of a campaign folder: the checked mapping, its typed view, the model file.

:func:`load_config` returns campaign.yaml as a plain mapping (validated, defaults filled), the
form the workflow's Snakemake side passes around; :class:`CampaignConfig` is the same settings
as a frozen, typed object (:func:`load_campaign_config`, :meth:`CampaignConfig.as_dict` gives
the mapping back). :func:`load_nominal` reads the nominal model file campaign.yaml names, which
must lie inside the campaign folder.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from calib.campaign.errors import CampaignError
from calib.campaign.layout import _SESSION_FOLDERS, CONFIG_FILE
from calib.campaign.schema import (
    _check_config_names,
    _check_finite,
    _read_yaml,
    _schema,
    _validate_config,
)
from calib.campaign.units import ANGLE_TO_DEG, LENGTH_TO_MM, smr_radius
from calib.messages import quote as _q
from calib.model import Model, ModelError, load_model


def load_config(folder: str | Path) -> dict[str, Any]:
    """Read and validate ``campaign.yaml`` of a campaign folder.

    Parameters
    ----------
    folder : str or Path
        The campaign folder.

    Returns
    -------
    dict
        The configuration after schema validation, defaults filled (``units``,
        ``tracker_export``, ``iso.cycles``, ``iso.gamma``) and ``name`` set to the folder's
        name when absent. ``model`` is left as written (relative to campaign.yaml);
        ``robot_serial`` has no default and is absent unless campaign.yaml gives it.

    Raises
    ------
    CampaignError
        If the file is missing, a symbolic link, not a readable regular file, over
        :data:`MAX_CONFIG_BYTES`, not YAML (aliases, anchors, nesting deeper than
        :data:`MAX_YAML_DEPTH` included), has a duplicate, unknown or missing key, a value of
        the wrong type or a number that is not finite, or names a model file that does not
        exist, is a symbolic link or lies outside the campaign folder.
    """
    root = Path(folder)
    path = root / CONFIG_FILE
    if not os.path.lexists(path):
        raise CampaignError(f"{CONFIG_FILE}: not found in {root} (every campaign folder has one)", file=CONFIG_FILE)
    config = _read_yaml(path)
    _validate_config(config)
    problems = _check_config_names(config) + _check_finite(config)
    model_problem = _check_model_path(root, config["model"])
    if model_problem is not None:
        problems.append(model_problem[1])
    if problems:
        # file: the model file's entry when that is the one problem (a symbolic link, a folder)
        file = model_problem[0] if model_problem is not None and len(problems) == 1 else CONFIG_FILE
        raise CampaignError(problems, file=file)
    config.setdefault("name", root.resolve().name)
    return config


_SELF_CONTAINED = (
    "the campaign folder must be self-contained: put the nominal model file inside it "
    "and name it relative to campaign.yaml (e.g. model: nominal.yaml)"
)


def _model_parts(model: str) -> tuple[str, ...] | None:
    """The parts of a ``model:`` path inside the campaign folder; None if it leaves the folder."""
    posix, windows = PurePosixPath(model), PureWindowsPath(model)
    if posix.is_absolute() or windows.drive or windows.root or model.startswith("~"):
        return None
    parts = tuple(part for part in posix.parts if part != ".")
    return None if ".." in parts else parts


def _check_model_path(root: Path, model: str) -> tuple[str, str] | None:
    """``(file, problem)`` if ``model:`` names no regular file inside the campaign folder."""
    shown = _q(model)
    parts = _model_parts(model)
    if parts is None:
        why = "leaves the campaign folder ('..')" if ".." in PurePosixPath(model).parts else "is an absolute path"
        return CONFIG_FILE, f"{CONFIG_FILE}: model: {shown} {why}; {_SELF_CONTAINED}"
    if not parts or any(not _printable_name(part) for part in parts):
        return CONFIG_FILE, f"{CONFIG_FILE}: model: {shown} is not a file name"
    if parts[0] in _SESSION_FOLDERS:
        return CONFIG_FILE, (
            f"{CONFIG_FILE}: model: {shown} is inside the session folder {parts[0]}/; put the "
            "model file next to campaign.yaml or in a folder of its own (e.g. models/)"
        )
    try:
        for depth in range(1, len(parts) + 1):
            entry = root.joinpath(*parts[:depth])
            rel = "/".join(parts[:depth])
            if entry.is_symlink():
                what = "folder" if entry.is_dir() else "file"
                return rel, f"{rel}: is a symbolic link; copy the {what} into the campaign folder instead"
            if not os.path.lexists(entry):
                return CONFIG_FILE, f"{CONFIG_FILE}: model: file {shown} not found (looked for {root / model})"
        if entry.is_dir():
            return rel, f"{rel}: is a folder, not a file (campaign.yaml names it as model:)"
        if not entry.is_file():
            return rel, f"{rel}: is not a regular file (a FIFO, socket or device; campaign.yaml names it as model:)"
    except OSError as exc:
        return CONFIG_FILE, f"{CONFIG_FILE}: model: {shown} cannot be checked ({exc.strerror or exc})"
    return None


def _printable_name(name: str) -> bool:
    return bool(name) and name.isprintable()


def _model_path(root: Path, config: Mapping[str, Any]) -> Path:
    # Relative to campaign.yaml, not to the working directory the pipeline runs in.
    return root / config["model"]


def _model_folder(model: str | None) -> str | None:
    """The top-level folder that holds the model file (``models`` for models/nominal.yaml)."""
    parts = _model_parts(model) if isinstance(model, str) else None
    return parts[0] if parts and len(parts) > 1 else None


def load_nominal(folder: str | Path, config: Mapping[str, Any]) -> Model:
    """Load the nominal model named by ``config['model']`` (relative to campaign.yaml).

    Raises
    ------
    CampaignError
        If the model file is invalid (wrapping ``calib.model.ModelError``: also a file over
        :data:`MAX_MODEL_BYTES`, YAML aliases, deep nesting, a duplicate key) or is for
        another robot than ``config['robot']``; or, as :func:`load_config` does, if it is a
        symbolic link or outside the campaign folder.
    """
    root = Path(folder)
    where = _check_model_path(root, config["model"])
    if where is not None:
        raise CampaignError(where[1], file=where[0])
    path = _model_path(root, config)
    try:
        model = load_model(path)
    except ModelError as exc:
        raise CampaignError(f"{CONFIG_FILE}: model {_q(config['model'])}: {exc}", file=CONFIG_FILE) from None
    if model.robot != config["robot"]:
        raise CampaignError(
            f"{CONFIG_FILE}: robot is {_q(config['robot'])} but model {_q(config['model'])} is for {_q(model.robot)}",
            file=CONFIG_FILE,
        )
    return model


def iso_settings(config: Mapping[str, Any]) -> dict[str, Any] | None:
    """campaign.yaml's ``iso:`` block with its lengths in mm (Φ_W), or None without one.

    Keys: ``centre``, ``half_size`` (lists of 3, mm), ``cycles``, ``gamma`` (deg).
    """
    if "iso" not in config:
        return None
    factor = LENGTH_TO_MM[config["units"]["length"]]
    iso = config["iso"]
    return {
        "centre": [float(v) * factor for v in iso["centre"]],
        "half_size": [float(v) * factor for v in iso["half_size"]],
        "cycles": int(iso["cycles"]),
        "gamma": float(iso["gamma"]),
    }


def _without_unknown_keys(data: Any, schema: Mapping[str, Any]) -> Any:
    """``data`` without the keys the schema does not know (where it has ``properties`` and
    allows no others), at every level it describes."""
    if not (isinstance(data, dict) and isinstance(schema, Mapping) and isinstance(schema.get("properties"), Mapping)):
        return data
    known = schema["properties"]
    closed = schema.get("additionalProperties", True) is False
    return {k: _without_unknown_keys(v, known.get(k, {})) for k, v in data.items() if k in known or not closed}


def _config_ignoring_unknown_keys(root: Path) -> dict[str, Any] | None:
    """campaign.yaml as :func:`load_config` reads it but with its unknown keys left out, or
    None if it has other problems too (then nothing after it can be checked)."""
    try:
        config = _without_unknown_keys(_read_yaml(root / CONFIG_FILE), _schema())
        _validate_config(config)
    except CampaignError:
        return None
    if _check_config_names(config) or _check_finite(config) or _check_model_path(root, config["model"]):
        return None
    config.setdefault("name", root.resolve().name)
    return config


# --------------------------------------------------------------------------------------
# The typed view
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Units:
    """``units``: the units the raw files are written in.

    Attributes
    ----------
    length : str
        A key of :data:`calib.campaign.LENGTH_TO_MM` (``mm``, ``m``, ``in``).
    angle : str
        A key of :data:`calib.campaign.ANGLE_TO_DEG` (``deg``, ``rad``).
    """

    length: str
    angle: str


@dataclass(frozen=True)
class TrackerMPE:
    """``tracker.mpe``: the tracker's maximum permissible error of a point, ±(a + b·d), k = 2.

    Attributes
    ----------
    a_um : float
        The constant part, µm.
    b_um_per_m : float
        The part per metre of distance d from the tracker, µm/m.
    """

    a_um: float
    b_um_per_m: float


@dataclass(frozen=True)
class TrackerInfo:
    """``tracker``: the instrument, each key None when campaign.yaml leaves it out.

    ``make``, ``model``, ``serial`` and ``certificate`` are free text; ``calibration_due`` a
    date ``YYYY-MM-DD``; ``mpe`` its maximum permissible error (:class:`TrackerMPE`).
    """

    make: str | None = None
    model: str | None = None
    serial: str | None = None
    certificate: str | None = None
    calibration_due: str | None = None
    mpe: TrackerMPE | None = None

    @classmethod
    def from_mapping(cls, tracker: Mapping[str, Any]) -> TrackerInfo:
        mpe = tracker.get("mpe")
        return cls(**{**tracker, "mpe": None if mpe is None else TrackerMPE(**{k: float(v) for k, v in mpe.items()})})


@dataclass(frozen=True)
class CertificateInfo:
    """``certificate``: who and where, for the certificate page; each None when not given."""

    customer: str | None = None
    location: str | None = None
    operator: str | None = None
    approver: str | None = None


@dataclass(frozen=True)
class TrackerExport:
    """``tracker_export``: field delimiter and decimal mark of the ``*.tracker.csv`` files."""

    delimiter: str
    decimal: str


@dataclass(frozen=True)
class Targets:
    """``targets``: the target names the tracker exports use.

    Attributes
    ----------
    world : tuple of 3 str
        The world nests, in the order PW1, PW2, PW3 of docs/MODEL.md.
    plate : str
        Glob matching the bottom-plate spot names (``PLATE*``).
    origin, base, tool : str
        The origin nest, the SMR on the base (guide) and the tool SMR.
    """

    world: tuple[str, ...]
    plate: str
    origin: str
    base: str
    tool: str


@dataclass(frozen=True)
class IsoBox:
    """``iso``: the ISO 9283 test box in the world frame, as written (lengths in ``units.length``).

    Attributes
    ----------
    centre, half_size : tuple of 3 float
        Centre and half-sizes of the box, in ``units.length`` (:func:`iso_settings` gives mm).
    cycles : int
        Cycles of the ISO path.
    gamma : float
        Tool roll of the ISO path, degrees.
    """

    centre: tuple[float, ...]
    half_size: tuple[float, ...]
    cycles: int
    gamma: float


@dataclass(frozen=True)
class Acceptance:
    """``acceptance``: the campaign's limits of the after-calibration ISO 9283 figures, mm.

    Each is None when campaign.yaml leaves it out (:mod:`calib.iso.acceptance` has the defaults);
    ``rule`` is the decision rule, ``guarded`` or ``simple``.
    """

    max_APA: float | None = None
    max_RPA: float | None = None
    max_RP: float | None = None
    rule: str | None = None


@dataclass(frozen=True)
class CampaignConfig:
    """campaign.yaml as a typed object: one field per top-level key of its schema.

    Built from the mapping :func:`load_config` returns (validated, defaults filled) by
    :meth:`from_mapping`; :meth:`as_dict` gives that mapping back. Values are as written, in
    the campaign's units; the properties convert them.

    Attributes
    ----------
    name, robot, model : str
        Campaign name (the folder's unless campaign.yaml says otherwise), robot name, and
        the nominal model file relative to campaign.yaml.
    units : Units
    smr_diameter : float
        SMR ball diameter, in ``units.length``.
    tracker_export : TrackerExport
    targets : Targets
    nests : dict of str to dict of str to tuple of str
        Mechanism -> link -> the nests fixed to it, in frame order (do not mutate).
    robot_serial : str or None
        Serial of the robot measured; None when campaign.yaml gives none.
    tracker : TrackerInfo or None
        None when campaign.yaml has no ``tracker:``.
    iso : IsoBox or None
        None when campaign.yaml has no ``iso:``.
    acceptance : Acceptance
        The ISO acceptance limits campaign.yaml gives (``acceptance: {}`` by default).
    certificate : CertificateInfo or None
        None when campaign.yaml has no ``certificate:``.
    """

    name: str
    robot: str
    model: str
    units: Units
    smr_diameter: float
    tracker_export: TrackerExport
    targets: Targets
    nests: dict[str, dict[str, tuple[str, ...]]]
    robot_serial: str | None = None
    tracker: TrackerInfo | None = None
    iso: IsoBox | None = None
    acceptance: Acceptance = Acceptance()
    certificate: CertificateInfo | None = None

    @classmethod
    def from_mapping(cls, config: Mapping[str, Any]) -> CampaignConfig:
        """The typed view of ``config``, a mapping as :func:`load_config` returns it."""
        tracker, iso, acceptance = config.get("tracker"), config.get("iso"), config.get("acceptance", {})
        return cls(
            name=str(config["name"]),
            robot=str(config["robot"]),
            model=str(config["model"]),
            units=Units(**config["units"]),
            smr_diameter=float(config["smr_diameter"]),
            tracker_export=TrackerExport(**config["tracker_export"]),
            targets=Targets(**{**config["targets"], "world": tuple(config["targets"]["world"])}),
            nests={m: {link: tuple(names) for link, names in links.items()} for m, links in config["nests"].items()},
            robot_serial=config.get("robot_serial"),
            tracker=None if tracker is None else TrackerInfo.from_mapping(tracker),
            iso=None
            if iso is None
            else IsoBox(
                centre=tuple(float(v) for v in iso["centre"]),
                half_size=tuple(float(v) for v in iso["half_size"]),
                cycles=int(iso["cycles"]),
                gamma=float(iso["gamma"]),
            ),
            acceptance=Acceptance(
                rule=acceptance.get("rule"), **{k: float(v) for k, v in acceptance.items() if k != "rule"}
            ),
            certificate=None if config.get("certificate") is None else CertificateInfo(**config["certificate"]),
        )

    def as_dict(self) -> dict[str, Any]:
        """The plain mapping (dicts, lists, no None) that :func:`load_config` returns."""
        plain = _plain(self)
        assert isinstance(plain, dict)
        return plain

    @property
    def length_to_mm(self) -> float:
        """Factor from ``units.length`` to mm."""
        return LENGTH_TO_MM[self.units.length]

    @property
    def angle_to_deg(self) -> float:
        """Factor from ``units.angle`` to degrees."""
        return ANGLE_TO_DEG[self.units.angle]

    @property
    def smr_radius_mm(self) -> float:
        """Radius of the SMR in mm (:func:`calib.campaign.smr_radius_mm`)."""
        return smr_radius(self.smr_diameter, self.units.length)


def _plain(value: Any) -> Any:
    """``value`` with dataclasses as dicts (their None fields left out) and tuples as lists."""
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(v) for f in fields(value) if (v := getattr(value, f.name)) is not None}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def load_campaign_config(folder: str | Path) -> CampaignConfig:
    """campaign.yaml of a campaign folder as a :class:`CampaignConfig`.

    Raises
    ------
    CampaignError
        As :func:`load_config` does.
    """
    return CampaignConfig.from_mapping(load_config(folder))
