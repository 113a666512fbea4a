# What the rules share: which campaigns there are (calib.runtime.campaigns), their jobs' inputs
# (calib.runtime.inputs, every path calib.store.paths's), the fleet (calib.runtime.fleet), the
# wildcards and the run's end. Small functions only (no rules); evaluated when the DAG is built.
#
# A campaign is a folder with a campaign.yaml (docs/CAMPAIGN.md). Which campaigns:
# config["campaign"] if given (one folder anywhere), else every folder under config["raw_dir"]
# that has a campaign.yaml. Its sessions are found from its file names now, so adding files to
# a campaign adds jobs and re-runs only the jobs whose inputs they are.

import os
import re
import sys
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

from calib.runtime.code_versions import cached_code_versions
from calib.campaign import smr_radius_mm
from calib.campaign import iso_settings as calib_iso_settings
from calib.runtime.campaign_plan import campaign_settings, campaign_targets, forget_incomplete_records, use_campaign_jobs
from calib.runtime.campaigns import Discovery, code_key, digest_of, is_dry_run
from calib.runtime import inputs as I
from calib.runtime.inputs import CRITICAL_PATH, WORLD_KEYS
from calib.runtime.fleet import find_robots, fleet_templates, other_campaigns
from calib.runtime.runner import run_script, use_processes
from calib.runtime.settings import Settings
from calib.runtime.shutdown import quick_exit
from calib.store.paths import (  # the results layout: every artifact's path
    INDEX, INDEX_LOG, REPORT_KEYS, axes_outliers_path, axes_path, campaign_record,
    endeffector_paths, estimates_path, fit_quality_path, history_paths, ingest_path,
    iso_directions_path, iso_path, iso_shots_path, joints_path, log_path, model_paths,
    program_path, report_paths, residuals_path, stage_path, station_path, uncertainty_paths,
    validation_path, verdict_path, world_outliers_path, world_path,
)


def stage_script(rule):
    """``rule``'s script, workflow/scripts/<rule>.py: what its jobs run (``run:
    run_script(stage_script(rule), …)``, in this process: calib.runtime.runner.run_script) and what its
    code version covers."""
    return PROJECT / "workflow" / "scripts" / f"{rule}.py"


def stage_code(rule):
    """The version of the code ``rule``'s script (workflow/scripts/<rule>.py) uses: the calib
    definitions its imports lead to, transitively, and the data files they read
    (calib.runtime.codehash). Every rule has it among its settings (calib.runtime.settings), so editing
    that code re-runs the rule and editing code the rule does not use re-runs nothing."""
    return _stage_codes()[str(stage_script(rule))]


_STAGE_CODES = {}


def _stage_codes():
    """The code version of every script of workflow/scripts, once per parse, kept in
    .snakemake/medrue/code.json until a file of calib/ or a script changes (~0.5 s saved at
    every start: calib.runtime.code_versions.cached_code_versions)."""
    if not _STAGE_CODES:
        scripts = sorted((PROJECT / "workflow" / "scripts").glob("*.py"))
        _STAGE_CODES.update(cached_code_versions(scripts, Path(".snakemake", "medrue", "code.json")))
    return _STAGE_CODES


def _dry_run():
    return is_dry_run(sys.argv[1:], workflow.dryrun)


# The campaigns of this run, each folder validated and its sessions found (from a cache kept in
# .snakemake/medrue/campaigns/ while nothing they depend on changes), checked against the folder
# their results/<name>/ was made from (calib.runtime.campaigns; docs/FLEET.md, "Scale").
DISCOVERY = Discovery(config, _dry_run(), code_key(PROJECT, CALIB))
#: abspath of a campaign folder -> the digest of the stat of every file below it (this parse)
CAMPAIGN_TREES = DISCOVERY.trees
load_campaign_cached = DISCOVERY.load_cached
record_campaigns = DISCOVERY.record

CAMPAIGNS = DISCOVERY.find()


# A run of many campaigns plans one job per campaign (calib.runtime.campaign_plan, docs/FLEET.md)
CAMPAIGN_JOBS = use_campaign_jobs(config, len(CAMPAIGNS))


def _stage_processes():
    """Whether this run's jobs run in processes forked from a fork server (calib.runtime.
    runner.use_processes): in a run that executes jobs on more than one core, here. Not in dry
    runs, not in the job steps a cluster runs (one job each), not with --cores 1 (threads then
    cost nothing). A re-run too: its report and recording, in threads of this process, would
    take turns at the interpreter's lock (a new ISO run: 3.3 s of report for 1.7 s of CPU)."""
    if _dry_run() or not workflow.is_main_process or CAMPAIGN_JOBS:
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


# Of the jobs ready at once, Snakemake starts those of the highest priority first: the long
# chain of the world frame, the joints, the end effector, the model and the report goes first
# (calib.runtime.inputs.CRITICAL_PATH, ingest_priority).
def ingest_priority(wildcards):
    return I.ingest_priority(CAMPAIGNS[wildcards.c].sessions[wildcards.key].kind)


# Input functions: each job's inputs from its campaign (calib.runtime.inputs; every path is
# calib.store.paths's)
def _of_campaign(inputs, *wildcard_names):
    """An input function: ``inputs(c, the campaign, *those wildcards' values)``."""
    return lambda w: inputs(w.c, campaign(w), *(w[name] for name in wildcard_names))


ingest_inputs = _of_campaign(I.ingest_inputs, "key")
mechanism_axes = _of_campaign(I.mechanism_axes, "m")
iso_inputs = _of_campaign(I.iso_inputs, "model")
quality_inputs = _of_campaign(I.quality_inputs)
endeffector_inputs, uncertainty_inputs, parameter_inputs, validation_inputs, verdict_inputs, report_inputs = (
    _of_campaign(f) for f in (I.endeffector_inputs, I.uncertainty_inputs, I.parameter_inputs,
                              I.validation_inputs, I.verdict_inputs, I.report_inputs))


def world_inputs(wildcards):
    return I.world_inputs(wildcards.c)


def iso_settings(wildcards):
    return I.iso_settings(campaign(wildcards))


def tracker_mpe(wildcards):
    """campaign.yaml's tracker.mpe (µm, µm/m), None when not given (calib.limits has the default)."""
    return (campaign(wildcards).config.get("tracker") or {}).get("mpe")


def smr_radius(wildcards):
    return smr_radius_mm(campaign(wildcards).config)


def all_results(c):
    """Every results/ artifact of campaign ``c``."""
    return I.all_results(c, CAMPAIGNS[c])


# ---------------------------------------------------------------------------------------
# The fleet: robot histories and the index (workflow/rules/fleet.smk, docs/FLEET.md)
# ---------------------------------------------------------------------------------------


FLEET_TEMPLATES = fleet_templates(CALIB)


def fleet_paths():
    """The fleet's outputs: every robot's history and the index."""
    return [INDEX] + [path for slug in ROBOTS for path in history_paths(slug).values()]


def campaign_files(c):
    """What a history or the index reads of campaign ``c`` (calib.report.history.CampaignFiles)."""
    return I.campaign_files(c, FLEET[c])


def _files(c, with_parameters=True):
    if CAMPAIGN_JOBS and c in CAMPAIGNS:  # made by the campaign's job, which ends with its record
        return [campaign_record(c)]
    return I.plain_files(c, FLEET[c], with_parameters=with_parameters)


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
# (not in a campaign's job of a fleet run, calib.runtime.campaign_jobs: it makes no fleet page, and its
# fleet run has every campaign)
_CAMPAIGN_JOB = bool(config.get("campaign")) and config["campaign_jobs"] == "stages"
FLEET = CAMPAIGNS if _CAMPAIGN_JOB else dict(sorted({**CAMPAIGNS, **other_campaigns(CAMPAIGNS, load_campaign_cached)}.items()))
ROBOTS = find_robots(FLEET)


end_of_run = quick_exit  # onsuccess and onerror: calib.runtime.shutdown


def run_summary():
    """The lines a run ends with (calib.runtime.summary.fleet_summary): every campaign's outcome, the
    failed jobs of this run named by stage and log file."""
    from calib.runtime.summary import failures, fleet_summary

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
# A campaign as one job (CAMPAIGN_JOBS: workflow/rules/campaign.smk, calib.runtime.campaign_jobs)
# ---------------------------------------------------------------------------------------


def campaign_outputs(c):
    """Every output of campaign ``c``'s own run."""
    return [*all_results(c), *report_paths(c).values()]


def all_stage_codes():
    """One digest of every stage's code version (by script name, so not of where the project
    is): editing any stage re-runs every campaign's job, whose own run then re-runs only the
    stages of that code."""
    return digest_of(sorted((Path(script).name, code) for script, code in _stage_codes().items()))


if CAMPAIGN_JOBS:
    forget_incomplete_records(CAMPAIGNS, campaign_outputs)


STAGE_PROCESSES = _stage_processes()


def start_stage_processes():
    """Start the stage processes' fork server (onstart: only a run with jobs to do gets one)."""
    if STAGE_PROCESSES:
        use_processes()


# A run likely to have work (a first run, a campaign folder or the code changed) starts the server
# now, so that its imports overlap the parse and the DAG; a re-run when its first job starts
# (onstart), so that a no-op does not share its cores with the server's imports
if STAGE_PROCESSES and (DISCOVERY.changed or not all(Path(model_paths(c)["parameters"]).exists() for c in CAMPAIGNS)):
    use_processes()
