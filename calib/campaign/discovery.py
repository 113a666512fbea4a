"""Finding the sessions of a campaign folder from its file names (docs/CAMPAIGN.md).

No data file is ever silently ignored: a file or folder the reader does not know, a file
without its pair, a symbolic link, is a problem naming it. Session keys (``joints/m2_q4_b``)
are taken apart only by :func:`key_folder`, :func:`key_mechanism` and :func:`key_iso_model`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from calib.campaign.config import _model_folder
from calib.campaign.errors import CampaignError, _Problems, _reason
from calib.campaign.layout import _SESSION_FOLDERS, CONFIG_FILE, ISO_MODELS, PROXIMAL_JOINTS
from calib.campaign.schema import _read_yaml
from calib.messages import quote as _q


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

    Session keys are ``<folder>/<stem>`` (``iso/<model>/<stem>`` for ISO runs); this,
    :func:`key_mechanism`, :func:`key_joint` and :func:`key_iso_model` are the only code that
    takes them apart.

    >>> key_folder("joints/m2_q4_b"), key_mechanism("joints/m2_q4_b"), key_joint("joints/m2_q4_b")
    ('joints', 'm2', 'q4')
    """
    return key.partition("/")[0]


#: the order sessions are shown in, by folder (any other folder after these)
FOLDER_ORDER = {"world": 0, "joints": 1, "links": 2, "tool": 3, "iso": 4}


def session_order(key: str) -> tuple[int, str]:
    """Sort key of a session key: world, joints, links, tool, iso sessions, then by key.

    >>> sorted(["links/m1", "iso/nominal/s01", "joints/m1_q2"], key=session_order)
    ['joints/m1_q2', 'links/m1', 'iso/nominal/s01']
    """
    return FOLDER_ORDER.get(key_folder(key), 9), key


def key_mechanism(key: str) -> str | None:
    """``m1``/``m2`` for a sweep or link session key (``joints/m1_q2``, ``links/m2``), else None."""
    folder, _, stem = key.partition("/")
    if folder not in ("joints", "links"):
        return None
    return stem.partition("_")[0] or None


def key_joint(key: str) -> str | None:
    """The swept joint of a sweep session key (``joints/m2_q4_b`` → ``q4``), else None."""
    folder, _, stem = key.partition("/")
    parts = stem.split("_")
    return parts[1] if folder == "joints" and len(parts) >= 2 else None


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


def _any_name(folder: str, kind: str) -> Callable[[Path, _Problems], list[SessionRef]]:
    """The discovery of a folder whose sessions may have any name (nothing is read from it):
    ``tool/`` (end-effector sessions) and ``validate/`` (hold-out sessions, never fitted)."""

    def discover(root: Path, problems: _Problems) -> list[SessionRef]:
        return [
            SessionRef(f"{folder}/{stem}", kind, files["tracker"], files["robot"])
            for stem, files in _session_files(root, folder, problems).items()
            if _paired(folder, stem, files, problems)
        ]

    return discover


_discover_tool = _any_name("tool", "tool")
_discover_validate = _any_name("validate", "validate")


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


#: campaign folders a message names at most
_LISTED = 5


def not_a_campaign(folder: str | Path, shown: str) -> str | None:
    """Why ``folder`` is not a campaign folder, worded for the user (``shown``: the folder as the
    message names it), or None when it has a campaign.yaml.

    The likely mistakes get their own words: a folder that does not exist, campaign.yaml itself
    given instead of its folder, and a folder of campaign folders (``raw/``).
    """
    path = Path(folder)
    if os.path.lexists(path / CONFIG_FILE):
        return None
    if not os.path.lexists(path):
        return f"{shown}: no such folder"
    if not path.is_dir():
        if path.name == CONFIG_FILE:
            return f"{shown}: the campaign's {CONFIG_FILE}, not its folder: give the folder, {_q(str(path.parent))}"
        return f"{shown}: not a folder"
    try:
        inner = sorted(p.name for p in path.iterdir() if p.is_dir() and (p / CONFIG_FILE).is_file())
    except OSError:
        inner = []
    if inner:
        more = f" … ({len(inner)} in all)" if len(inner) > _LISTED else ""
        return (
            f"{shown}: not a campaign folder (no {CONFIG_FILE}), but it holds campaign folders: "
            f"{', '.join(_q(n) for n in inner[:_LISTED])}{more}; give those (say {shown}/{inner[0]})"
        )
    return f"{shown}: not a campaign folder (no {CONFIG_FILE}; see docs/CAMPAIGN.md)"


def discover_sessions(folder: str | Path, model: str | None = None) -> list[SessionRef]:
    """Find the sessions of a campaign folder from its file names (docs/CAMPAIGN.md).

    Hidden files and ``README*`` are ignored; every other file under ``world/``,
    ``joints/``, ``links/``, ``tool/``, ``iso/`` and ``validate/`` must be a session file. At the top level,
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
        ("validate", _discover_validate),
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
