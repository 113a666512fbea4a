"""Reading sessions into tables, and the whole campaign folder (ARCHITECTURE.md "Campaign tables").

A session is a tracker export, joined by pose to its controller log when it has one. Every
session but ``world/nests`` may hold *reference shots*: rows of a world nest
(``targets.world``) whose ``pose`` is empty. They are not robot poses; a session table keeps
them with ``reference`` True (see :func:`read_session`), and :func:`pose_rows` /
:func:`reference_rows` are the one way to tell the two apart.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from calib.campaign.config import (
    CampaignConfig,
    _config_ignoring_unknown_keys,
    iso_settings,
    load_config,
    load_nominal,
)
from calib.campaign.discovery import SessionRef, discover_sessions
from calib.campaign.errors import CampaignError, _a, _Problems
from calib.campaign.layout import _ISO_LOG_COLUMNS, _VALIDATE_LOG_COLUMNS, _VALIDATE_LOG_OPTIONAL, session_columns
from calib.campaign.order import ORDERED_KINDS, check_visiting_order
from calib.campaign.ranges import check_joints, check_range, check_sigma
from calib.campaign.tables import _check_header, _Columns, _read_rows
from calib.messages import quote as _q
from calib.model import JOINTS, Model

# `pose` of a reference shot: a placeholder only, so that the column stays int64; reference
# shots are selected by the `reference` column (reference_rows), never by this value.
_REFERENCE_POSE = -1

_TRACKER_REQUIRED = ("pose", "target", "x", "y", "z")
_TRACKER_OPTIONAL = ("time", "sigma")
_ROBOT_COLUMNS = ("pose", *JOINTS)
_ISO_POINT = re.compile(r"P[1-9]")


def _reference_mask(ref: SessionRef, cols: _Columns, settings: CampaignConfig) -> np.ndarray:
    """Which rows are reference shots: a world nest with an empty ``pose`` (not in world/nests).

    Read from the raw cells, before the columns are validated, so that the problems of a
    file keep their order (column by column) whether or not it has reference shots.
    """
    if ref.kind == "nests":  # the session that defines the world frame has none
        return np.zeros(len(cols.lines), dtype=bool)
    world = set(settings.targets.world)
    return np.array(
        [pose == "" and target in world for pose, target in zip(cols.strings("pose"), cols.strings("target"))],
        dtype=bool,
    )


def _empty_pose_hint(ref: SessionRef, settings: CampaignConfig) -> str:
    """Why ``pose`` may not be empty on a row that is not a reference shot."""
    if ref.kind == "nests":
        return (
            "world/nests shots need a pose counter: this session defines the world frame; "
            "reference shots belong to the other sessions"
        )
    return f"only reference shots of the world nests {', '.join(settings.targets.world)} may leave it empty"


def _read_tracker(ref: SessionRef, settings: CampaignConfig) -> pd.DataFrame:
    """Tracker shots: pose, target, x, y, z, sigma (mm), time, line, reference."""
    export = settings.tracker_export
    mm = settings.length_to_mm
    problems = _Problems()
    table = _read_rows(ref.tracker_path, ref.tracker_name, export.delimiter)
    _check_header(table, _TRACKER_REQUIRED, _TRACKER_OPTIONAL, problems, delimiter=export.delimiter)
    cols = _Columns(table, problems, export.decimal)
    reference = _reference_mask(ref, cols, settings)
    shots = pd.DataFrame(
        {
            "pose": cols.ints(
                "pose", blank=reference, blank_value=_REFERENCE_POSE, empty_hint=_empty_pose_hint(ref, settings)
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
    check_range(ref.tracker_name, shots, settings, problems)
    check_sigma(ref.tracker_name, shots, settings, problems)
    problems.raise_if_any()
    return shots


def _read_robot(ref: SessionRef, settings: CampaignConfig) -> pd.DataFrame:
    """Controller log: pose, q1 (mm), q2 … q6 (deg), log line; iso logs also cycle … cmd_z,
    validation logs cmd_x … cmd_z."""
    mm, deg = settings.length_to_mm, settings.angle_to_deg
    iso = ref.kind == "iso"
    validate = ref.kind == "validate"
    problems = _Problems()
    # The controller writes the log, not the tracker software: always "," and ".".
    if ref.robot_path is None:
        raise CampaignError([f"{ref.robot_name}: missing ({_a(ref.kind)} session needs its controller log)"])
    table = _read_rows(ref.robot_path, ref.robot_name, ",")
    extra = _ISO_LOG_COLUMNS if iso else (_VALIDATE_LOG_COLUMNS if validate else ())
    optional = _VALIDATE_LOG_OPTIONAL if validate else ()
    _check_header(table, _ROBOT_COLUMNS + extra, optional, problems, delimiter=",", tracker=False)
    cols = _Columns(table, problems, hint="controller logs use ',' between fields and '.' as decimal mark")
    log: dict[str, Any] = {"pose": cols.ints("pose"), "q1": cols.floats("q1") * mm}
    log.update({q: cols.floats(q) * deg for q in JOINTS[1:]})
    if iso:
        log["cycle"] = cols.ints("cycle", minimum=1)
        log["point"] = cols.strings("point", pattern=_ISO_POINT, what="an ISO point P1 … P9")
        log.update({c: cols.floats(c) * mm for c in ("cmd_x", "cmd_y", "cmd_z")})
    if validate:
        log.update({c: cols.floats(c) * mm for c in _VALIDATE_LOG_COLUMNS})
    log["log_line"] = np.asarray(cols.lines, dtype=np.int64)
    problems.raise_if_any()
    table = pd.DataFrame(log)
    check_joints(ref.robot_name, table, settings, problems)
    problems.raise_if_any()
    return table


def _allowed_targets(ref: SessionRef, settings: CampaignConfig) -> tuple[Callable[[str], bool], str]:
    """``(test(name) -> bool, description)`` of the targets a session may shoot."""
    targets = settings.targets
    if ref.kind == "nests":
        names = set(targets.world)
        return names.__contains__, f"world nests are {', '.join(targets.world)}"
    if ref.kind == "plate":
        glob = targets.plate
        return (lambda name: fnmatch.fnmatchcase(name, glob)), f"plate spots match {_q(glob)}"
    single = {"origin": "origin", "guide": "base", "tool": "tool", "iso": "tool", "validate": "tool"}
    if ref.kind in single:
        key = single[ref.kind]
        name: str = getattr(targets, key)
        return name.__eq__, f"{_a(ref.kind)} session shoots targets.{key} = {_q(name)}"
    links = settings.nests.get(ref.mechanism or "")
    if not links:
        return (lambda name: False), f"campaign.yaml has no nests.{ref.mechanism}"
    nests = [n for names in links.values() for n in names]
    return set(nests).__contains__, f"nests of {ref.mechanism}: {', '.join(nests)}"


def _check_shots(ref: SessionRef, shots: pd.DataFrame, settings: CampaignConfig) -> None:
    """Known targets only, no shot twice, every world nest shot, not only reference shots.

    Reference shots are world nests by definition and each nest is shot several times, so
    neither the target nor the duplicate check applies to them.
    """
    problems = _Problems()
    known, description = _allowed_targets(ref, settings)
    world = set(settings.targets.world)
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
        for nest in settings.targets.world:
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
    if kind == "validate":
        values.update(dict.fromkeys(_VALIDATE_LOG_COLUMNS, np.nan))
    return values


def read_session(ref: SessionRef, config: Mapping[str, Any] | CampaignConfig) -> pd.DataFrame:
    """Read one session into its table (ARCHITECTURE.md, "Campaign tables").

    Parameters
    ----------
    ref : SessionRef
        From :func:`discover_sessions`.
    config : mapping or CampaignConfig
        From :func:`load_config` (validated, defaults filled) or :func:`load_campaign_config`.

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
    settings = config if isinstance(config, CampaignConfig) else CampaignConfig.from_mapping(config)
    shots = _read_tracker(ref, settings)
    _check_shots(ref, shots, settings)
    if ref.robot_path is None:
        table = shots.assign(log_line=0, **{q: np.nan for q in JOINTS})
    else:
        log = _read_robot(ref, settings)
        table = _join(ref, shots[~shots["reference"]], log)
        if ref.kind in ORDERED_KINDS:
            problems = _Problems()
            check_visiting_order(ref.robot_name, ref.tracker_name, table, problems)
            problems.raise_if_any()
        references = shots[shots["reference"]]
        if not references.empty:  # (concatenating an empty frame would upset the dtypes)
            table = pd.concat([table, references.assign(**_reference_log_values(ref.kind))], ignore_index=True)
    table = table.assign(session=ref.key, kind=ref.kind)
    columns = list(session_columns(ref.kind))
    # False sorts first: the pose rows keep the order (and index) they had before reference shots.
    table = table.sort_values(["reference", "pose", "line"], kind="stable", ignore_index=True)[columns]
    dtypes: dict[str, Any] = {c: "int64" for c in ("pose", "line", "log_line", "cycle") if c in columns}
    return table.astype({**dtypes, "reference": bool})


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
    settings : CampaignConfig
        ``config`` as a typed object.
    """

    root: Path
    name: str
    config: dict[str, Any]
    nominal: Model
    smr_radius: float
    sessions: dict[str, pd.DataFrame]
    refs: dict[str, SessionRef]
    settings: CampaignConfig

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
    settings = CampaignConfig.from_mapping(config)
    nominal = load_nominal(root, config)
    refs = discover_sessions(root, settings.model)
    problems = _Problems()
    sessions = {}
    for ref in refs:
        try:
            sessions[ref.key] = read_session(ref, settings)
        except CampaignError as exc:
            problems.extend(exc)
    problems.raise_if_any()
    by_key = {r.key: r for r in refs}
    return Campaign(root, settings.name, config, nominal, settings.smr_radius_mm, sessions, by_key, settings)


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
    config: dict[str, Any] | None
    try:
        config = load_config(root)
    except CampaignError as exc:
        problems.extend(exc)
        config = _config_ignoring_unknown_keys(root)
    if config is None:  # campaign.yaml has other problems than unknown keys: nothing else can be checked
        raise problems.error()
    settings = CampaignConfig.from_mapping(config)
    try:
        load_nominal(root, config)
    except CampaignError as exc:
        problems.extend(exc)
    try:
        refs = discover_sessions(root, settings.model)
    except CampaignError as exc:
        problems.extend(exc)
        problems.raise_if_any()
    for ref in refs:
        try:
            read_session(ref, settings)
        except CampaignError as exc:
            problems.extend(exc)
    problems.raise_if_any()
