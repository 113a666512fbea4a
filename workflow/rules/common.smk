# Helpers shared by the rules: which campaigns there are, their sessions, and the paths of
# every artifact. Functions only (no rules); evaluated once, when the DAG is built.
#
# A campaign is a folder with a campaign.yaml (docs/CAMPAIGN.md). Which
# campaigns: config["campaign"] if given (one folder anywhere), else every folder under
# config["raw_dir"] that has a campaign.yaml. Its sessions are found from its file names
# (calib.campaign.discover_sessions) now, so adding files to a campaign adds jobs and
# re-runs only the jobs whose inputs they are.

import os
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

PROJECT = Path(workflow.basedir)  # the folder of the top-level Snakefile
if str(PROJECT) not in sys.path:
    sys.path.insert(0, str(PROJECT))
# The scripts run in their own Python process: let them import the same calib package.
# (This sets a variable for the jobs; it does not read one from the user.)
os.environ.update(
    PYTHONPATH=os.pathsep.join(p for p in (str(PROJECT), os.environ.get("PYTHONPATH", "")) if p)
)

from snakemake.exceptions import WorkflowError

import calib

# the calib package the jobs import: the checkout's, or the installed one (a wheel's workflow
# copy, calib/_workflow_files/, has no calib/ next to its Snakefile)
CALIB = Path(calib.__file__).resolve().parent

from calib._codehash import cached_code_versions
from calib._workflow import CAMPAIGN_RECORD, campaign_key, record_campaign, recorded_campaign
from calib.campaign import (
    CONFIG_FILE,
    CampaignError,
    discover_sessions,
    load_config,
    load_nominal,
    smr_radius_mm,
)
from calib.campaign import iso_settings as calib_iso_settings
from calib.messages import clean, quote
from calib.runtime.runner import run_script
from calib.runtime.settings import Settings


def stage_script(rule):
    """``rule``'s script, workflow/scripts/<rule>.py: what its jobs run (``run:
    run_script(stage_script(rule), …)``, in this process: calib.runtime.runner.run_script) and what its
    code version covers."""
    return PROJECT / "workflow" / "scripts" / f"{rule}.py"


def stage_code(rule):
    """The version of the code ``rule``'s script (workflow/scripts/<rule>.py) uses: the calib
    definitions its imports lead to, transitively, and the data files they read
    (calib._codehash). Every rule has it as a param, so editing that code re-runs the rule
    (snakemake's params trigger) and editing code the rule does not use re-runs nothing."""
    return _stage_codes()[str(stage_script(rule))]


_STAGE_CODES = {}


def _stage_codes():
    """The code version of every script of workflow/scripts, once per parse, kept in
    .snakemake/medrue/code.json until a file of calib/ or a script changes (~0.5 s saved at
    every start: calib._codehash.cached_code_versions)."""
    if not _STAGE_CODES:
        scripts = sorted((PROJECT / "workflow" / "scripts").glob("*.py"))
        _STAGE_CODES.update(cached_code_versions(scripts, Path(".snakemake", "medrue", "code.json")))
    return _STAGE_CODES



_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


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

    def keys(self, prefix=""):
        return [key for key in self.sessions if key.startswith(prefix)]

    @property
    def tool_keys(self):
        """The end-effector sessions (tool/…), by key."""
        return [key for key, ref in self.sessions.items() if ref.kind == "tool"]

    def mechanism_keys(self, mechanism):
        """The sweep and link sessions of one mechanism, by key."""
        return [key for key, ref in self.sessions.items()
                if ref.kind in ("sweep", "link") and ref.mechanism == mechanism]


def _short(path):
    """``path`` relative to the working directory if it is below it, else absolute."""
    absolute = Path(os.path.abspath(path))
    cwd = Path.cwd()
    return absolute.relative_to(cwd).as_posix() if absolute.is_relative_to(cwd) else absolute.as_posix()


def _campaign_error(folder, exc):
    # calib names files relative to the campaign folder: name them from here instead. Every
    # line goes through calib.messages.clean, so no byte of a campaign file reaches the
    # terminal raw (control characters escaped, lines capped).
    folder = clean(folder, newlines=False)
    lines = [line if line.startswith("…") else f"{folder}/{line}" for line in clean(str(exc)).splitlines()]
    problems = "\n".join(lines)
    return WorkflowError(f"campaign {folder} is not valid:\n{problems}")


def load_campaign(folder):
    """Validate one campaign folder and discover its sessions (raises naming file and key)."""
    folder = _short(folder)
    # (a campaign.yaml that is a symbolic link or a folder is there: load_config says what is wrong)
    if not os.path.lexists(Path(folder, CONFIG_FILE)):
        raise WorkflowError(f"{clean(folder, newlines=False)}: not a campaign folder (no {CONFIG_FILE}; "
                            "see docs/CAMPAIGN.md)")
    try:
        # load_config validates against workflow/schemas/campaign.schema.yaml and words every
        # problem as "campaign.yaml: unknown key 'nams' at top level (did you mean 'name'?)".
        # The model file is read now too, so that a broken one stops the run before any job.
        settings = load_config(folder)
        load_nominal(folder, settings)
        sessions = {ref.key: ref for ref in discover_sessions(folder, settings["model"])}
    except CampaignError as exc:
        raise _campaign_error(folder, exc) from None
    name = settings["name"]
    if not _NAME.fullmatch(name):
        raise WorkflowError(f"{clean(folder, newlines=False)}/{CONFIG_FILE}: name {quote(name)} must be a single "
                            "folder name (letters, digits, '.', '_', '-'); it names results/<name>/ and reports/<name>/")
    model = _short(Path(folder) / settings["model"])
    return CampaignInfo(name, folder, settings, model, sessions)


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


_CODE_KEY = None


def _code_key():
    """The stat keys of the code load_campaign runs, once per parse."""
    global _CODE_KEY
    if _CODE_KEY is None:
        import snakemake

        files = sorted(CALIB.rglob("*.py")) + sorted((PROJECT / "workflow" / "schemas").glob("*"))
        files.append(PROJECT / "workflow" / "rules" / "common.smk")
        _CODE_KEY = [snakemake.__version__, [[str(f), _stat_key(f)] for f in files]]
    return _CODE_KEY


def _cache_file(folder):
    import hashlib

    where = f"{os.getcwd()}\0{os.path.abspath(folder)}"
    return CAMPAIGN_CACHE / f"{hashlib.sha256(where.encode()).hexdigest()[:32]}.json"


def _cache_record(info, tree):
    from dataclasses import asdict

    sessions = [{k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(ref).items()}
                for ref in info.sessions.values()]
    return {"version": _CACHE_VERSION, "cwd": os.getcwd(), "folder": os.path.abspath(info.folder), "tree": tree,
            "model": _stat_key(info.model), "code": _code_key(),
            "info": {"name": info.name, "folder": info.folder, "config": info.config, "model": info.model,
                     "sessions": sessions}}


def _from_record(record):
    from calib.campaign import SessionRef

    d = record["info"]
    sessions = {}
    for ref in d["sessions"]:
        ref = dict(ref, tracker_path=Path(ref["tracker_path"]))
        ref["robot_path"] = None if ref["robot_path"] is None else Path(ref["robot_path"])
        sessions[ref["key"]] = SessionRef(**ref)
    return CampaignInfo(d["name"], d["folder"], d["config"], d["model"], sessions)


#: abspath of a campaign folder -> the digest of the stat of every file below it (this parse)
CAMPAIGN_TREES = {}


def _digest_of(value):
    import hashlib
    import json

    return hashlib.sha256(json.dumps(value).encode()).hexdigest()[:16]


def load_campaign_cached(folder):
    """:func:`load_campaign`, from the cache when nothing it depends on changed (above)."""
    import json

    from calib.files import atomic_path

    tree, path = _tree_key(folder), _cache_file(folder)
    CAMPAIGN_TREES[os.path.abspath(folder)] = _digest_of(tree)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
        if (record["version"], record["cwd"], record["folder"], record["tree"], record["code"]) == (
            _CACHE_VERSION, os.getcwd(), os.path.abspath(folder), tree, _code_key()
        ) and record["model"] == _stat_key(record["info"]["model"]):
            return _from_record(record)
    except (OSError, ValueError, KeyError, TypeError):
        pass  # no cache, or one of another layout: load afresh
    info = load_campaign(folder)
    record = _cache_record(info, tree)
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


def _dry_run():
    """Whether this is `snakemake -n` (at parse time the workflow object does not know yet)."""
    for arg in sys.argv[1:]:
        if arg in ("-n", "--dry-run", "--dryrun") or (
            arg.startswith("-") and not arg.startswith("--") and arg[1:].isalpha() and "n" in arg[1:]
        ):
            return True
    return workflow.dryrun


def find_campaigns():
    """name -> CampaignInfo of the campaigns this run processes."""
    if config.get("campaign"):
        folders = [config["campaign"]]
    else:
        raw = Path(config["raw_dir"])
        folders = sorted(str(p.parent) for p in raw.glob(f"*/{CONFIG_FILE}"))
        if not folders:
            raise WorkflowError(f"no campaign under {raw}/ (a folder with a {CONFIG_FILE}); "
                                "add one, or run with --config campaign=<folder>")
    found = {}
    for folder in folders:
        try:
            info = load_campaign_cached(folder)
        except WorkflowError:
            # the folder changed so that it cannot be read: what was made from it is stale
            if not _dry_run():
                from calib.stale import describe, remove_stale

                message = describe(remove_stale(Path.cwd()), Path.cwd())
                if message:
                    print(message, file=sys.stderr)
            raise
        if info.name in found:
            first, second = (clean(f, newlines=False) for f in (found[info.name].folder, info.folder))
            raise WorkflowError(f"campaigns {first} and {second} are both named {info.name!r}, and "
                                f"results/{info.name}/ can hold one of them: set a different `name:` in "
                                f"{first}/{CONFIG_FILE} or {second}/{CONFIG_FILE}")
        found[info.name] = info
    for info in found.values():
        check_results_folder(info)
    return found


def _identity_error(name, recorded, folder):
    old, new = clean(recorded, newlines=False), clean(folder, newlines=False)
    if Path(recorded).is_dir():
        what = f"results/{name}/ was made from the campaign folder {old}, and {new} is another folder named {name!r}"
    else:
        what = (f"results/{name}/ was made from the campaign folder {old}, which is not there any more, and {new} is "
                f"also named {name!r}: if it is that folder moved, this is the same situation (its results were "
                "made at the old place)")
    return WorkflowError(
        f"{what}. Results of two folders must not mix. Either\n"
        f"  - give {new} its own name: set `name:` in {new}/{CONFIG_FILE}, or\n"
        f"  - replace the old results: run with --config replace_results={name}, which removes results/{name}/, "
        f"reports/{name}/ and logs/{name}/ and makes them again from {new}"
    )


def check_results_folder(info):
    """Stop before any job if results/<name>/ was made from another campaign folder (or from this
    one at another path), unless config["replace_results"] names it: then remove the old results,
    reports and logs of that name. Record the folder in results/<name>/ the first time
    (calib._workflow.campaign_key: relative to the project when inside it, so that a project
    copied whole keeps it; not on a dry run, which writes nothing). README, "When something goes
    wrong"."""
    results, folder = Path("results", info.name), campaign_key(info.folder)
    recorded = recorded_campaign(results)
    # (a record relative to the project resolves against the working directory, as when written)
    if recorded is not None and Path(recorded).resolve() != Path(folder).resolve():
        if config["replace_results"] != info.name:
            raise _identity_error(info.name, recorded, info.folder)
        old = [Path(top, info.name) for top in ("results", "reports", "logs") if Path(top, info.name).exists()]
        shown = ", ".join(f"{p.as_posix()}/" for p in old)
        if _dry_run():
            print(f"replace_results={info.name}: a run would remove {shown} (made from "
                  f"{clean(recorded, newlines=False)}) and make everything again; this dry run lists "
                  "the jobs as the files are now", file=sys.stderr)
            return
        for path in old:
            shutil.rmtree(path)
        print(f"replace_results={info.name}: removed {shown} (made from {clean(recorded, newlines=False)}); "
              f"making them again from {clean(info.folder, newlines=False)}", file=sys.stderr)
    if recorded != folder and not _dry_run():
        _RECORDS.append((results, folder))


# written when the first job starts (onstart: record_campaigns), so that a run that stops before
# any job, at the parse or the DAG, leaves no results/<name>/ behind
_RECORDS = []


def record_campaigns():
    """Record each campaign folder in its results/<name>/ (check_results_folder)."""
    for results, folder in _RECORDS:
        record_campaign(results, folder)


CAMPAIGNS = find_campaigns()


# A run of many campaigns plans one job per campaign, which runs that campaign's stages in a
# Snakemake run of its own (calib.campaign_jobs, workflow/rules/campaign.smk): Snakemake's
# cost per job and file would otherwise make the plan of 100 campaigns take 10 s. `auto` does
# so from AUTO_CAMPAIGN_JOBS campaigns on, never for --config campaign=<folder>; docs/FLEET.md.
AUTO_CAMPAIGN_JOBS = 11


def _campaign_jobs():
    mode = config["campaign_jobs"]
    if mode == "auto":
        return not config.get("campaign") and len(CAMPAIGNS) >= AUTO_CAMPAIGN_JOBS
    return mode == "campaigns"


CAMPAIGN_JOBS = _campaign_jobs()


def _stage_processes():
    """Whether this run's jobs run in processes forked from a fork server (calib.runtime.
    runner.use_processes): in a run that executes jobs on more than one core, here, with a campaign
    whose results are not made yet (a first run: every stage to do). Not in dry runs, not in
    the job steps a cluster runs (one job each), not with --cores 1 (threads then cost
    nothing), not in a re-run (a few jobs, mostly, which end before the server has its
    imports: it would cost ~1.5 s of CPU for nothing)."""
    if _dry_run() or not workflow.is_main_process or CAMPAIGN_JOBS:
        return False
    if all(Path(model_paths(c)["parameters"]).exists() for c in CAMPAIGNS):
        return False
    try:
        return workflow._cores > 1
    except (AttributeError, KeyError, TypeError):
        return False




def _alternatives(values):
    """A regex matching exactly one of ``values``."""
    values = sorted(set(values), key=lambda v: (-len(v), v))
    return "|".join(re.escape(v) for v in values) if values else "(?!)"


ALL_KEYS = [key for info in CAMPAIGNS.values() for key in info.sessions]
AXES_KEYS = [key for info in CAMPAIGNS.values() for key in info.sessions
             if info.sessions[key].kind in ("sweep", "link")]
WILDCARDS = {
    "c": _alternatives(CAMPAIGNS),
    "key": _alternatives(ALL_KEYS),
    "m": _alternatives(m for info in CAMPAIGNS.values() for m in info.mechanisms),
    "model": _alternatives(m for info in CAMPAIGNS.values() for m in info.iso_models),
}
#: only sweep and link sessions have circle fits
AXES_KEY = _alternatives(AXES_KEYS)


def campaign(wildcards):
    return CAMPAIGNS[wildcards.c]


# Of the jobs ready at once, Snakemake starts those of the highest priority first. The world
# frame waits for the ingest of world/*, the joints for it and the axes, and the end
# effector, model and report follow one another: those go first, so that the ISO runs and
# the recording fill the gaps instead of holding up the long chain (cold fixture ~1.5 s less).
CRITICAL_PATH = 10


def ingest_priority(wildcards):
    """The world sessions first (every registration needs world/nests) and the tool sessions
    (the end effector waits for them), the sweeps and links next, the ISO sessions last."""
    kind = CAMPAIGNS[wildcards.c].sessions[wildcards.key].kind
    return {"nests": CRITICAL_PATH + 1, "plate": CRITICAL_PATH, "origin": CRITICAL_PATH, "guide": CRITICAL_PATH,
            "tool": CRITICAL_PATH, "sweep": CRITICAL_PATH - 1, "link": CRITICAL_PATH - 1}.get(kind, 0)


def session(wildcards):
    info = campaign(wildcards)
    if wildcards.key not in info.sessions:
        raise WorkflowError(f"campaign {info.name} ({info.folder}) has no session {wildcards.key}")
    return info.sessions[wildcards.key]


# ---------------------------------------------------------------------------------------
# Paths of the artifacts (docs/CAMPAIGN.md, "What the pipeline writes")
# ---------------------------------------------------------------------------------------

WORLD_KEYS = ("world/nests", "world/origin", "world/plate", "world/guide")
#: the session whose tracker frame every other session is registered to
NESTS_KEY = "world/nests"


def ingest_path(c, key):
    return f"results/{c}/ingest/{key}.parquet"


def station_path(c, key):
    return f"results/{c}/ingest/{key}.station.parquet"


def axes_path(c, key):
    return f"results/{c}/axes/{key}.parquet"


def residuals_path(c, key):
    return f"results/{c}/axes/{key}.residuals.parquet"


def axes_outliers_path(c, key):
    """The shots the circle and link-frame fits of one session left out."""
    return f"results/{c}/axes/{key}.outliers.parquet"


def world_outliers_path(c):
    """The shots the world frame's fits left out."""
    return f"results/{c}/world.outliers.parquet"


def world_path(c):
    return f"results/{c}/world.parquet"


def joints_path(c, m):
    return f"results/{c}/joints/{m}.parquet"


def estimates_path(c, m):
    return f"results/{c}/joints/{m}.estimates.parquet"


def stage_path(c, stage, m):
    """offsets, assembly or lengths of mechanism ``m``."""
    return f"results/{c}/{stage}/{m}.parquet"


def iso_path(c, model):
    return f"results/{c}/iso/{model}.parquet"


#: the end-effector stage's tables (results/<c>/endeffector/<kind>.parquet)
ENDEFFECTOR_KINDS = ("parameters", "residuals", "identifiability", "combinations")


def endeffector_paths(c):
    return {kind: f"results/{c}/endeffector/{kind}.parquet" for kind in ENDEFFECTOR_KINDS}


def model_paths(c):
    return {"model": f"results/{c}/model/calibrated.yaml",
            "parameters": f"results/{c}/model/parameters.parquet"}


def program_path(c):
    return f"results/{c}/model/iso_program_calibrated.csv"


def report_paths(c):
    return {"html": f"reports/{c}/report.html", "rrd": f"reports/{c}/campaign.rrd"}


# ---------------------------------------------------------------------------------------
# Input functions
# ---------------------------------------------------------------------------------------


def ingest_inputs(wildcards):
    """The raw files of one session, the campaign.yaml and the nominal model."""
    info, ref = campaign(wildcards), session(wildcards)
    files = {"tracker": _short(ref.tracker_path), "campaign": info.campaign_yaml, "model": info.model}
    if ref.robot_path is not None:
        files["robot"] = _short(ref.robot_path)
    if ref.key != NESTS_KEY:  # registered to the tracker frame of world/nests
        files["nests"] = ingest_path(wildcards.c, NESTS_KEY)
    return files


def world_inputs(wildcards):
    return [ingest_path(wildcards.c, key) for key in WORLD_KEYS]


def mechanism_axes(wildcards):
    """Axes tables and residuals of every sweep and link session of mechanism ``m``."""
    info = campaign(wildcards)
    if wildcards.m not in info.mechanisms:
        raise WorkflowError(f"campaign {info.name}: no nests.{wildcards.m} in {info.campaign_yaml}")
    keys = info.mechanism_keys(wildcards.m)
    return {"world": world_path(wildcards.c),
            "axes": [axes_path(wildcards.c, k) for k in keys],
            "residuals": [residuals_path(wildcards.c, k) for k in keys],
            "stations": [station_path(wildcards.c, k) for k in keys],
            "nominal": info.model}


def endeffector_inputs(wildcards):
    """The world frame, every mechanism's joint points and the tool sessions."""
    c, info = wildcards.c, campaign(wildcards)
    if not info.tool_keys:
        raise WorkflowError(f"campaign {info.name}: no tool/ session in {info.folder}")
    return {"world": world_path(c),
            "joints": [joints_path(c, m) for m in info.mechanisms],
            "estimates": [estimates_path(c, m) for m in info.mechanisms],
            "sessions": [ingest_path(c, k) for k in info.tool_keys],
            "stations": [station_path(c, k) for k in info.tool_keys],
            "nominal": info.model}


def uncertainty_paths(c):
    return {"budget": f"results/{c}/uncertainty/budget.parquet", "map": f"results/{c}/uncertainty/map.parquet"}


def uncertainty_inputs(wildcards):
    """The calibrated model, the end-effector fit, the sweeps' circle fits (the tracker's
    noise), the ISO runs of the nominal program (the robot's repeatability), their stations."""
    c, info = wildcards.c, campaign(wildcards)
    if not info.tool_keys:
        raise WorkflowError(f"campaign {info.name}: no tool/ session in {info.folder}")
    sweeps = [k for k, ref in info.sessions.items() if ref.kind == "sweep"]
    iso = info.keys("iso/nominal/")
    ee = endeffector_paths(c)
    return {"model": model_paths(c)["model"], "parameters": ee["parameters"], "residuals": ee["residuals"],
            "world": world_path(c),
            "sweeps": [ingest_path(c, k) for k in sweeps],
            "axes": [axes_path(c, k) for k in sweeps],
            "axes_residuals": [residuals_path(c, k) for k in sweeps],
            "iso_sessions": [ingest_path(c, k) for k in iso],
            "stations": [station_path(c, k) for k in (*sweeps, *iso, *info.tool_keys)]}


def parameter_inputs(wildcards):
    """World frame, groups 2–4 of every mechanism and, with tool sessions, groups 5–6."""
    info = campaign(wildcards)
    tables = [stage_path(wildcards.c, stage, m) for m in info.mechanisms for stage in ("offsets", "assembly", "lengths")]
    if info.tool_keys:
        tables.append(endeffector_paths(wildcards.c)["parameters"])
    return {"world": world_path(wildcards.c), "parameters": tables, "nominal": info.model}


def iso_inputs(wildcards):
    info = campaign(wildcards)
    keys = info.keys(f"iso/{wildcards.model}/")
    if not keys:
        raise WorkflowError(f"campaign {info.name}: no sessions under {info.folder}/iso/{wildcards.model}/")
    return {"world": world_path(wildcards.c), "sessions": [ingest_path(wildcards.c, k) for k in keys],
            "stations": [station_path(wildcards.c, k) for k in keys]}


def iso_settings(wildcards):
    """campaign.yaml ``iso:`` in mm (its lengths are in units.length; gamma is in degrees)."""
    info = campaign(wildcards)
    iso = calib_iso_settings(info.config)
    if iso is None:
        raise WorkflowError(f"campaign {info.name}: {info.campaign_yaml} has no iso: block")
    return iso


def validation_path(c):
    return f"results/{c}/validation.parquet"


def validation_inputs(wildcards):
    """The validate/ sessions (their stations), the world frame, the model and its budget."""
    c, info = wildcards.c, campaign(wildcards)
    keys = info.keys("validate/")
    if not keys or not info.tool_keys:
        raise WorkflowError(f"campaign {info.name}: no validate/ session, or no tool/ session for its budget")
    return {"world": world_path(c), "sessions": [ingest_path(c, k) for k in keys],
            "stations": [station_path(c, k) for k in keys], "model": model_paths(c)["model"],
            "budget": uncertainty_paths(c)["budget"], "parameters": endeffector_paths(c)["parameters"]}


def verdict_path(c):
    return f"results/{c}/verdict.parquet"


def verdict_inputs(wildcards):
    """The after-calibration ISO table, the current ISO program and the runs it must match."""
    c, info = wildcards.c, campaign(wildcards)
    runs = info.keys("iso/calibrated/")
    inputs = {"campaign": info.campaign_yaml}
    if runs:
        inputs |= {"iso": iso_path(c, "calibrated"), "runs": [ingest_path(c, k) for k in runs]}
        if "iso" in info.config:
            inputs["program"] = program_path(c)
    return inputs


def tracker_mpe(wildcards):
    """campaign.yaml's tracker.mpe (µm, µm/m), None when not given (calib.limits has the default)."""
    return (campaign(wildcards).config.get("tracker") or {}).get("mpe")


def smr_radius(wildcards):
    return smr_radius_mm(campaign(wildcards).config)


def report_inputs(wildcards):
    """Everything the report and the recording show, by kind (calib.report's ``inputs``)."""
    c, info = wildcards.c, campaign(wildcards)
    axes_keys = [k for m in info.mechanisms for k in info.mechanism_keys(m)]
    model = [model_paths(c)["model"]]
    if "iso" in info.config:
        model.append(program_path(c))
    return {
        "campaign": info.campaign_yaml,
        "ingest": [ingest_path(c, k) for k in info.sessions],
        "world": [world_path(c)],
        "axes": [axes_path(c, k) for k in axes_keys],
        "residuals": [residuals_path(c, k) for k in axes_keys],
        "joints": [joints_path(c, m) for m in info.mechanisms],
        "estimates": [estimates_path(c, m) for m in info.mechanisms],
        "parameters": [model_paths(c)["parameters"]],
        "iso": [iso_path(c, model) for model in info.iso_models],
        "model": model,
        "endeffector": list(endeffector_paths(c).values()) if info.tool_keys else [],
        "uncertainty": list(uncertainty_paths(c).values()) if info.tool_keys else [],
        "verdict": [verdict_path(c)],
        "validation": [validation_path(c)] if info.tool_keys and info.keys("validate/") else [],
        "outliers": [world_outliers_path(c)] + [axes_outliers_path(c, k) for k in axes_keys],
        "stations": [station_path(c, k) for k in info.sessions],
    }


REPORT_KEYS = ("ingest", "world", "axes", "residuals", "joints", "estimates", "parameters", "iso", "model",
               "endeffector", "uncertainty", "verdict", "validation", "stations", "outliers")


def all_results(c):
    """Every results/ artifact of campaign ``c``."""
    info = CAMPAIGNS[c]
    files = [ingest_path(c, k) for k in info.sessions] + [station_path(c, k) for k in info.sessions]
    files += [world_path(c), world_outliers_path(c)]
    for m in info.mechanisms:
        for k in info.mechanism_keys(m):
            files += [axes_path(c, k), residuals_path(c, k), axes_outliers_path(c, k)]
        files += [joints_path(c, m), estimates_path(c, m)]
        files += [stage_path(c, stage, m) for stage in ("offsets", "assembly", "lengths")]
    if info.tool_keys:
        files += list(endeffector_paths(c).values())
        files += list(uncertainty_paths(c).values())
        if info.keys("validate/"):
            files.append(validation_path(c))
    files += list(model_paths(c).values())
    if "iso" in info.config:
        files.append(program_path(c))
    files += [iso_path(c, model) for model in info.iso_models]
    files.append(verdict_path(c))
    return files



# ---------------------------------------------------------------------------------------
# The fleet: robot histories and the index (workflow/rules/fleet.smk, docs/FLEET.md)
# ---------------------------------------------------------------------------------------

from calib.store.paths import serial_slug

#: campaign names that would share a path with the fleet's outputs
RESERVED_NAMES = ("fleet", "robots", "index.html", "index.log")
INDEX = "reports/index.html"


def find_robots(campaigns):
    """slug -> (robot_serial, [campaign names]) of the campaigns that give a serial.

    Stops before any job if a campaign's name is reserved for the fleet's outputs, or if two
    different serials would share a file name."""
    robots = {}
    for name, info in campaigns.items():
        if name in RESERVED_NAMES:
            raise WorkflowError(f"{clean(info.campaign_yaml, newlines=False)}: name {quote(name)} is reserved "
                                f"(results/fleet/, reports/robots/, {INDEX} and logs/index.log belong to the fleet's outputs); set another `name:`")
        serial = info.config.get("robot_serial")
        if serial is None:
            continue
        slug = serial_slug(serial)
        known, members = robots.setdefault(slug, (serial, []))
        if known != serial:
            raise WorkflowError(f"robot serials {quote(known)} and {quote(serial)} both give the file name "
                                f"{slug!r}: change one of them")
        members.append(name)
    return dict(sorted(robots.items()))


def other_campaigns():
    """name -> CampaignInfo of the campaigns this run does not process whose results are here
    and whole: results/<name>/ records a campaign folder that is still there and readable, and
    every file the fleet's pages read of it exists. The fleet's pages are made from these and
    this run's campaigns, so that a run of one campaign keeps its robot's history and the index
    whole (docs/FLEET.md). Their files are sources here (the wildcard c allows only this run's
    campaigns): nothing of theirs is re-made."""
    others = {}
    for record in sorted(Path("results").glob(f"*/{CAMPAIGN_RECORD}")):
        name = record.parent.name
        folder = recorded_campaign(record.parent)
        if name in CAMPAIGNS or name in RESERVED_NAMES or folder is None or not Path(folder).is_dir():
            continue
        try:
            info = load_campaign_cached(folder)
        except WorkflowError:
            continue
        if info.name == name and all(Path(f).is_file() for f in _plain_files(name, info)):
            others[name] = info
    return others



def fleet_templates():
    """The version of the fleet pages' templates: history*.j2 and index*.j2 of
    calib/report/templates and the files they include (macros.html.j2, report.css). The
    stage_code of these rules does not cover them (calib._codehash gives the templates folder
    to the campaign report's module only), so it is a param of its own."""
    import hashlib

    folder = CALIB / "report" / "templates"
    files = sorted({*folder.glob("history*.j2"), *folder.glob("index*.j2"), folder / "macros.html.j2",
                    folder / "report.css"})
    digest = hashlib.sha256()
    for f in files:
        digest.update(b"\0".join([f.name.encode(), f.read_bytes(), b""]))
    return digest.hexdigest()[:16]


FLEET_TEMPLATES = fleet_templates()


def history_paths(slug):
    return {"drift": f"results/fleet/{slug}.drift.parquet",
            "accuracy": f"results/fleet/{slug}.accuracy.parquet",
            "html": f"reports/robots/{slug}.html"}


def fleet_paths():
    """The fleet's outputs: every robot's history and the index."""
    return [INDEX] + [path for slug in ROBOTS for path in history_paths(slug).values()]


def campaign_files(c, info=None):
    """What a history or the index reads of campaign ``c`` (calib.report.history.CampaignFiles)."""
    info = FLEET[c] if info is None else info
    return {"name": c, "serial": info.config.get("robot_serial"), "robot": info.config.get("robot", ""),
            "parameters": model_paths(c)["parameters"],
            "iso": {model: iso_path(c, model) for model in info.iso_models},
            "sessions": [ingest_path(c, key) for key in info.sessions],
            "acceptance": info.config.get("acceptance"), "report": report_paths(c)["html"]}


def _plain_files(c, info=None, with_parameters=True):
    f = campaign_files(c, info)
    return ([f["parameters"]] if with_parameters else []) + list(f["iso"].values()) + f["sessions"]


def _files(c, with_parameters=True):
    if CAMPAIGN_JOBS and c in CAMPAIGNS:  # made by the campaign's job, which ends with its record
        return [campaign_record(c)]
    return _plain_files(c, with_parameters=with_parameters)


def robot(wildcards):
    if wildcards.serial not in ROBOTS:
        raise WorkflowError(f"no campaign has the robot serial of {wildcards.serial!r}")
    return ROBOTS[wildcards.serial]


def history_inputs(wildcards):
    """The parameter tables, ISO tables and session tables of the robot's campaigns."""
    return [path for c in robot(wildcards)[1] for path in _files(c)]


def index_inputs(wildcards):
    """Every campaign's ISO and session tables, and every robot's history tables (not the
    campaigns' reports: the index only links to them, and a report's edit changes nothing in it)."""
    campaigns = [path for c in FLEET for path in _files(c, with_parameters=False)]
    robots = [history_paths(slug)[kind] for slug in ROBOTS for kind in ("drift", "accuracy", "html")]
    return {"campaigns": campaigns, "robots": robots}


def index_robots():
    """slug -> the robot's serial, page and tables, as calib.report.history.write_index reads them."""
    return {slug: {"serial": serial, "page": history_paths(slug)["html"], "robot": FLEET[names[0]].config.get("robot", ""),
                   "drift": history_paths(slug)["drift"], "accuracy": history_paths(slug)["accuracy"]}
            for slug, (serial, names) in ROBOTS.items()}


#: the campaigns of the fleet's pages: this run's, and the others whose results are here
# (not in a campaign's job of a fleet run, calib.campaign_jobs: it makes no fleet page, and its
# fleet run has every campaign)
_CAMPAIGN_JOB = bool(config.get("campaign")) and config["campaign_jobs"] == "stages"
FLEET = CAMPAIGNS if _CAMPAIGN_JOB else dict(sorted({**CAMPAIGNS, **other_campaigns()}.items()))
ROBOTS = find_robots(FLEET)


def end_of_run():
    """What a run does last (onsuccess and onerror, when the scheduler has stopped): make the
    process's exit quick.

    - Cancel the timers Snakemake's job rate limiter (--max-jobs-per-timespan, 100/1s) starts
      at every scheduling round: each is a thread Python waits for at exit (up to 1 s), and
      none has anything left to wake.
    - Freeze the garbage collector's objects: at exit Python would search the millions of
      objects of the DAG, pandas, scipy, plotly … for cycles once more, ~0.8 s, only to free
      memory the process is about to give back (every output is written and closed by now)."""
    import gc
    import threading

    gc.freeze()

    for thread in threading.enumerate():
        function = getattr(thread, "function", None)
        if isinstance(thread, threading.Timer) and "_schedule_reevalutation" in getattr(function, "__qualname__", ""):
            thread.cancel()


def run_summary():
    """The lines a run ends with (calib.summary.fleet_summary): every campaign's outcome, the
    failed jobs of this run named by stage and log file."""
    from calib.summary import failures, fleet_summary

    # the scheduler's record of the jobs that failed (an attribute of snakemake's scheduler:
    # none found means none known, and every campaign is then done or not run)
    failed = getattr(getattr(workflow, "scheduler", None), "failed", None) or ()
    jobs = [(job.rule.name, dict(job.wildcards_dict), [str(p) for p in job.log]) for job in failed
            if hasattr(job, "rule")]
    acceptance = {name: info.config.get("acceptance") for name, info in CAMPAIGNS.items()}
    return fleet_summary(acceptance, Path("results"), Path("reports"), failures(jobs))


wildcard_constraints:
    c=WILDCARDS["c"],
    key=WILDCARDS["key"],
    m=WILDCARDS["m"],
    model=WILDCARDS["model"],


# ---------------------------------------------------------------------------------------
# A campaign as one job (CAMPAIGN_JOBS: workflow/rules/campaign.smk, calib.campaign_jobs)
# ---------------------------------------------------------------------------------------

from calib.store.paths import RUN_RECORD as _RECORD


def campaign_record(c):
    """The record a campaign's job ends with: results/<c>/campaign_run.json."""
    return f"results/{c}/{_RECORD}"


def campaign_targets(c):
    """What a campaign's own run makes: its results, report and recording (not the fleet's
    pages, which the fleet run makes from every campaign)."""
    return ["all_results", *report_paths(c).values()]


def campaign_outputs(c):
    """Every output of campaign ``c``'s own run."""
    return [*all_results(c), *report_paths(c).values()]


def campaign_settings():
    """The workflow settings a campaign's own run gets: all but which campaigns and how, and
    replace_results, which this run has done at its parse (check_results_folder)."""
    return {k: v for k, v in config.items() if k not in ("campaign", "campaign_jobs", "replace_results")}


def all_stage_codes():
    """One digest of every stage's code version (by script name, so not of where the project
    is): editing any stage re-runs every campaign's job, whose own run then re-runs only the
    stages of that code."""
    return _digest_of(sorted((Path(script).name, code) for script, code in _stage_codes().items()))


def _forget_incomplete_records():
    """Remove the record of a campaign whose outputs are not all there (a report deleted,
    results removed as stale), so that its job runs again; a record is bookkeeping, never data."""
    for c in CAMPAIGNS:
        record = Path(campaign_record(c))
        if record.is_file() and not all(os.path.exists(p) for p in campaign_outputs(c)):
            record.unlink()


if CAMPAIGN_JOBS:
    _forget_incomplete_records()


# (last, once the paths above are defined; still before the rules are read and the DAG is built,
# which the server's imports overlap)
if _stage_processes():
    from calib.runtime.runner import use_processes

    use_processes()
