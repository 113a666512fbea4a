"""Reading a measurement campaign folder (the campaign format, CAMPAIGN.md) into tables.

The campaign folder is written by the people who measure and only ever read here. Every
problem found in it is reported as a :class:`CampaignError` whose message names the file
(relative to the campaign folder), the line where there is one, and what is wrong, so that
the person who measured can fix the file without reading this code. No data file is ever
silently ignored: a file or folder the reader does not know is an error.

Sessions live in the folders ``world/`` (nests, plate, origin, guide), ``joints/``
(sweeps), ``links/`` (link sessions), ``tool/`` (end-effector sessions: the tool SMR at
poses over the working volume) and ``iso/<model>/`` (ISO 9283 runs).

Every session but ``world/nests`` may hold *reference shots*: rows of a world nest
(``targets.world``) whose ``pose`` is empty. They are not robot poses; a session table keeps
them with ``reference`` True (see :func:`read_session`), and :func:`pose_rows` /
:func:`reference_rows` are the one way to tell the two apart.

Public API
----------
load_config(folder) -> dict
    ``campaign.yaml``, validated against ``workflow/schemas/campaign.schema.yaml``, defaults filled.
discover_sessions(folder) -> list[SessionRef]
    The sessions, found from the file names.
read_session(ref, config) -> pandas.DataFrame
    One session table (columns of ARCHITECTURE.md "Campaign tables"), in mm and degrees.
pose_rows(table), reference_rows(table) -> pandas.DataFrame
    The shots at robot poses (ordinary shots) and the reference shots of a session table.
read_campaign(folder) -> Campaign
    All of the above, plus the nominal model.
"""

from __future__ import annotations

import copy
import csv
import datetime as dt
import difflib
import fnmatch
import functools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import jsonschema
import numpy as np
import pandas as pd
import yaml

from calib.kinematics import PROXIMAL
from calib.model import JOINTS, Model, ModelError, load_model

__all__ = [
    "ANGLE_TO_DEG",
    "COLUMNS",
    "CONFIG_FILE",
    "ISO_COLUMNS",
    "KINDS",
    "LENGTH_TO_MM",
    "PROXIMAL_JOINTS",
    "SCHEMA_PATH",
    "UNITS",
    "Campaign",
    "CampaignError",
    "SessionRef",
    "discover_sessions",
    "iso_settings",
    "smr_radius_mm",
    "load_config",
    "load_nominal",
    "pose_rows",
    "read_campaign",
    "read_session",
    "reference_rows",
]

CONFIG_FILE = "campaign.yaml"
#: the one schema of campaign.yaml, shared with the workflow's validate() (project layout)
SCHEMA_PATH = Path(__file__).resolve().parents[1] / "workflow" / "schemas" / "campaign.schema.yaml"

LENGTH_TO_MM = {"mm": 1.0, "m": 1000.0, "in": 25.4}
ANGLE_TO_DEG = {"deg": 1.0, "rad": 180.0 / math.pi}

#: The proximal joints ``(q_a, q_c)`` of each mechanism, by name: the ones a sweep drives.
#: Derived from :data:`calib.kinematics.PROXIMAL` (column indices into q1 … q6), never restated.
PROXIMAL_JOINTS: dict[str, tuple[str, str]] = {
    mechanism: (JOINTS[qa], JOINTS[qc]) for mechanism, (qa, qc) in PROXIMAL.items()
}
ISO_MODELS = ("nominal", "calibrated")
#: Session kinds, as in the ``kind`` column.
KINDS = ("nests", "plate", "origin", "guide", "sweep", "link", "tool", "iso")
# The top-level folders of a campaign, in the order CAMPAIGN.md lists them.
_SESSION_FOLDERS = ("world", "joints", "links", "tool", "iso")
# `pose` of a reference shot: a placeholder only, so that the column stays int64; reference
# shots are selected by the `reference` column (reference_rows), never by this value.
_REFERENCE_POSE = -1

_TRACKER_REQUIRED = ("pose", "target", "x", "y", "z")
_TRACKER_OPTIONAL = ("time", "sigma")
_ROBOT_COLUMNS = ("pose", *JOINTS)
_ISO_LOG_COLUMNS = ("cycle", "point", "cmd_x", "cmd_y", "cmd_z")

#: Columns of every session table, in order.
COLUMNS = ("session", "kind", "pose", "target", "x", "y", "z", "sigma", "time", "line", "reference", "log_line",
           *JOINTS)
#: Columns of an ``iso`` session table, in order.
ISO_COLUMNS = (*COLUMNS, *_ISO_LOG_COLUMNS)

#: Unit of every session-table column ("" for the dimensionless ones).
UNITS: dict[str, str] = {
    **dict.fromkeys(ISO_COLUMNS, ""),
    **dict.fromkeys(("x", "y", "z", "sigma", "q1", "cmd_x", "cmd_y", "cmd_z"), "mm"),
    **dict.fromkeys(JOINTS[1:], "deg"),
}

# A tracker export must never be misread: Python's float() also takes "1_0", "nan", "inf",
# so numbers are matched strictly first.
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_INT64_MIN, _INT64_MAX = int(np.iinfo(np.int64).min), int(np.iinfo(np.int64).max)
_ISO_POINT = re.compile(r"P[1-9]")
#: Field delimiters that exports commonly use; a header split on the wrong one gets a hint.
_USUAL_DELIMITERS = (";", ",", "\t")
_MAX_PROBLEMS = 20  # enough to fix a file in one go, short enough to read


class CampaignError(ValueError):
    """A campaign folder that does not follow CAMPAIGN.md.

    The message has one line per problem, each ``<file>[ line <n>]: <what is wrong>``.

    Attributes
    ----------
    problems : list of str
        The problem lines of the message.
    file : str or None
        File (relative to the campaign folder) of the first problem.
    line : int or None
        1-based physical line of the first problem, if it has one.
    """

    def __init__(self, problems: str | Iterable[str], *, file: str | None = None, line: int | None = None):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        self.file = file
        self.line = line
        shown = self.problems[:_MAX_PROBLEMS]
        if len(self.problems) > _MAX_PROBLEMS:
            shown.append(f"… and {len(self.problems) - _MAX_PROBLEMS} more problems")
        super().__init__("\n".join(shown))


def _where(file: str, line: int | None = None) -> str:
    return file if line is None else f"{file} line {line}"


def _a(word: str) -> str:
    """``word`` with its indefinite article ("an iso", "a tool"), for the session kinds."""
    return f"{'an' if word[:1] in tuple('aeiou') else 'a'} {word}"


class _Problems:
    """Collects problems so that one run reports all of them, not only the first."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.first: tuple[str | None, int | None] = (None, None)

    def add(self, file: str, line: int | None, text: str) -> None:
        if not self.messages:
            self.first = (file, line)
        self.messages.append(f"{_where(file, line)}: {text}")

    def extend(self, error: CampaignError) -> None:
        if not self.messages:
            self.first = (error.file, error.line)
        self.messages.extend(error.problems)

    def raise_if_any(self) -> None:
        if self.messages:
            raise CampaignError(self.messages, file=self.first[0], line=self.first[1])


# --------------------------------------------------------------------------------------
# campaign.yaml
# --------------------------------------------------------------------------------------


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (PyYAML silently keeps the last one)."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        line = key_node.start_mark.line + 1
        if key in seen:
            raise CampaignError(
                f"{CONFIG_FILE} line {line}: duplicate key {key!r} (first on line {seen[key]})",
                file=CONFIG_FILE,
                line=line,
            )
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.load(path.read_text(encoding="utf-8-sig"), Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise CampaignError(
            f"{_where(CONFIG_FILE, line)}: not valid YAML: {problem}", file=CONFIG_FILE, line=line
        ) from None


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    schema = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def _properties_with_defaults(validator, properties, instance, schema):  # noqa: ANN001
    # Same behaviour as snakemake's validate(set_default=True): fill a missing key from its
    # `default` before validating it, so nested defaults inside a defaulted mapping apply too.
    if validator.is_type(instance, "object"):
        for name, subschema in properties.items():
            if isinstance(subschema, dict) and "default" in subschema:
                instance.setdefault(name, copy.deepcopy(subschema["default"]))
    yield from jsonschema.Draft202012Validator.VALIDATORS["properties"](validator, properties, instance, schema)


_DefaultingValidator = jsonschema.validators.extend(
    jsonschema.Draft202012Validator, {"properties": _properties_with_defaults}
)

_TYPE_WORDS = {
    "object": "a mapping",
    "array": "a list",
    "string": "text",
    "number": "a number",
    "integer": "an integer",
    "boolean": "true or false",
}


def _key_path(path: Iterable[Any]) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _describe_schema_error(error: jsonschema.ValidationError) -> list[str]:
    """Messages a person editing campaign.yaml can act on, one per problem."""
    path = _key_path(error.absolute_path)
    where = f"in {path}" if path else "at top level"
    value = error.instance
    kind = error.validator
    if kind == "additionalProperties":
        known = list(error.schema.get("properties", {}))
        out = []
        for key in (k for k in value if k not in known):
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (known keys: {', '.join(known)})"
            out.append(f"unknown key {key!r} {where}{hint}")
        return out
    if kind == "required":
        return [f"missing key {key!r} {where}" for key in error.validator_value if key not in value]
    label = path or "top level"
    if kind == "type":
        expected = error.validator_value
        words = " or ".join(_TYPE_WORDS.get(t, t) for t in ([expected] if isinstance(expected, str) else expected))
        hint = " (quote it to keep it as text)" if expected == "string" else ""
        return [f"{label}: expected {words}, got {value!r}{hint}"]
    if kind == "enum":
        return [f"{label}: {value!r} is not one of {', '.join(map(str, error.validator_value))}"]
    if kind in ("minItems", "maxItems"):
        schema = error.schema
        lo, hi = schema.get("minItems"), schema.get("maxItems")
        count = f"exactly {lo}" if lo == hi else (f"at least {lo}" if kind == "minItems" else f"at most {hi}")
        return [f"{label}: expected {count} items, got {len(value)}"]
    if kind == "uniqueItems":
        return [f"{label}: lists a name more than once: {value!r}"]
    if kind == "minLength":
        return [f"{label}: must not be empty"]
    if kind == "maxLength":
        return [f"{label}: must be a single character, got {value!r}"]
    if kind == "pattern":
        return [f"{label}: {value!r} must be one word (no spaces)"]
    if kind == "exclusiveMinimum":
        return [f"{label}: must be > {error.validator_value}, got {value!r}"]
    if kind == "minimum":
        return [f"{label}: must be ≥ {error.validator_value}, got {value!r}"]
    if kind == "minProperties":
        keys = ", ".join(error.schema.get("properties", {}))
        return [f"{label}: must not be empty (keys: {keys})"]
    return [f"{label}: {error.message}"]


def _validate_config(data: Any) -> None:
    """Validate against the schema, filling defaults in place; raise with every problem."""
    errors = sorted(
        _DefaultingValidator(_schema()).iter_errors(data),
        key=lambda e: (_key_path(e.absolute_path), e.validator),
    )
    messages = list(dict.fromkeys(m for e in errors for m in _describe_schema_error(e)))
    if messages:
        raise CampaignError([f"{CONFIG_FILE}: {m}" for m in messages], file=CONFIG_FILE)


def _check_config_names(config: Mapping[str, Any]) -> list[str]:
    """Cross-key checks that the schema cannot express."""
    problems = []
    export = config["tracker_export"]
    if export["delimiter"] == export["decimal"]:
        problems.append(f"tracker_export: delimiter and decimal mark are both {export['delimiter']!r}")
    targets = config["targets"]
    owner = {targets[key]: f"targets.{key}" for key in ("origin", "base", "tool")}
    owner.update(dict.fromkeys(targets["world"], "targets.world"))
    # A nest fixed to two links (or also used as a world target) would make its shots ambiguous.
    for mechanism, links in config["nests"].items():
        for link, names in links.items():
            for name in names:
                here = f"nests.{mechanism}.{link}"
                if name in owner:
                    problems.append(f"{here}: nest {name!r} is already listed under {owner[name]}")
                else:
                    owner[name] = here
    return [f"{CONFIG_FILE}: {p}" for p in problems]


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
        If the file is missing, not YAML, has a duplicate, unknown or missing key, a value
        of the wrong type, or names a model file that does not exist.
    """
    root = Path(folder)
    path = root / CONFIG_FILE
    if not path.is_file():
        raise CampaignError(f"{CONFIG_FILE}: not found in {root} (every campaign folder has one)", file=CONFIG_FILE)
    config = _read_yaml(path)
    _validate_config(config)
    problems = _check_config_names(config)
    model_path = _model_path(root, config)
    if not model_path.is_file():
        problems.append(f"{CONFIG_FILE}: model: file {config['model']!r} not found (looked for {model_path})")
    if problems:
        raise CampaignError(problems, file=CONFIG_FILE)
    config.setdefault("name", root.resolve().name)
    return config


def _model_path(root: Path, config: Mapping[str, Any]) -> Path:
    # Relative to campaign.yaml, not to the working directory the pipeline runs in.
    return root / config["model"]


def load_nominal(folder: str | Path, config: Mapping[str, Any]) -> Model:
    """Load the nominal model named by ``config['model']`` (relative to campaign.yaml).

    Raises
    ------
    CampaignError
        If the model file is invalid (wrapping ``calib.model.ModelError``) or is for
        another robot than ``config['robot']``.
    """
    path = _model_path(Path(folder), config)
    try:
        model = load_model(path)
    except ModelError as exc:
        raise CampaignError(f"{CONFIG_FILE}: model {config['model']!r}: {exc}", file=CONFIG_FILE) from exc
    if model.robot != config["robot"]:
        raise CampaignError(
            f"{CONFIG_FILE}: robot is {config['robot']!r} but model {config['model']!r} is for {model.robot!r}",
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
    return {"centre": [float(v) * factor for v in iso["centre"]],
            "half_size": [float(v) * factor for v in iso["half_size"]],
            "cycles": int(iso["cycles"]), "gamma": float(iso["gamma"])}


def smr_radius_mm(config: Mapping[str, Any]) -> float:
    """Radius of the SMR (``smr_diameter`` / 2) in mm."""
    return float(config["smr_diameter"]) / 2.0 * LENGTH_TO_MM[config["units"]["length"]]


# --------------------------------------------------------------------------------------
# Discovery
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionRef:
    """One session of a campaign, found from its file names.

    Attributes
    ----------
    key : str
        Session key, the file path without ``.tracker.csv`` (``joints/m2_q4_b``, ``tool/ee1``).
    kind : str
        One of :data:`KINDS`.
    tracker_path : Path
        The tracker export.
    robot_path : Path or None
        The controller log; None for ``nests``, ``plate``, ``origin``.
    mechanism : str or None
        ``m1``/``m2`` for ``sweep`` and ``link`` sessions.
    joint : str or None
        The swept joint (``q2`` … ``q5``) of a ``sweep``.
    model : str or None
        ``nominal``/``calibrated`` for ``iso`` sessions.
    """

    key: str
    kind: str
    tracker_path: Path
    robot_path: Path | None = None
    mechanism: str | None = None
    joint: str | None = None
    model: str | None = None

    @property
    def tracker_name(self) -> str:
        """The tracker file relative to the campaign folder, as error messages name it."""
        return f"{self.key}.tracker.csv"

    @property
    def robot_name(self) -> str:
        """The controller log relative to the campaign folder."""
        return f"{self.key}.robot.csv"


_SUFFIXES = {".tracker.csv": "tracker", ".robot.csv": "robot"}
_MECHANISMS = " or ".join(PROXIMAL_JOINTS)
_WORLD_TRACKER_ONLY = ("nests", "plate", "origin")


def _ignored(entry: Path) -> bool:
    # Notes next to the data are welcome; anything else must be a session file.
    return entry.name.startswith(".") or entry.name.upper().startswith("README")


def _session_files(root: Path, folder: str, problems: _Problems) -> dict[str, dict[str, Path]]:
    """``stem -> {"tracker"|"robot": path}`` of ``root/folder``; anything else is a problem."""
    stems: dict[str, dict[str, Path]] = {}
    directory = root / folder
    for entry in sorted(directory.iterdir()):
        if _ignored(entry):
            continue
        rel = f"{folder}/{entry.name}"
        suffix = next((s for s in _SUFFIXES if entry.name.endswith(s)), None)
        if entry.is_dir():
            problems.add(rel, None, f"unexpected folder in {folder}/")
        elif suffix is None or entry.name == suffix:
            problems.add(rel, None, f"unknown file in {folder}/ (expected <name>.tracker.csv / <name>.robot.csv)")
        else:
            stems.setdefault(entry.name[: -len(suffix)], {})[_SUFFIXES[suffix]] = entry
    return stems


def _paired(folder: str, stem: str, files: Mapping[str, Path], problems: _Problems) -> bool:
    """Whether both files of a tracker + robot session are there (a problem otherwise)."""
    for have, need in (("tracker", "robot"), ("robot", "tracker")):
        if have in files and need not in files:
            problems.add(f"{folder}/{stem}.{have}.csv", None, f"no matching {folder}/{stem}.{need}.csv (both are needed)")
            return False
    return True


def _names(folder: str, stem: str, files: Mapping[str, Path]) -> str:
    return " and ".join(f"{folder}/{stem}.{role}.csv" for role in ("tracker", "robot") if role in files)


def _discover_world(root: Path, problems: _Problems) -> list[SessionRef]:
    folder = "world"
    if not (root / folder).is_dir():
        for stem in (*_WORLD_TRACKER_ONLY, "guide"):
            problems.add(f"{folder}/{stem}.tracker.csv", None, "missing (no world/ folder)")
        return []
    stems = _session_files(root, folder, problems)
    refs = []
    for stem in _WORLD_TRACKER_ONLY:
        files = stems.pop(stem, {})
        if "robot" in files:
            problems.add(f"{folder}/{stem}.robot.csv", None, f"unexpected file: {folder}/{stem} is tracker only")
        if "tracker" in files:
            refs.append(SessionRef(f"{folder}/{stem}", stem, files["tracker"]))
        else:
            problems.add(f"{folder}/{stem}.tracker.csv", None, "missing (every campaign needs it)")
    files = stems.pop("guide", {})
    if not files:
        problems.add(f"{folder}/guide.tracker.csv", None, "missing (every campaign needs it, with guide.robot.csv)")
    elif _paired(folder, "guide", files, problems):
        refs.append(SessionRef(f"{folder}/guide", "guide", files["tracker"], files["robot"]))
    for stem, files in stems.items():
        problems.add(
            _names(folder, stem, files),
            None,
            "unknown file in world/ (expected nests, plate, origin .tracker.csv and guide .tracker.csv + .robot.csv)",
        )
    return refs


def _discover_joints(root: Path, problems: _Problems) -> list[SessionRef]:
    folder = "joints"
    refs = []
    for stem, files in _session_files(root, folder, problems).items():
        names = _names(folder, stem, files)
        mechanism, _, rest = stem.partition("_")
        joint, _, tag = rest.partition("_")
        if mechanism not in PROXIMAL_JOINTS:
            problems.add(names, None, f"unknown mechanism {mechanism!r} (expected joints/<m>_<q>[_<tag>], m = {_MECHANISMS})")
        elif joint not in PROXIMAL_JOINTS[mechanism]:
            proximal = " or ".join(PROXIMAL_JOINTS[mechanism])
            what = f"{joint!r} is not a proximal joint of {mechanism}" if joint else "no joint in the name"
            problems.add(names, None, f"{what} (expected joints/{mechanism}_<q>[_<tag>], q = {proximal})")
        elif rest.endswith("_"):
            problems.add(names, None, "empty repeat tag (expected joints/<m>_<q>[_<tag>])")
        elif _paired(folder, stem, files, problems):
            refs.append(SessionRef(f"{folder}/{stem}", "sweep", files["tracker"], files["robot"], mechanism, joint))
    return refs


def _discover_links(root: Path, problems: _Problems) -> list[SessionRef]:
    folder = "links"
    refs = []
    for stem, files in _session_files(root, folder, problems).items():
        mechanism, sep, tag = stem.partition("_")
        if mechanism not in PROXIMAL_JOINTS:
            problems.add(
                _names(folder, stem, files), None,
                f"unknown mechanism {mechanism!r} (expected links/<m>[_<tag>], m = {_MECHANISMS})",
            )
        elif sep and not tag:
            problems.add(_names(folder, stem, files), None, "empty repeat tag (expected links/<m>[_<tag>])")
        elif _paired(folder, stem, files, problems):
            refs.append(SessionRef(f"{folder}/{stem}", "link", files["tracker"], files["robot"], mechanism))
    return refs


def _discover_tool(root: Path, problems: _Problems) -> list[SessionRef]:
    # Like ISO sessions, end-effector sessions may have any name: nothing is read from it.
    folder = "tool"
    return [SessionRef(f"{folder}/{stem}", "tool", files["tracker"], files["robot"])
            for stem, files in _session_files(root, folder, problems).items()
            if _paired(folder, stem, files, problems)]


def _discover_iso(root: Path, problems: _Problems) -> list[SessionRef]:
    refs = []
    for entry in sorted((root / "iso").iterdir()):
        if _ignored(entry):
            continue
        if not entry.is_dir() or entry.name not in ISO_MODELS:
            what = "folder" if entry.is_dir() else "file"
            problems.add(f"iso/{entry.name}", None, f"unknown {what} in iso/ (expected folders {' and '.join(ISO_MODELS)})")
            continue
        folder = f"iso/{entry.name}"
        for stem, files in _session_files(root, folder, problems).items():
            if _paired(folder, stem, files, problems):
                refs.append(SessionRef(f"{folder}/{stem}", "iso", files["tracker"], files["robot"], model=entry.name))
    return refs


def _check_top_level(root: Path, problems: _Problems) -> None:
    """Folders other than the session folders, and CSV files outside them, are problems.

    A data file left where the reader does not look would otherwise be silently ignored.
    ``campaign.yaml``, the model file and notes (any file that is not ``*.csv``) may sit at
    the top level.
    """
    if not root.is_dir():
        return  # reported as missing world files (and campaign.yaml by load_config)
    folders = ", ".join(_SESSION_FOLDERS)
    places = ", ".join(f"{name}/" for name in _SESSION_FOLDERS[:-1]) + f" or {_SESSION_FOLDERS[-1]}/"
    for entry in sorted(root.iterdir()):
        if _ignored(entry):
            continue
        if entry.is_dir() and entry.name not in _SESSION_FOLDERS:
            problems.add(entry.name, None, f"unknown folder in the campaign folder (known folders: {folders})")
        elif entry.is_file() and entry.name.lower().endswith(".csv"):
            problems.add(entry.name, None, f"data file outside the session folders (session files belong in {places})")


def discover_sessions(folder: str | Path) -> list[SessionRef]:
    """Find the sessions of a campaign folder from its file names (CAMPAIGN.md).

    Hidden files and ``README*`` are ignored; every other file under ``world/``,
    ``joints/``, ``links/``, ``tool/`` and ``iso/`` must be a session file. At the top level,
    any other folder and any ``*.csv`` file is an error too; other files (``campaign.yaml``,
    the model file, notes) are left alone.

    Parameters
    ----------
    folder : str or Path
        The campaign folder.

    Returns
    -------
    list of SessionRef
        Sorted by key.

    Raises
    ------
    CampaignError
        Naming every missing world file, unknown file or folder, file without its pair, and
        sweep file whose joint is not a proximal joint of its mechanism.
    """
    root = Path(folder)
    problems = _Problems()
    _check_top_level(root, problems)
    refs = _discover_world(root, problems)
    optional = (("joints", _discover_joints), ("links", _discover_links), ("tool", _discover_tool),
                ("iso", _discover_iso))
    for sub, discover in optional:
        if (root / sub).is_dir():
            refs += discover(root, problems)
        elif (root / sub).exists():
            problems.add(sub, None, "expected a folder, found a file")
    problems.raise_if_any()
    return sorted(refs, key=lambda ref: ref.key)


# --------------------------------------------------------------------------------------
# Reading the CSV files
# --------------------------------------------------------------------------------------


@dataclass
class _Rows:
    """The data rows of one CSV file: header names and ``(physical line, fields)``.

    ``header_text`` and ``first_row_text`` are the raw header and first data line, kept to
    recognise a file written with another delimiter than the one it was read with.
    """

    name: str
    header: list[str]
    header_line: int
    header_text: str = ""
    rows: list[tuple[int, list[str]]] = field(default_factory=list)
    first_row_text: str = ""


def _read_text(path: Path, name: str) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CampaignError(f"{name}: missing file ({path})", file=name) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        # Tracker software on Windows writes its comment lines (°C, µm …) in a legacy code
        # page; the data itself is ASCII, so Latin-1 reads it right and never fails.
        return data.decode("latin-1")


def _read_rows(path: Path, name: str, delimiter: str) -> _Rows:
    """Split a CSV file into header and data rows, keeping physical 1-based line numbers."""
    text = _read_text(path, name)
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    table: _Rows | None = None
    for number, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = _split(line, delimiter)
        if table is None:
            table = _Rows(name, [f.lower() for f in fields], number, line)
        else:
            if not table.rows:
                table.first_row_text = line
            table.rows.append((number, fields))
    if table is None:
        raise CampaignError(f"{name}: empty file (no header row)", file=name)
    if not table.rows:
        raise CampaignError(f"{name} line {table.header_line}: empty file (header but no data rows)",
                            file=name, line=table.header_line)
    return table


def _split(line: str, delimiter: str) -> list[str]:
    return [f.strip() for f in next(csv.reader([line], delimiter=delimiter))]


def _yaml_char(char: str) -> str:
    """``char`` as a YAML flow scalar that reads back as itself (a tab needs double quotes)."""
    return '"\\t"' if char == "\t" else f"'{char}'"


def _other_delimiter(table: _Rows, required: tuple[str, ...], delimiter: str) -> str | None:
    """The usual delimiter other than ``delimiter`` that splits the header into ``required``."""
    for other in _USUAL_DELIMITERS:
        if other != delimiter and other in table.header_text:
            header = [f.lower() for f in _split(table.header_text, other)]
            if all(c in header for c in required):
                return other
    return None


def _delimiter_hint(table: _Rows, found: str, tracker: bool) -> str:
    """What to change when the file is ``found``-delimited (tracker export or controller log)."""
    what = "tab" if found == "\t" else repr(found)
    if not tracker:
        return f"looks like {what}-delimited: controller logs use ',' between fields and '.' as decimal mark"
    # The decimal mark cannot be the delimiter; otherwise a decimal comma in the data says ','.
    sample = _split(table.first_row_text, found) if table.first_row_text else []
    comma = found != "," and any(re.fullmatch(r"[+-]?\d*,\d+(?:[eE][+-]?\d+)?", f) for f in sample)
    decimal = "," if comma else "."
    return (f"looks like {what}-delimited: set tracker_export: "
            f"{{delimiter: {_yaml_char(found)}, decimal: {_yaml_char(decimal)}}} in {CONFIG_FILE}")


def _check_header(table: _Rows, required: Iterable[str], optional: Iterable[str], problems: _Problems,
                  *, delimiter: str = ",", tracker: bool = True) -> None:
    required, optional = tuple(required), tuple(optional)
    header, line = table.header, table.header_line
    missing = [c for c in required if c not in header]
    if missing:
        found = _other_delimiter(table, required, delimiter)
        if found is not None:
            # The whole header is one or a few unknown "columns": only the hint helps.
            word = "column" if len(missing) == 1 else "columns"
            problems.add(table.name, line, f"missing {word} {', '.join(map(repr, missing))} "
                                           f"(header: {', '.join(header)}): {_delimiter_hint(table, found, tracker)}")
            problems.raise_if_any()
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        problems.add(table.name, line, f"column {', '.join(map(repr, repeated))} appears more than once")
    if missing:
        word = "column" if len(missing) == 1 else "columns"
        problems.add(table.name, line, f"missing {word} {', '.join(map(repr, missing))} (header: {', '.join(header)})")
    unknown = [c for c in header if c not in required and c not in optional]
    if unknown:
        word = "column" if len(unknown) == 1 else "columns"
        problems.add(table.name, line, f"unknown {word} {', '.join(map(repr, unknown))} "
                                       f"(expected {', '.join(required + optional)})")
    problems.raise_if_any()


def _number_text(text: str, decimal: str) -> str | None:
    """``text`` with ``.`` as decimal mark if it is written as a plain number, else None."""
    other = "," if decimal == "." else "."
    if other in text:  # a thousands separator or the wrong export setting: refuse, don't guess
        return None
    text = text.replace(decimal, ".")
    return text if _NUMBER.fullmatch(text) else None


def _parse_float(text: str, decimal: str) -> float | None:
    """The finite number in ``text`` with decimal mark ``decimal``, None if it is not one.

    Text that is written as a number but overflows a float (``1e999``) is not one either.
    """
    number = _number_text(text, decimal)
    if number is None:
        return None
    value = float(number)
    return value if math.isfinite(value) else None


class _Columns:
    """Typed column values of a :class:`_Rows`, collecting a problem per bad cell."""

    def __init__(self, table: _Rows, problems: _Problems, decimal: str = ".", hint: str = "") -> None:
        self.table, self.problems, self.decimal = table, problems, decimal
        self.index = {c: i for i, c in enumerate(table.header)}
        self.lines = [line for line, _ in table.rows]
        self.good = [True] * len(table.rows)
        for k, (_, fields) in enumerate(table.rows):
            if len(fields) != len(table.header):
                count = f"{len(fields)} fields, the header on line {table.header_line} has {len(table.header)}"
                self._bad(k, f"{count} ({hint})" if hint else count)

    def _bad(self, k: int, text: str) -> None:
        if self.good[k]:  # one problem per row is enough to find it
            self.problems.add(self.table.name, self.lines[k], text)
        self.good[k] = False

    def _cells(self, column: str) -> Iterable[tuple[int, str]]:
        i = self.index[column]
        for k, (_, fields) in enumerate(self.table.rows):
            if self.good[k]:
                yield k, fields[i]

    def floats(self, column: str, *, optional: bool = False, minimum: float | None = None) -> np.ndarray:
        out = np.full(len(self.table.rows), np.nan)
        if column not in self.index:
            return out
        for k, text in self._cells(column):
            if text == "" and optional:
                continue
            number = _number_text(text, self.decimal)
            value = None if number is None else float(number)
            if value is None:
                self._bad(k, f"column {column!r}: not a number: {text!r}" if text else f"column {column!r} is empty")
            elif not math.isfinite(value):  # 1e999 overflows to inf
                self._bad(k, f"column {column!r}: not a finite number: {text!r}")
            elif minimum is not None and value < minimum:
                self._bad(k, f"column {column!r}: must be ≥ {minimum:g}, got {text!r}")
            else:
                out[k] = value
        return out

    def ints(self, column: str, *, minimum: int | None = None, blank: np.ndarray | None = None,
             blank_value: int = 0, empty_hint: str = "") -> np.ndarray:
        """Integer cells; rows where ``blank`` is True are empty by design and get ``blank_value``.

        ``empty_hint`` says, in the problem of any other empty cell, why it may not be empty.
        """
        out = np.zeros(len(self.table.rows), dtype=np.int64)
        for k, text in self._cells(column):
            if blank is not None and blank[k]:
                out[k] = blank_value
            elif not text:
                self._bad(k, f"column {column!r} is empty" + (f" ({empty_hint})" if empty_hint else ""))
            elif not _INTEGER.fullmatch(text):
                self._bad(k, f"column {column!r}: not an integer: {text!r}")
            elif not _INT64_MIN <= int(text) <= _INT64_MAX:  # would not fit the int64 column
                self._bad(k, f"column {column!r}: integer too large: {text!r}")
            elif minimum is not None and int(text) < minimum:
                self._bad(k, f"column {column!r}: must be ≥ {minimum}, got {text!r}")
            else:
                out[k] = int(text)
        return out

    def strings(self, column: str, *, pattern: re.Pattern | None = None, what: str = "") -> list[str]:
        out = [""] * len(self.table.rows)
        if column not in self.index:
            return out
        for k, text in self._cells(column):
            if pattern is not None and not pattern.fullmatch(text):
                self._bad(k, f"column {column!r}: {text!r} is not {what}" if text else f"column {column!r} is empty")
            else:
                out[k] = text
        return out

    def times(self, column: str) -> list[str]:
        out = self.strings(column)
        for k, text in enumerate(out):
            if text and self.good[k]:
                try:
                    dt.datetime.fromisoformat(text)
                except ValueError:
                    self._bad(k, f"column {column!r}: not an ISO 8601 time: {text!r}")
        return out

    def keep(self) -> np.ndarray:
        """Indices of the rows without any problem."""
        return np.flatnonzero(self.good)


def _reference_mask(ref: SessionRef, cols: _Columns, config: Mapping[str, Any]) -> np.ndarray:
    """Which rows are reference shots: a world nest with an empty ``pose`` (not in world/nests).

    Read from the raw cells, before the columns are validated, so that the problems of a
    file keep their order (column by column) whether or not it has reference shots.
    """
    if ref.kind == "nests":  # the session that defines the world frame has none
        return np.zeros(len(cols.lines), dtype=bool)
    world = set(config["targets"]["world"])
    return np.array([pose == "" and target in world
                     for pose, target in zip(cols.strings("pose"), cols.strings("target"))], dtype=bool)


def _empty_pose_hint(ref: SessionRef, config: Mapping[str, Any]) -> str:
    """Why ``pose`` may not be empty on a row that is not a reference shot."""
    if ref.kind == "nests":
        return ("world/nests shots need a pose counter: this session defines the world frame; "
                "reference shots belong to the other sessions")
    return f"only reference shots of the world nests {', '.join(config['targets']['world'])} may leave it empty"


def _read_tracker(ref: SessionRef, config: Mapping[str, Any]) -> pd.DataFrame:
    """Tracker shots: pose, target, x, y, z, sigma (mm), time, line, reference."""
    export = config["tracker_export"]
    mm = LENGTH_TO_MM[config["units"]["length"]]
    problems = _Problems()
    table = _read_rows(ref.tracker_path, ref.tracker_name, export["delimiter"])
    _check_header(table, _TRACKER_REQUIRED, _TRACKER_OPTIONAL, problems, delimiter=export["delimiter"])
    cols = _Columns(table, problems, export["decimal"])
    reference = _reference_mask(ref, cols, config)
    shots = pd.DataFrame({
        "pose": cols.ints("pose", blank=reference, blank_value=_REFERENCE_POSE,
                          empty_hint=_empty_pose_hint(ref, config)),
        "target": cols.strings("target", pattern=re.compile(r"\S+"), what="a target name"),
        **{axis: cols.floats(axis) * mm for axis in ("x", "y", "z")},
        "sigma": cols.floats("sigma", optional=True, minimum=0.0) * mm,
        "time": cols.times("time"),
        "line": np.asarray(cols.lines, dtype=np.int64),
        "reference": reference,
    })
    problems.raise_if_any()
    return shots


def _read_robot(ref: SessionRef, config: Mapping[str, Any]) -> pd.DataFrame:
    """Controller log: pose, q1 (mm), q2 … q6 (deg), log line; iso logs also cycle … cmd_z."""
    units = config["units"]
    mm, deg = LENGTH_TO_MM[units["length"]], ANGLE_TO_DEG[units["angle"]]
    iso = ref.kind == "iso"
    problems = _Problems()
    # The controller writes the log, not the tracker software: always "," and ".".
    if ref.robot_path is None:
        raise CampaignError([f"{ref.robot_name}: missing ({_a(ref.kind)} session needs its controller log)"])
    table = _read_rows(ref.robot_path, ref.robot_name, ",")
    _check_header(table, _ROBOT_COLUMNS + (_ISO_LOG_COLUMNS if iso else ()), (), problems,
                  delimiter=",", tracker=False)
    cols = _Columns(table, problems, hint="controller logs use ',' between fields and '.' as decimal mark")
    log: dict[str, Any] = {"pose": cols.ints("pose"), "q1": cols.floats("q1") * mm}
    log.update({q: cols.floats(q) * deg for q in JOINTS[1:]})
    if iso:
        log["cycle"] = cols.ints("cycle", minimum=1)
        log["point"] = cols.strings("point", pattern=_ISO_POINT, what="an ISO point P1 … P9")
        log.update({c: cols.floats(c) * mm for c in ("cmd_x", "cmd_y", "cmd_z")})
    log["log_line"] = np.asarray(cols.lines, dtype=np.int64)
    problems.raise_if_any()
    return pd.DataFrame(log)


def _allowed_targets(ref: SessionRef, config: Mapping[str, Any]) -> tuple[Any, str]:
    """``(test(name) -> bool, description)`` of the targets a session may shoot."""
    targets = config["targets"]
    if ref.kind == "nests":
        names = set(targets["world"])
        return names.__contains__, f"world nests are {', '.join(targets['world'])}"
    if ref.kind == "plate":
        glob = targets["plate"]
        return (lambda name: fnmatch.fnmatchcase(name, glob)), f"plate spots match {glob!r}"
    single = {"origin": "origin", "guide": "base", "tool": "tool", "iso": "tool"}
    if ref.kind in single:
        key = single[ref.kind]
        return targets[key].__eq__, f"{_a(ref.kind)} session shoots targets.{key} = {targets[key]!r}"
    links = config["nests"].get(ref.mechanism)
    if not links:
        return (lambda name: False), f"campaign.yaml has no nests.{ref.mechanism}"
    nests = [n for names in links.values() for n in names]
    return set(nests).__contains__, f"nests of {ref.mechanism}: {', '.join(nests)}"


def _check_shots(ref: SessionRef, shots: pd.DataFrame, config: Mapping[str, Any]) -> None:
    """Known targets only, no shot twice, every world nest shot, not only reference shots.

    Reference shots are world nests by definition and each nest is shot several times, so
    neither the target nor the duplicate check applies to them.
    """
    problems = _Problems()
    known, description = _allowed_targets(ref, config)
    world = set(config["targets"]["world"])
    poses = shots[~shots["reference"]]
    if poses.empty:
        problems.add(ref.tracker_name, None, f"no shots besides reference shots ({description})")
    first: dict[tuple[int, str], int] = {}
    for pose, target, line in zip(poses["pose"], poses["target"], poses["line"]):
        if not known(target):
            # A world nest with a pose is the likeliest slip: a reference shot given a pose.
            hint = "; a reference shot of a world nest leaves 'pose' empty" if target in world else ""
            problems.add(ref.tracker_name, int(line), f"unknown target {target!r} ({description}{hint})")
        key = (int(pose), target)
        if key in first:
            problems.add(ref.tracker_name, int(line),
                         f"duplicate shot of target {target!r} at pose {pose} (lines {first[key]} and {line})")
        else:
            first[key] = int(line)
    if ref.kind == "nests":
        shot = set(shots["target"])
        for nest in config["targets"]["world"]:
            if nest not in shot:
                problems.add(ref.tracker_name, None, f"no shot of world nest {nest!r}")
    problems.raise_if_any()


def _shot_lines(lines: np.ndarray, rows: list[int]) -> str:
    """`` (6 shots, lines 17–22)`` for the shots of one pose; empty for a single shot."""
    if len(rows) == 1:
        return ""
    if rows[-1] - rows[0] == len(rows) - 1:  # consecutive data rows (comment lines may lie between)
        where = f"lines {lines[0]}–{lines[-1]}"
    else:
        shown = ", ".join(str(n) for n in lines[:5])
        where = f"lines {shown}" + (", …" if len(rows) > 5 else "")
    return f" ({len(rows)} shots, {where})"


def _join(ref: SessionRef, shots: pd.DataFrame, log: pd.DataFrame) -> pd.DataFrame:
    """Shots joined to their controller poses; poses on one side only are problems."""
    problems = _Problems()
    first: dict[int, int] = {}
    for pose, line in zip(log["pose"], log["log_line"]):
        if int(pose) in first:
            problems.add(ref.robot_name, int(line), f"duplicate pose {pose} (also on line {first[int(pose)]})")
        else:
            first[int(pose)] = int(line)
    problems.raise_if_any()
    shot_poses = set(shots["pose"].tolist())
    # One problem per missing pose, not per shot: a pose has one shot per nest.
    missing: dict[int, list[int]] = {}
    for k, pose in enumerate(shots["pose"].tolist()):
        if pose not in first:
            missing.setdefault(pose, []).append(k)
    lines = shots["line"].to_numpy()
    for pose, rows in missing.items():
        problems.add(ref.tracker_name, int(lines[rows[0]]),
                     f"pose {pose}{_shot_lines(lines[rows], rows)} is not in {ref.robot_name}")
    for pose, line in first.items():
        if pose not in shot_poses:
            problems.add(ref.robot_name, line, f"pose {pose} was never shot (not in {ref.tracker_name})")
    problems.raise_if_any()
    return shots.merge(log, on="pose", how="left", validate="many_to_one")


def _reference_log_values(kind: str) -> dict[str, Any]:
    """The controller-log columns of a reference shot: it was shot at no robot pose."""
    values: dict[str, Any] = {"log_line": 0, **dict.fromkeys(JOINTS, np.nan)}
    if kind == "iso":
        values.update(cycle=0, point="", **dict.fromkeys(("cmd_x", "cmd_y", "cmd_z"), np.nan))
    return values


def read_session(ref: SessionRef, config: Mapping[str, Any]) -> pd.DataFrame:
    """Read one session into its table (ARCHITECTURE.md, "Campaign tables").

    Parameters
    ----------
    ref : SessionRef
        From :func:`discover_sessions`.
    config : mapping
        From :func:`load_config` (validated, defaults filled).

    Returns
    -------
    pandas.DataFrame
        One row per tracker shot, columns :data:`COLUMNS` (:data:`ISO_COLUMNS` for
        ``iso``), lengths in mm and angles in degrees (:data:`UNITS`); q1 … q6 are NaN for
        tracker-only sessions. ``log_line`` is the pose's line in the controller log, so
        its order is the order the robot visited the poses in (0 where there is no log row).
        ``reference`` (bool) marks the reference shots: rows of a
        world nest whose ``pose`` is empty in the file. They have no controller-log row:
        ``pose`` is -1 (a placeholder, not a pose), q1 … q6 and ``cmd_*`` are NaN, ``cycle``
        is 0 and ``point`` is "". Rows are the shots at robot poses sorted by pose then line,
        followed by the reference shots sorted by line; select either with :func:`pose_rows`
        and :func:`reference_rows`, never by position or by the ``pose`` value. A session
        without reference shots has ``reference`` False throughout.

    Raises
    ------
    CampaignError
        Naming the file, the line and the problem: missing file or column, unknown column,
        non-number, non-integer or empty pose (other than a reference shot's), unknown
        target, duplicate shot, duplicate log pose, a shot pose not in the log, a log pose
        never shot, an empty file, a file of reference shots only.
    """
    shots = _read_tracker(ref, config)
    _check_shots(ref, shots, config)
    if ref.robot_path is None:
        table = shots.assign(log_line=0, **{q: np.nan for q in JOINTS})
    else:
        log = _read_robot(ref, config)
        table = _join(ref, shots[~shots["reference"]], log)
        references = shots[shots["reference"]]
        if not references.empty:  # (concatenating an empty frame would upset the dtypes)
            table = pd.concat([table, references.assign(**_reference_log_values(ref.kind))], ignore_index=True)
    table = table.assign(session=ref.key, kind=ref.kind)
    columns = list(ISO_COLUMNS if ref.kind == "iso" else COLUMNS)
    # False sorts first: the pose rows keep the order (and index) they had before reference shots.
    table = table.sort_values(["reference", "pose", "line"], kind="stable", ignore_index=True)[columns]
    return table.astype({**{c: "int64" for c in ("pose", "line", "log_line", "cycle") if c in columns},
                         "reference": bool})


def _reference_flags(table: pd.DataFrame) -> pd.Series:
    # A table from an artifact written before reference shots existed has no such column:
    # all of its rows are shots at robot poses.
    if "reference" not in table.columns:
        return pd.Series(False, index=table.index)
    return table["reference"].astype(bool)


def pose_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The ordinary shots of a session table: those at robot poses (``reference`` False).

    Parameters
    ----------
    table : pandas.DataFrame
        A session table (:func:`read_session`), also one read from an older artifact
        without the ``reference`` column (all of its rows are then pose rows).

    Returns
    -------
    pandas.DataFrame
        Those rows, all columns, in the table's order, index 0 … n-1.
    """
    return table[~_reference_flags(table)].reset_index(drop=True)


def reference_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The reference shots of a session table: world nests shot with an empty ``pose``.

    Parameters
    ----------
    table : pandas.DataFrame
        A session table (:func:`read_session`); one without the ``reference`` column (an
        older artifact) has no reference shots.

    Returns
    -------
    pandas.DataFrame
        Those rows, all columns, in the table's order, index 0 … n-1; their ``pose`` is a
        placeholder and their joints are NaN.
    """
    return table[_reference_flags(table)].reset_index(drop=True)


# --------------------------------------------------------------------------------------
# The whole campaign
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Campaign:
    """A campaign folder read into tables.

    Attributes
    ----------
    root : Path
        The campaign folder.
    name : str
        ``config['name']`` (the folder's name unless campaign.yaml says otherwise).
    config : dict
        campaign.yaml after schema validation, defaults filled.
    nominal : calib.model.Model
        The nominal model named by ``config['model']``.
    smr_radius : float
        SMR radius, mm.
    sessions : dict of str to pandas.DataFrame
        Session key -> table, sorted by key.
    refs : dict of str to SessionRef
        Session key -> its :class:`SessionRef`, same keys and order as ``sessions``.
    """

    root: Path
    name: str
    config: dict[str, Any]
    nominal: Model
    smr_radius: float
    sessions: dict[str, pd.DataFrame]
    refs: dict[str, SessionRef]

    @property
    def iso(self) -> dict[str, Any] | None:
        """The ISO 9283 box in mm (:func:`iso_settings`)."""
        return iso_settings(self.config)


def read_campaign(folder: str | Path) -> Campaign:
    """Read a whole campaign folder; the folder is only read, never written.

    Raises
    ------
    CampaignError
        With the problems of campaign.yaml, or of the file layout, or of every session
        (all sessions are read before raising, so one run lists everything to fix).
    """
    root = Path(folder)
    config = load_config(root)
    nominal = load_nominal(root, config)
    refs = discover_sessions(root)
    problems = _Problems()
    sessions = {}
    for ref in refs:
        try:
            sessions[ref.key] = read_session(ref, config)
        except CampaignError as exc:
            problems.extend(exc)
    problems.raise_if_any()
    smr_radius = smr_radius_mm(config)
    return Campaign(root, config["name"], config, nominal, smr_radius, sessions, {r.key: r for r in refs})
