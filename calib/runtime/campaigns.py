"""Which campaigns a run processes: each folder validated and its sessions found, kept in a cache.

The workflow (``workflow/rules/common.smk``) makes one :class:`Discovery` per parse from its
settings and calls :meth:`Discovery.find`: the folders of ``config["campaign"]`` or every
folder below ``config["raw_dir"]`` with a campaign.yaml, each loaded (:func:`load_campaign`:
the YAML, two schema checks, the model file, the file names) and checked against the folder
its ``results/<name>/`` was made from. Every problem is a Snakemake ``WorkflowError`` that names
the file and key, so that the run stops before any job with the project's message.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sys
import unicodedata
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from snakemake.exceptions import WorkflowError

from calib.campaign import (
    CONFIG_FILE,
    CampaignError,
    SessionRef,
    discover_sessions,
    load_config,
    load_nominal,
    not_a_campaign,
)
from calib.files import atomic_path
from calib.messages import clean, quote
from calib.store.paths import LOGS, REPORTS, RESULTS
from calib.store.records import campaign_key, record_campaign, recorded_campaign

__all__ = [
    "CAMPAIGN_CACHE",
    "CampaignInfo",
    "Discovery",
    "code_key",
    "digest_of",
    "is_dry_run",
    "load_campaign",
    "short",
]

NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class CampaignInfo:
    """What the rules need to know about one campaign folder."""

    name: str
    folder: str  # relative to the working directory when below it, else absolute
    config: dict  # campaign.yaml after validation, defaults filled
    model: str  # the nominal model file named by campaign.yaml
    sessions: dict  # session key -> calib.campaign.SessionRef, sorted by key

    @property
    def campaign_yaml(self):
        return f"{self.folder}/{CONFIG_FILE}"

    @property
    def mechanisms(self):
        return sorted(self.config["nests"])

    @property
    def iso_models(self):
        return sorted({ref.model for ref in self.sessions.values() if ref.kind == "iso"})

    def kind_keys(self, kind, model=None):
        """The sessions of ``kind`` (``"iso"``: of ``model`` only, when given), by key."""
        return [key for key, ref in self.sessions.items() if ref.kind == kind and (model is None or ref.model == model)]

    @property
    def tool_keys(self):
        """The end-effector sessions (tool/…), by key."""
        return [key for key, ref in self.sessions.items() if ref.kind == "tool"]

    def mechanism_keys(self, mechanism):
        """The sweep and link sessions of one mechanism, by key."""
        return [
            key for key, ref in self.sessions.items() if ref.kind in ("sweep", "link") and ref.mechanism == mechanism
        ]


def is_dry_run(argv, dryrun=False):
    """Whether the command line ``argv`` (without the program) asks for a dry run (``-n``,
    ``--dry-run``, ``--dryrun``, or ``n`` among combined short flags), or ``dryrun`` says so: at
    parse time Snakemake's workflow object does not know yet.

    >>> is_dry_run(["--cores", "2", "-pn"]), is_dry_run(["--cores", "2", "all"])
    (True, False)
    """
    for arg in argv:
        if arg in ("-n", "--dry-run", "--dryrun") or (
            arg.startswith("-") and not arg.startswith("--") and arg[1:].isalpha() and "n" in arg[1:]
        ):
            return True
    return bool(dryrun)


def short(path):
    """``path`` relative to the working directory if it is below it, else absolute."""
    absolute = Path(os.path.abspath(path))
    cwd = Path.cwd()
    return absolute.relative_to(cwd).as_posix() if absolute.is_relative_to(cwd) else absolute.as_posix()


def campaign_error(folder, exc):
    # calib names files relative to the campaign folder: name them from here instead. Every
    # line goes through calib.messages.clean, so no byte of a campaign file reaches the
    # terminal raw (control characters escaped, lines capped).
    folder = clean(folder, newlines=False)
    lines = [line if line.startswith("…") else f"{folder}/{line}" for line in clean(str(exc)).splitlines()]
    problems = "\n".join(lines)
    return WorkflowError(f"campaign {folder} is not valid:\n{problems}")


def load_campaign(folder):
    """Validate one campaign folder and discover its sessions (raises naming file and key)."""
    folder = short(folder)
    # (a campaign.yaml that is a symbolic link or a folder is there: load_config says what is wrong)
    problem = not_a_campaign(folder, clean(folder, newlines=False))
    if problem is not None:
        raise WorkflowError(problem)
    try:
        # load_config validates against workflow/schemas/campaign.schema.yaml and words every
        # problem as "campaign.yaml: unknown key 'nams' at top level (did you mean 'name'?)".
        # The model file is read now too, so that a broken one stops the run before any job.
        settings = load_config(folder)
        load_nominal(folder, settings)
        sessions = {ref.key: ref for ref in discover_sessions(folder, settings["model"])}
    except CampaignError as exc:
        raise campaign_error(folder, exc) from None
    name = settings["name"]
    if not NAME.fullmatch(name):
        # without a name: in campaign.yaml the folder's name is the campaign's, and a lab's folder
        # names ("Kalibrierung Müller 2026") often are not one: say so, and what to write
        ascii_name = unicodedata.normalize("NFKD", name).encode("ascii", "ignore").decode()
        suggested = re.sub(r"[^A-Za-z0-9._-]+", "-", ascii_name).strip("-._") or "campaign"
        given = "name" in (_raw_keys(folder) or {})
        what = f"name {quote(name)}" if given else f"its folder's name {quote(name)} (campaign.yaml has no name:)"
        raise WorkflowError(
            f"{clean(folder, newlines=False)}/{CONFIG_FILE}: {what} must be a single folder name (ASCII letters, "
            f"digits, '.', '_', '-'); it names results/<name>/ and reports/<name>/. Write name: {suggested} in "
            f"{CONFIG_FILE}, for instance"
        )
    model = short(Path(folder) / settings["model"])
    return CampaignInfo(name, folder, settings, model, sessions)


def _raw_keys(folder: str) -> dict | None:
    """campaign.yaml's own top-level mapping, before defaults (None if it is not one)."""
    import yaml

    try:
        data = yaml.safe_load(Path(folder, CONFIG_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError, yaml.YAMLError):
        return None
    return data if isinstance(data, dict) else None


# A campaign folder's validation and session discovery (load_campaign: YAML, two schema
# checks, the model file, the file names) cost ~0.1 s each, which a fleet of 100 campaigns
# pays at every parse, dry runs and no-op runs included. Their result depends only on the
# folder's files, the model file and the code, so it is kept per folder, as JSON, in
# .snakemake/medrue/campaigns/, keyed by the stat (size, mtime, inode) of every file and
# folder below the campaign folder, of the model file and of the code (calib/, the
# schemas, this file, snakemake's version). Any change to any of them loads the folder
# afresh; a folder that does not load is never kept. docs/FLEET.md, "Scale".
CAMPAIGN_CACHE = Path(".snakemake", "medrue", "campaigns")
_CACHE_VERSION = 1


def _stat_key(path):
    """What a change to ``path`` changes: its kind, size, mtime and inode (None if absent)."""
    try:
        st = os.stat(path)
    except OSError:
        try:
            st = os.lstat(path)
        except OSError:
            return None
    return [st.st_mode, st.st_size, st.st_mtime_ns, st.st_ino]


def _tree_key(folder):
    """The stat key of ``folder`` and of every file and folder below it, by relative path."""
    out = [[".", _stat_key(folder)]]
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for name in dirs + sorted(files):
            path = os.path.join(root, name)
            out.append([os.path.relpath(path, folder), _stat_key(path)])
    return out


def code_key(project, calib):
    """The stat keys of the code load_campaign runs: the calib package, the workflow's schemas
    and common.smk of ``project``, and Snakemake's version."""
    import snakemake

    files = sorted(Path(calib).rglob("*.py")) + sorted((Path(project) / "workflow" / "schemas").glob("*"))
    files.append(Path(project) / "workflow" / "rules" / "common.smk")
    return [snakemake.__version__, [[str(f), _stat_key(f)] for f in files]]


def _cache_file(folder):
    where = f"{os.getcwd()}\0{os.path.abspath(folder)}"
    return CAMPAIGN_CACHE / f"{hashlib.sha256(where.encode()).hexdigest()[:32]}.json"


def _cache_record(info, tree, code):
    sessions = [
        {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(ref).items()} for ref in info.sessions.values()
    ]
    return {
        "version": _CACHE_VERSION,
        "cwd": os.getcwd(),
        "folder": os.path.abspath(info.folder),
        "tree": tree,
        "model": _stat_key(info.model),
        "code": code,
        "info": {
            "name": info.name,
            "folder": info.folder,
            "config": info.config,
            "model": info.model,
            "sessions": sessions,
        },
    }


def _from_record(record):
    d = record["info"]
    sessions = {}
    for ref in d["sessions"]:
        ref = dict(ref, tracker_path=Path(ref["tracker_path"]))
        ref["robot_path"] = None if ref["robot_path"] is None else Path(ref["robot_path"])
        sessions[ref["key"]] = SessionRef(**ref)
    return CampaignInfo(d["name"], d["folder"], d["config"], d["model"], sessions)


def digest_of(value):
    return hashlib.sha256(json.dumps(value).encode()).hexdigest()[:16]


def identity_error(name, recorded, folder):
    old, new = clean(recorded, newlines=False), clean(folder, newlines=False)
    if Path(recorded).is_dir():
        what = f"results/{name}/ was made from the campaign folder {old}, and {new} is another folder named {name!r}"
    else:
        what = (
            f"results/{name}/ was made from the campaign folder {old}, which is not there any more, and {new} is "
            f"also named {name!r}: if it is that folder moved, this is the same situation (its results were "
            "made at the old place)"
        )
    return WorkflowError(
        f"{what}. Results of two folders must not mix. Either\n"
        f"  - give {new} its own name: set `name:` in {new}/{CONFIG_FILE}, or\n"
        f"  - replace the old results: run with --config replace_results={name}, which removes results/{name}/, "
        f"reports/{name}/ and logs/{name}/ and makes them again from {new}"
    )


@dataclass
class Discovery:
    """One parse's discovery: the workflow's ``config``, whether this is a dry run (which
    writes nothing), the stat keys of the code (:func:`code_key`), and what it found out:
    ``trees`` (abspath of a campaign folder -> the digest of the stat of every file below it)
    ``records`` (results folders to record their campaign folder in, when the first job
    starts: :meth:`record`, so that a run that stops before any job, at the parse or the DAG,
    leaves no ``results/<name>/`` behind), and ``changed``: whether a folder was loaded
    afresh, not from the cache (a run likely to have work)."""

    config: Any
    dry_run: bool
    code: Any
    trees: dict = field(default_factory=dict)
    records: list = field(default_factory=list)
    #: whether a folder was loaded afresh: it, its nominal model or the code changed since the
    #: last parse here (a run likely to have work)
    changed: bool = False

    def load_cached(self, folder):
        """:func:`load_campaign`, from the cache when nothing it depends on changed (module
        docstring), the folder's tree digest kept in :attr:`trees`."""
        tree, path = _tree_key(folder), _cache_file(folder)
        self.trees[os.path.abspath(folder)] = digest_of(tree)
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            if (record["version"], record["cwd"], record["folder"], record["tree"], record["code"]) == (
                _CACHE_VERSION,
                os.getcwd(),
                os.path.abspath(folder),
                tree,
                self.code,
            ) and record["model"] == _stat_key(record["info"]["model"]):
                return _from_record(record)
        except (OSError, ValueError, KeyError, TypeError):
            pass  # no cache, or one of another layout: load afresh
        self.changed = True
        info = load_campaign(folder)
        record = _cache_record(info, tree, self.code)
        text = json.dumps(record, ensure_ascii=False)
        # kept only if JSON gives back exactly what was loaded (campaign.yaml is plain data)
        if _from_record(json.loads(text)) == info:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                with atomic_path(path) as tmp:
                    tmp.write_text(text, encoding="utf-8")
            except OSError:
                pass  # a read-only project: no cache, the same result
        return info

    def find(self):
        """name -> CampaignInfo of the campaigns this run processes."""
        if self.config.get("campaign"):
            folders = [self.config["campaign"]]
        else:
            raw = Path(self.config["raw_dir"])
            folders = sorted(str(p.parent) for p in raw.glob(f"*/{CONFIG_FILE}"))
            if not folders:
                raise WorkflowError(
                    f"no campaign under {raw}/ (a folder with a {CONFIG_FILE}); "
                    "add one, or run with --config campaign=<folder>"
                )
        found: dict[str, CampaignInfo] = {}
        for folder in folders:
            try:
                info = self.load_cached(folder)
            except WorkflowError:
                # the folder changed so that it cannot be read: what was made from it is stale
                if not self.dry_run:
                    from calib.runtime.stale import describe, remove_stale

                    message = describe(remove_stale(Path.cwd()), Path.cwd())
                    if message:
                        print(message, file=sys.stderr)
                raise
            if info.name in found:
                first, second = (clean(f, newlines=False) for f in (found[info.name].folder, info.folder))
                raise WorkflowError(
                    f"campaigns {first} and {second} are both named {info.name!r}, and "
                    f"results/{info.name}/ can hold one of them: set a different `name:` in "
                    f"{first}/{CONFIG_FILE} or {second}/{CONFIG_FILE}"
                )
            found[info.name] = info
        for info in found.values():
            self.check_results_folder(info)
        return found

    def check_results_folder(self, info):
        """Stop before any job if results/<name>/ was made from another campaign folder (or from this
        one at another path), unless self.config["replace_results"] names it: then remove the old results,
        reports and logs of that name. Record the folder in results/<name>/ the first time
        (calib.store.records.campaign_key: relative to the project when inside it, so that a project
        copied whole keeps it; not on a dry run, which writes nothing). README, "When something goes
        wrong"."""
        results, folder = Path(RESULTS, info.name), campaign_key(info.folder)
        recorded = recorded_campaign(results)
        # (a record relative to the project resolves against the working directory, as when written)
        if recorded is not None and Path(recorded).resolve() != Path(folder).resolve():
            if self.config["replace_results"] != info.name:
                raise identity_error(info.name, recorded, info.folder)
            old = [Path(top, info.name) for top in (RESULTS, REPORTS, LOGS) if Path(top, info.name).exists()]
            shown = ", ".join(f"{p.as_posix()}/" for p in old)
            if self.dry_run:
                print(
                    f"replace_results={info.name}: a run would remove {shown} (made from "
                    f"{clean(recorded, newlines=False)}) and make everything again; this dry run lists "
                    "the jobs as the files are now",
                    file=sys.stderr,
                )
                return
            for path in old:
                shutil.rmtree(path)
            print(
                f"replace_results={info.name}: removed {shown} (made from {clean(recorded, newlines=False)}); "
                f"making them again from {clean(info.folder, newlines=False)}",
                file=sys.stderr,
            )
        if recorded != folder and not self.dry_run:
            self.records.append((results, folder))

    def record(self):
        """Record each campaign folder in its results/<name>/ (:meth:`check_results_folder`)."""
        for results, folder in self.records:
            record_campaign(results, folder)
