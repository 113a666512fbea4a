"""Reading a measurement campaign folder (the campaign format, CAMPAIGN.md) into tables.

The campaign folder is written by the people who measure and only ever read here. Every
problem found in it is reported as a :class:`CampaignError` whose message names the file
(relative to the campaign folder), the line where there is one, and what is wrong, so that
the person who measured can fix the file without reading this code. No data file is ever
silently ignored: a file or folder the reader does not know is an error.

Sessions live in the folders ``world/`` (nests, plate, origin, guide), ``joints/``
(sweeps), ``links/`` (link sessions), ``tool/`` (end-effector sessions: the tool SMR at
poses over the working volume) and ``iso/<model>/`` (ISO 9283 runs).

Hostile or broken files
-----------------------
Whatever a file holds, reading it ends in a table or in a :class:`CampaignError`, never in
another exception, and memory stays linear in the size of the files read (bounded by the
limits below). Each limit is checked before the content it guards is read:

==============================  =======================  =====================================
what                            limit                    constant
==============================  =======================  =====================================
campaign.yaml                   1 MB                     :data:`MAX_CONFIG_BYTES`
the model file                  1 MB                     :data:`calib.model.MAX_MODEL_BYTES`
YAML nesting (both files)       20 levels                :data:`calib.model.MAX_YAML_DEPTH`
a tracker / controller CSV      200 MB                   :data:`MAX_DATA_BYTES`
one line of a CSV file          10,000 characters        :data:`MAX_LINE_CHARS`
lines of a CSV file             2,000,000                :data:`MAX_LINES`
a value quoted in a message     200 characters + "…"     :data:`calib.messages.QUOTE_LIMIT`
==============================  =======================  =====================================

* YAML aliases and anchors are refused in campaign.yaml and the model file (an alias bomb
  of 1 KB expands to gigabytes), as are duplicate keys and keys that are not text.
* The campaign folder must be self-contained: a symbolic link anywhere in it (campaign.yaml,
  the model file, a session file, a session folder) is refused, and so is a ``model:`` path
  that leaves the folder (absolute, or with ``..``). The model file may be in a sub-folder
  (``model: models/nominal.yaml``); that one folder is then allowed next to the session
  folders.
* A data file must be a readable regular file (not a folder, FIFO or device), and its header
  and data lines UTF-8 text without control characters (comment lines may hold anything, e.g.
  the °C of a legacy code page: they are skipped): a binary file is reported at its first
  bad line.
* Every message quotes file content through :mod:`calib.messages`: each value capped at 200
  characters, control characters (ESC, CR, NUL, DEL, C1, bidi marks) written as escapes.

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
import io
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

import jsonschema
import numpy as np
import pandas as pd

from calib._workflow import workflow_dir
from calib.kinematics import PROXIMAL
from calib.messages import clean, excerpt
from calib.messages import quote as _q
from calib.model import (
    JOINTS,
    MAX_MODEL_BYTES,
    MAX_YAML_DEPTH,
    FileProblem,
    Model,
    ModelError,
    decode_utf8,
    load_model,
    open_input,
    parse_yaml,
    read_input_bytes,
)

__all__ = [
    "ANGLE_TO_DEG",
    "COLUMNS",
    "CONFIG_FILE",
    "ISO_COLUMNS",
    "KINDS",
    "LENGTH_TO_MM",
    "MAX_CONFIG_BYTES",
    "MAX_DATA_BYTES",
    "MAX_LINES",
    "MAX_LINE_CHARS",
    "MAX_MODEL_BYTES",
    "MAX_YAML_DEPTH",
    "PROXIMAL_JOINTS",
    "SCHEMA_PATH",
    "UNITS",
    "Campaign",
    "CampaignError",
    "SessionRef",
    "check_campaign",
    "discover_sessions",
    "iso_settings",
    "load_config",
    "load_nominal",
    "pose_rows",
    "read_campaign",
    "read_session",
    "reference_rows",
    "smr_radius_mm",
]

CONFIG_FILE = "campaign.yaml"
#: the one schema of campaign.yaml, shared with the workflow's validate() (project layout)
# (calib._workflow: the repository's workflow/, or the copy inside an installed package)
SCHEMA_PATH = workflow_dir() / "workflow" / "schemas" / "campaign.schema.yaml"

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
COLUMNS = (
    "session",
    "kind",
    "pose",
    "target",
    "x",
    "y",
    "z",
    "sigma",
    "time",
    "line",
    "reference",
    "log_line",
    *JOINTS,
)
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
_KEPT_PROBLEMS = 1000  # problems kept (the rest only counted): a file bad on every row stays small

#: Largest campaign.yaml read, in bytes (a real one is about 1 KB).
MAX_CONFIG_BYTES = 1_000_000
#: Largest tracker export or controller log read, in bytes (the fixture's largest is 50 KB).
MAX_DATA_BYTES = 200_000_000
#: Longest line of a CSV file, in characters (a data row is under 200).
MAX_LINE_CHARS = 10_000
#: Most physical lines of a CSV file (header, comments and data rows together).
MAX_LINES = 2_000_000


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
    more : int
        Problems counted but not kept in ``problems`` (beyond the first thousand).

    Every problem line is passed through :func:`calib.messages.clean` (control characters
    escaped, length capped), so the message is safe to print whatever the files held.
    """

    def __init__(
        self, problems: str | Iterable[str], *, file: str | None = None, line: int | None = None, more: int = 0
    ):
        problems = [problems] if isinstance(problems, str) else list(problems)
        self.problems = [clean(p, newlines=False) for p in problems]
        self.file = file
        self.line = line
        self.more = more
        shown = self.problems[:_MAX_PROBLEMS]
        hidden = len(self.problems) + more - len(shown)
        if hidden > 0:
            shown.append(f"… and {hidden} more problems")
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
        self.more = 0  # problems beyond _KEPT_PROBLEMS, counted only
        self.first: tuple[str | None, int | None] = (None, None)

    def add(self, file: str, line: int | None, text: str) -> None:
        if not self.messages:
            self.first = (file, line)
        if len(self.messages) < _KEPT_PROBLEMS:
            self.messages.append(f"{_where(file, line)}: {text}")
        else:
            self.more += 1

    def extend(self, error: CampaignError) -> None:
        if not self.messages:
            self.first = (error.file, error.line)
        room = max(_KEPT_PROBLEMS - len(self.messages), 0)
        self.messages.extend(error.problems[:room])
        self.more += error.more + max(len(error.problems) - room, 0)

    def raise_if_any(self) -> None:
        if self.messages:
            raise CampaignError(self.messages, file=self.first[0], line=self.first[1], more=self.more)


# --------------------------------------------------------------------------------------
# campaign.yaml
# --------------------------------------------------------------------------------------


def _read_yaml(path: Path) -> Any:
    """campaign.yaml parsed by the guarded loader (calib.model.parse_yaml): no aliases, no
    deep nesting, no duplicate keys, at most MAX_CONFIG_BYTES, never a symbolic link."""
    try:
        return parse_yaml(decode_utf8(read_input_bytes(path, MAX_CONFIG_BYTES, follow_symlinks=False)), CONFIG_FILE)
    except FileProblem as exc:
        raise CampaignError(
            f"{_where(CONFIG_FILE, exc.line)}: {exc.problem}", file=CONFIG_FILE, line=exc.line
        ) from None


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    schema = parse_yaml(SCHEMA_PATH.read_text(encoding="utf-8"), "the campaign schema")
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def _properties_with_defaults(validator, properties, instance, schema):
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
            hint = f" (did you mean {_q(close[0])}?)" if close else f" (known keys: {', '.join(known)})"
            out.append(f"unknown key {_q(key)} {where}{hint}")
        return out
    if kind == "required":
        return [f"missing key {_q(key)} {where}" for key in error.validator_value if key not in value]
    label = path or "top level"
    if kind == "type":
        expected = error.validator_value
        words = " or ".join(_TYPE_WORDS.get(t, t) for t in ([expected] if isinstance(expected, str) else expected))
        hint = " (quote it to keep it as text)" if expected == "string" else ""
        return [f"{label}: expected {words}, got {_q(value)}{hint}"]
    if kind == "enum":
        return [f"{label}: {_q(value)} is not one of {', '.join(map(str, error.validator_value))}"]
    if kind in ("minItems", "maxItems"):
        schema = error.schema
        lo, hi = schema.get("minItems"), schema.get("maxItems")
        count = f"exactly {lo}" if lo == hi else (f"at least {lo}" if kind == "minItems" else f"at most {hi}")
        return [f"{label}: expected {count} items, got {len(value)}"]
    if kind == "uniqueItems":
        return [f"{label}: lists a name more than once: {_q(value)}"]
    if kind == "minLength":
        return [f"{label}: must not be empty"]
    if kind == "maxLength":
        return [f"{label}: must be a single character, got {_q(value)}"]
    if kind == "pattern":
        return [f"{label}: {_q(value)} must be one word (no spaces)"]
    if kind == "exclusiveMinimum":
        return [f"{label}: must be > {error.validator_value}, got {_q(value)}"]
    if kind == "minimum":
        return [f"{label}: must be ≥ {error.validator_value}, got {_q(value)}"]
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
        problems.append(f"tracker_export: delimiter and decimal mark are both {_q(export['delimiter'])}")
    targets = config["targets"]
    owner = {targets[key]: f"targets.{key}" for key in ("origin", "base", "tool")}
    owner.update(dict.fromkeys(targets["world"], "targets.world"))
    # A nest fixed to two links (or also used as a world target) would make its shots ambiguous.
    for mechanism, links in config["nests"].items():
        for link, names in links.items():
            for name in names:
                here = f"nests.{mechanism}.{link}"
                if name in owner:
                    problems.append(f"{here}: nest {_q(name)} is already listed under {owner[name]}")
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
        only_model = model_problem is not None and len(problems) == 1
        raise CampaignError(problems, file=model_problem[0] if only_model else CONFIG_FILE)
    config.setdefault("name", root.resolve().name)
    return config


def _check_finite(config: Any, path: str = "") -> list[str]:
    """A number in campaign.yaml that is .nan or .inf (the schema's number type admits them)."""
    if isinstance(config, dict):
        return [p for key, value in config.items() for p in _check_finite(value, f"{path}.{key}" if path else str(key))]
    if isinstance(config, list):
        return [p for k, value in enumerate(config) for p in _check_finite(value, f"{path}[{k}]")]
    if isinstance(config, float) and not math.isfinite(config):
        return [f"{CONFIG_FILE}: {path}: must be a finite number, got {config}"]
    return []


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


def key_folder(key: str) -> str:
    """The top-level folder of a session key: ``"joints/m2_q4_b"`` → ``"joints"``.

    Session keys are ``<folder>/<stem>`` (``iso/<model>/<stem>`` for ISO runs); this and
    :func:`key_mechanism` and :func:`key_iso_model` are the only code that takes them apart.
    """
    return key.partition("/")[0]


def key_mechanism(key: str) -> str | None:
    """``m1``/``m2`` for a sweep or link session key (``joints/m1_q2``, ``links/m2``), else None."""
    folder, _, stem = key.partition("/")
    if folder not in ("joints", "links"):
        return None
    return stem.partition("_")[0] or None


def key_iso_model(key: str) -> str | None:
    """``nominal``/``calibrated`` for an ISO session key (``iso/calibrated/s01``), else None."""
    parts = key.split("/")
    return parts[1] if parts[0] == "iso" and len(parts) >= 3 else None


_SUFFIXES = {".tracker.csv": "tracker", ".robot.csv": "robot"}
_MECHANISMS = " or ".join(PROXIMAL_JOINTS)
_WORLD_TRACKER_ONLY = ("nests", "plate", "origin")


def _ignored(entry: Path) -> bool:
    # Notes next to the data are welcome; anything else must be a session file.
    return entry.name.startswith(".") or entry.name.upper().startswith("README")


def _entries(root: Path, folder: str, problems: _Problems) -> list[Path]:
    """The entries of ``root/folder`` to look at, sorted: hidden files and README* skipped.

    A symbolic link (to a file or a folder) is a problem and left out: the campaign folder
    must hold its data, so that what was measured cannot change under it or point outside it.
    So is a name with a control character (it could not be named safely in a message), and
    a folder that cannot be listed.
    """
    directory = root / folder if folder else root
    try:
        listed = sorted(directory.iterdir())
    except OSError as exc:
        problems.add(folder or ".", None, f"cannot list the folder ({_reason(exc)})")
        return []
    out = []
    for entry in listed:
        if _ignored(entry):
            continue
        rel = f"{folder}/{entry.name}" if folder else entry.name
        try:
            link, is_dir = entry.is_symlink(), entry.is_dir()
        except OSError as exc:
            problems.add(rel, None, f"cannot be read ({_reason(exc)})")
            continue
        if link:
            what = "folder" if is_dir else "file"
            problems.add(rel, None, f"is a symbolic link; copy the {what} into the campaign folder instead")
        elif not entry.name.isprintable():
            problems.add(rel, None, "the name has a control character or undecodable bytes; rename it")
        else:
            out.append(entry)
    return out


def _reason(exc: OSError) -> str:
    return "permission denied" if isinstance(exc, PermissionError) else (exc.strerror or type(exc).__name__)


def _session_files(root: Path, folder: str, problems: _Problems) -> dict[str, dict[str, Path]]:
    """``stem -> {"tracker"|"robot": path}`` of ``root/folder``; anything else is a problem."""
    stems: dict[str, dict[str, Path]] = {}
    for entry in _entries(root, folder, problems):
        rel = f"{folder}/{entry.name}"
        suffix = next((s for s in _SUFFIXES if entry.name.endswith(s)), None)
        if entry.is_dir():
            problems.add(rel, None, f"unexpected folder in {folder}/")
        elif suffix is None or entry.name == suffix:
            problems.add(rel, None, f"unknown file in {folder}/ (expected <name>.tracker.csv / <name>.robot.csv)")
        elif not entry.is_file():
            problems.add(rel, None, "is not a regular file (a FIFO, socket or device); copy the data into a file")
        else:
            stems.setdefault(entry.name[: -len(suffix)], {})[_SUFFIXES[suffix]] = entry
    return stems


def _paired(folder: str, stem: str, files: Mapping[str, Path], problems: _Problems) -> bool:
    """Whether both files of a tracker + robot session are there (a problem otherwise)."""
    for have, need in (("tracker", "robot"), ("robot", "tracker")):
        if have in files and need not in files:
            if os.path.lexists(files[have].with_name(f"{stem}.{need}.csv")):
                return False  # there, but refused by _session_files (a symbolic link, a FIFO, a folder)
            problems.add(
                f"{folder}/{stem}.{have}.csv", None, f"no matching {folder}/{stem}.{need}.csv (both are needed)"
            )
            return False
    return True


def _names(folder: str, stem: str, files: Mapping[str, Path]) -> str:
    return " and ".join(f"{folder}/{stem}.{role}.csv" for role in ("tracker", "robot") if role in files)


def _discover_world(root: Path, problems: _Problems) -> list[SessionRef]:
    folder = "world"
    if (root / folder).is_symlink():
        return []  # reported by _check_top_level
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
        elif not os.path.lexists(root / folder / f"{stem}.tracker.csv"):  # (else refused by _session_files)
            problems.add(f"{folder}/{stem}.tracker.csv", None, "missing (every campaign needs it)")
    files = stems.pop("guide", {})
    if not files:
        if not os.path.lexists(root / folder / "guide.tracker.csv"):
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
        joint, _, _tag = rest.partition("_")
        if mechanism not in PROXIMAL_JOINTS:
            problems.add(
                names, None, f"unknown mechanism {_q(mechanism)} (expected joints/<m>_<q>[_<tag>], m = {_MECHANISMS})"
            )
        elif joint not in PROXIMAL_JOINTS[mechanism]:
            proximal = " or ".join(PROXIMAL_JOINTS[mechanism])
            what = f"{_q(joint)} is not a proximal joint of {mechanism}" if joint else "no joint in the name"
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
                _names(folder, stem, files),
                None,
                f"unknown mechanism {_q(mechanism)} (expected links/<m>[_<tag>], m = {_MECHANISMS})",
            )
        elif sep and not tag:
            problems.add(_names(folder, stem, files), None, "empty repeat tag (expected links/<m>[_<tag>])")
        elif _paired(folder, stem, files, problems):
            refs.append(SessionRef(f"{folder}/{stem}", "link", files["tracker"], files["robot"], mechanism))
    return refs


def _discover_tool(root: Path, problems: _Problems) -> list[SessionRef]:
    # Like ISO sessions, end-effector sessions may have any name: nothing is read from it.
    folder = "tool"
    return [
        SessionRef(f"{folder}/{stem}", "tool", files["tracker"], files["robot"])
        for stem, files in _session_files(root, folder, problems).items()
        if _paired(folder, stem, files, problems)
    ]


def _discover_iso(root: Path, problems: _Problems) -> list[SessionRef]:
    refs = []
    for entry in _entries(root, "iso", problems):
        if not entry.is_dir() or entry.name not in ISO_MODELS:
            what = "folder" if entry.is_dir() else "file"
            problems.add(
                f"iso/{entry.name}", None, f"unknown {what} in iso/ (expected folders {' and '.join(ISO_MODELS)})"
            )
            continue
        folder = f"iso/{entry.name}"
        for stem, files in _session_files(root, folder, problems).items():
            if _paired(folder, stem, files, problems):
                refs.append(SessionRef(f"{folder}/{stem}", "iso", files["tracker"], files["robot"], model=entry.name))
    return refs


def _check_top_level(root: Path, problems: _Problems, model_folder: str | None) -> None:
    """Folders other than the session folders, and CSV files outside them, are problems.

    A data file left where the reader does not look would otherwise be silently ignored.
    ``campaign.yaml``, the model file and notes (any file that is not ``*.csv``) may sit at
    the top level; ``model_folder`` (the folder of a model file in a sub-folder) is allowed
    too, and looked into for CSV files and symbolic links as well.
    """
    if not root.is_dir():
        return  # reported as missing world files (and campaign.yaml by load_config)
    folders = ", ".join(_SESSION_FOLDERS)
    places = ", ".join(f"{name}/" for name in _SESSION_FOLDERS[:-1]) + f" or {_SESSION_FOLDERS[-1]}/"
    outside = f"data file outside the session folders (session files belong in {places})"
    for entry in _entries(root, "", problems):
        if entry.is_dir() and entry.name == model_folder and entry.name not in _SESSION_FOLDERS:
            for inner in _entries(root, entry.name, problems):
                if inner.name.lower().endswith(".csv"):
                    problems.add(f"{entry.name}/{inner.name}", None, outside)
        elif entry.is_dir() and entry.name not in _SESSION_FOLDERS:
            hint = f" and {model_folder}/, the model file's" if model_folder else ""
            problems.add(entry.name, None, f"unknown folder in the campaign folder (known folders: {folders}{hint})")
        elif entry.is_file() and entry.name.lower().endswith(".csv"):
            problems.add(entry.name, None, outside)


def _configured_model(root: Path) -> str | None:
    """``model:`` of campaign.yaml if it can be read (its problems are load_config's to report)."""
    if not os.path.lexists(root / CONFIG_FILE):
        return None
    try:
        data = _read_yaml(root / CONFIG_FILE)
    except CampaignError:
        return None
    model = data.get("model") if isinstance(data, dict) else None
    return model if isinstance(model, str) else None


def discover_sessions(folder: str | Path, model: str | None = None) -> list[SessionRef]:
    """Find the sessions of a campaign folder from its file names (CAMPAIGN.md).

    Hidden files and ``README*`` are ignored; every other file under ``world/``,
    ``joints/``, ``links/``, ``tool/`` and ``iso/`` must be a session file. At the top level,
    any other folder and any ``*.csv`` file is an error too; other files (``campaign.yaml``,
    the model file, notes) are left alone, and so is the folder of the model file when it is
    in one (``model: models/nominal.yaml``). A symbolic link anywhere is an error.

    Parameters
    ----------
    folder : str or Path
        The campaign folder.
    model : str, optional
        campaign.yaml's ``model:`` (relative to the folder), which says which folder holds the
        model file. Default: read from the folder's campaign.yaml (when it can be read).

    Returns
    -------
    list of SessionRef
        Sorted by key.

    Raises
    ------
    CampaignError
        Naming every missing world file, unknown file or folder, file without its pair,
        symbolic link, file that is not a regular file, and sweep file whose joint is not a
        proximal joint of its mechanism.
    """
    root = Path(folder)
    problems = _Problems()
    _check_top_level(root, problems, _model_folder(model if model is not None else _configured_model(root)))
    refs = _discover_world(root, problems)
    optional = (
        ("joints", _discover_joints),
        ("links", _discover_links),
        ("tool", _discover_tool),
        ("iso", _discover_iso),
    )
    for sub, discover in optional:
        if (root / sub).is_symlink():
            continue  # reported by _check_top_level
        if (root / sub).is_dir():
            refs += discover(root, problems)
        elif os.path.lexists(root / sub):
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


# In a data line (not a comment): C0 controls but the tab, DEL, and C1 controls; CR and LF
# are line ends. Such a character means a binary file or terminal escape codes, never data.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_UNDECODED = re.compile("[\udc80-\udcff]")  # bytes that are not UTF-8 (surrogateescape)
_CHUNK = 1 << 20


def _open_data(path: Path, name: str) -> io.BufferedReader:
    """The file opened for reading, after the checks of calib.model.open_input (no symlink)."""
    try:
        return open_input(path, MAX_DATA_BYTES, follow_symlinks=False)
    except FileProblem as exc:
        problem = f"missing file ({path})" if exc.problem == "not found" else exc.problem
        if problem.startswith("is ") and "more than the limit" in problem:
            problem += " for a data file (split the session into repeat sessions, e.g. joints/m2_q4_b)"
        raise CampaignError(f"{name}: {problem}", file=name) from None


def _count_lines(f: io.BufferedReader) -> int:
    """Physical lines of the file (LF, CRLF or CR ends), counted on the bytes, then rewound."""
    lf = cr = 0
    last = b""
    while chunk := f.read(_CHUNK):
        lf += chunk.count(b"\n")
        cr += chunk.count(b"\r")
        last = chunk[-1:]
    f.seek(0)
    return max(lf, cr) + (1 if last not in (b"", b"\n", b"\r") else 0)


def _text_lines(path: Path, name: str) -> Iterable[tuple[int, str]]:
    """``(physical line, text)`` of a data file, streamed, within the limits of the module.

    Comment lines (``#``) may hold any bytes and are returned as they are; any other line
    must be UTF-8 without control characters. The first line that breaks a limit or a rule
    ends the reading with a CampaignError naming the line: a binary file or a file of the
    wrong kind has one on nearly every line, and one is enough to say so.
    """
    with _open_data(path, name) as raw:
        try:
            lines = _count_lines(raw)
            if lines > MAX_LINES:
                raise CampaignError(
                    f"{name}: {lines:,} lines, more than the limit of {MAX_LINES:,} for a data file "
                    "(split the session into repeat sessions, e.g. joints/m2_q4_b)",
                    file=name,
                )
            text = io.TextIOWrapper(raw, encoding="utf-8-sig", errors="surrogateescape", newline=None)
            number = 0
            while line := text.readline(MAX_LINE_CHARS + 2):
                number += 1
                line = line[:-1] if line.endswith("\n") else line
                if len(line) > MAX_LINE_CHARS:
                    raise CampaignError(
                        f"{name} line {number}: longer than {MAX_LINE_CHARS:,} characters "
                        "(not a tracker export or controller log?)",
                        file=name,
                        line=number,
                    )
                if line.lstrip().startswith("#"):
                    yield number, line
                    continue
                undecoded = _UNDECODED.search(line)
                if undecoded:
                    byte = ord(undecoded.group()) - 0xDC00
                    raise CampaignError(
                        f"{name} line {number}: not UTF-8 text (byte 0x{byte:02x}); save the file "
                        "as UTF-8 (only comment lines may use another encoding)",
                        file=name,
                        line=number,
                    )
                control = _CONTROL.search(line)
                if control:
                    raise CampaignError(
                        f"{name} line {number}: control character {_q(control.group())}: not a "
                        "plain-text CSV file (a binary file, or terminal escape codes?)",
                        file=name,
                        line=number,
                    )
                yield number, line
        except OSError as exc:
            raise CampaignError(f"{name}: cannot be read ({_reason(exc)})", file=name) from None


def _read_rows(path: Path, name: str, delimiter: str) -> _Rows:
    """Split a CSV file into header and data rows, keeping physical 1-based line numbers."""
    table: _Rows | None = None
    for number, line in _text_lines(path, name):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            fields = _split(line, delimiter)
        except csv.Error as exc:
            raise CampaignError(
                f"{name} line {number}: cannot be split into fields ({exc})", file=name, line=number
            ) from None
        if table is None:
            table = _Rows(name, [f.lower() for f in fields], number, line)
        else:
            if not table.rows:
                table.first_row_text = line
            table.rows.append((number, fields))
    if table is None:
        raise CampaignError(f"{name}: empty file (no header row)", file=name)
    if not table.rows:
        raise CampaignError(
            f"{name} line {table.header_line}: empty file (header but no data rows)", file=name, line=table.header_line
        )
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
    return (
        f"looks like {what}-delimited: set tracker_export: "
        f"{{delimiter: {_yaml_char(found)}, decimal: {_yaml_char(decimal)}}} in {CONFIG_FILE}"
    )


def _check_header(
    table: _Rows,
    required: Iterable[str],
    optional: Iterable[str],
    problems: _Problems,
    *,
    delimiter: str = ",",
    tracker: bool = True,
) -> None:
    required, optional = tuple(required), tuple(optional)
    header, line = table.header, table.header_line
    missing = [c for c in required if c not in header]
    if missing:
        found = _other_delimiter(table, required, delimiter)
        if found is not None:
            # The whole header is one or a few unknown "columns": only the hint helps.
            word = "column" if len(missing) == 1 else "columns"
            problems.add(
                table.name,
                line,
                f"missing {word} {', '.join(map(_q, missing))} "
                f"(header: {excerpt(', '.join(header))}): "
                f"{_delimiter_hint(table, found, tracker)}",
            )
            problems.raise_if_any()
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        problems.add(table.name, line, f"column {', '.join(map(_q, repeated))} appears more than once")
    if missing:
        word = "column" if len(missing) == 1 else "columns"
        problems.add(
            table.name, line, f"missing {word} {', '.join(map(_q, missing))} (header: {excerpt(', '.join(header))})"
        )
    unknown = [c for c in header if c not in required and c not in optional]
    if unknown:
        word = "column" if len(unknown) == 1 else "columns"
        problems.add(
            table.name,
            line,
            f"unknown {word} {', '.join(map(_q, unknown))} (expected {', '.join(required + optional)})",
        )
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
                self._bad(
                    k, f"column {_q(column)}: not a number: {_q(text)}" if text else f"column {_q(column)} is empty"
                )
            elif not math.isfinite(value):  # 1e999 overflows to inf
                self._bad(k, f"column {_q(column)}: not a finite number: {_q(text)}")
            elif minimum is not None and value < minimum:
                self._bad(k, f"column {_q(column)}: must be ≥ {minimum:g}, got {_q(text)}")
            else:
                out[k] = value
        return out

    def ints(
        self,
        column: str,
        *,
        minimum: int | None = None,
        blank: np.ndarray | None = None,
        blank_value: int = 0,
        empty_hint: str = "",
    ) -> np.ndarray:
        """Integer cells; rows where ``blank`` is True are empty by design and get ``blank_value``.

        ``empty_hint`` says, in the problem of any other empty cell, why it may not be empty.
        """
        out = np.zeros(len(self.table.rows), dtype=np.int64)
        for k, text in self._cells(column):
            if blank is not None and blank[k]:
                out[k] = blank_value
            elif not text:
                self._bad(k, f"column {_q(column)} is empty" + (f" ({empty_hint})" if empty_hint else ""))
            elif not _INTEGER.fullmatch(text):
                self._bad(k, f"column {_q(column)}: not an integer: {_q(text)}")
            elif not _INT64_MIN <= int(text) <= _INT64_MAX:  # would not fit the int64 column
                self._bad(k, f"column {_q(column)}: integer too large: {_q(text)}")
            elif minimum is not None and int(text) < minimum:
                self._bad(k, f"column {_q(column)}: must be ≥ {minimum}, got {_q(text)}")
            else:
                out[k] = int(text)
        return out

    def strings(self, column: str, *, pattern: re.Pattern | None = None, what: str = "") -> list[str]:
        out = [""] * len(self.table.rows)
        if column not in self.index:
            return out
        for k, text in self._cells(column):
            if pattern is not None and not pattern.fullmatch(text):
                self._bad(
                    k, f"column {_q(column)}: {_q(text)} is not {what}" if text else f"column {_q(column)} is empty"
                )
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
                    self._bad(k, f"column {_q(column)}: not an ISO 8601 time: {_q(text)}")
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
    return np.array(
        [pose == "" and target in world for pose, target in zip(cols.strings("pose"), cols.strings("target"))],
        dtype=bool,
    )


def _empty_pose_hint(ref: SessionRef, config: Mapping[str, Any]) -> str:
    """Why ``pose`` may not be empty on a row that is not a reference shot."""
    if ref.kind == "nests":
        return (
            "world/nests shots need a pose counter: this session defines the world frame; "
            "reference shots belong to the other sessions"
        )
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
    shots = pd.DataFrame(
        {
            "pose": cols.ints(
                "pose", blank=reference, blank_value=_REFERENCE_POSE, empty_hint=_empty_pose_hint(ref, config)
            ),
            "target": cols.strings("target", pattern=re.compile(r"\S+"), what="a target name"),
            **{axis: cols.floats(axis) * mm for axis in ("x", "y", "z")},
            "sigma": cols.floats("sigma", optional=True, minimum=0.0) * mm,
            "time": cols.times("time"),
            "line": np.asarray(cols.lines, dtype=np.int64),
            "reference": reference,
        }
    )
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
    _check_header(table, _ROBOT_COLUMNS + (_ISO_LOG_COLUMNS if iso else ()), (), problems, delimiter=",", tracker=False)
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
        return (lambda name: fnmatch.fnmatchcase(name, glob)), f"plate spots match {_q(glob)}"
    single = {"origin": "origin", "guide": "base", "tool": "tool", "iso": "tool"}
    if ref.kind in single:
        key = single[ref.kind]
        return targets[key].__eq__, f"{_a(ref.kind)} session shoots targets.{key} = {_q(targets[key])}"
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
            problems.add(ref.tracker_name, int(line), f"unknown target {_q(target)} ({description}{hint})")
        key = (int(pose), target)
        if key in first:
            problems.add(
                ref.tracker_name,
                int(line),
                f"duplicate shot of target {_q(target)} at pose {pose} (lines {first[key]} and {line})",
            )
        else:
            first[key] = int(line)
    if ref.kind == "nests":
        shot = set(shots["target"])
        for nest in config["targets"]["world"]:
            if nest not in shot:
                problems.add(ref.tracker_name, None, f"no shot of world nest {_q(nest)}")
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
        problems.add(
            ref.tracker_name,
            int(lines[rows[0]]),
            f"pose {pose}{_shot_lines(lines[rows], rows)} is not in {ref.robot_name}",
        )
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
    return table.astype(
        {**{c: "int64" for c in ("pose", "line", "log_line", "cycle") if c in columns}, "reference": bool}
    )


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
    refs = discover_sessions(root, config["model"])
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


def check_campaign(folder: str | Path) -> None:
    """Check a whole campaign folder as :func:`read_campaign` reads it, listing every problem.

    Unlike :func:`read_campaign`, an unknown key in campaign.yaml (a typo) does not stop the
    check there: the key is reported and the rest (the model file, the layout, every session)
    is checked with the key left out, so one run lists everything to fix. Only reads the folder.

    Raises
    ------
    CampaignError
        With every problem found.
    """
    root = Path(folder)
    problems = _Problems()
    try:
        config = load_config(root)
    except CampaignError as exc:
        problems.extend(exc)
        config = _config_ignoring_unknown_keys(root)
        if config is None:
            problems.raise_if_any()
    try:
        load_nominal(root, config)
    except CampaignError as exc:
        problems.extend(exc)
    try:
        refs = discover_sessions(root, config["model"])
    except CampaignError as exc:
        problems.extend(exc)
        problems.raise_if_any()
    for ref in refs:
        try:
            read_session(ref, config)
        except CampaignError as exc:
            problems.extend(exc)
    problems.raise_if_any()
