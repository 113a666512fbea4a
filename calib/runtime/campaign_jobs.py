"""A campaign as one job of a fleet run: its own Snakemake run of its stages, and its record.

Snakemake spends ~1.3 ms on each job of its graph and ~0.2 ms on each file between two jobs,
at every start, dry runs and no-op runs included. A campaign is ~35 stage jobs and ~300
files, ~0.1 s; a fleet of 100 campaigns would spend 10 s before doing anything. So a run of
many campaigns (``campaign_jobs`` in config/config.yaml, docs/FLEET.md) plans one job per
campaign instead, which runs the campaign's stages with the same workflow, in the same
folders, as ``snakemake --config campaign=<folder>`` would: the stage-level caching is that
run's, so only what changed in the campaign is made again.

The job's output is a record, ``results/<c>/campaign_run.json``: which folder, code and
settings the campaign was run with, when, and the SHA-256 of its report, recording and
parameter table. The job is re-run when the campaign folder's files change (the stat of each,
a param), when the code or the settings change, or when the record is missing; the workflow
removes a record whose campaign's outputs are not all there (a deleted report, results
removed as stale), so that the campaign is run again.

Functions
---------
campaign_command(snakefile, targets, configfile, cores) -> list[str]
    The command line of a campaign's own run.
run_campaign(...) -> Path
    Run it, its output to the job's log; write the record, or raise naming the failed stage.
inner_failures(log) -> list[tuple[str, str]]
    The failed stages and their logs, as the campaign's own run summed them up in its log.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from calib import artifact
from calib.store.paths import RUN_RECORD

__all__ = ["RECORD", "campaign_command", "inner_failures", "run_campaign"]

#: a campaign job's output, relative to results/<c>/
RECORD = RUN_RECORD
#: the record's layout
_RECORD_VERSION = 1


def campaign_command(snakefile: Path, targets: Sequence[str], configfile: Path, cores: int) -> list[str]:
    """``python -m snakemake`` making ``targets`` with ``configfile`` (which names the campaign
    folder and plans its stages: :func:`run_campaign`).

    Examples
    --------
    >>> campaign_command(Path("Snakefile"), ["all_results"], Path("c.json"), 1)[2:]
    ['snakemake', 'all_results', '--snakefile', 'Snakefile', '--cores', '1', '--nolock', '--configfile', 'c.json']
    """
    return [
        sys.executable,
        "-m",
        "snakemake",
        *targets,  # first: --configfile takes every word after it
        "--snakefile",
        str(snakefile),
        "--cores",
        str(cores),
        # The fleet run holds the directory's lock, and each campaign's run writes only its own
        # campaign's files. Two campaigns' runs that each took locks in .snakemake/locks would race:
        # one reads the lock files while the other removes its own (FileNotFoundError, seen in CI).
        "--nolock",
        "--configfile",
        str(configfile),
    ]


_FAILED = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*): FAILED at (?P<stages>.+)$")
_LOG = re.compile(r"^  log\s+(?P<log>\S.*)$")


def inner_failures(log: Path | str) -> list[tuple[str, str | None]]:
    """``(stage, log)`` of each failed stage in the summary a campaign's own run ended its log with.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = Path(tmp) / "campaign.log"
    ...     text = "F003: FAILED at ingest (joints/m1_q2)\\n  log        logs/F003/ingest/joints/m1_q2.log\\n"
    ...     _ = p.write_text("…\\n" + text)
    ...     inner_failures(p)
    [('ingest (joints/m1_q2)', 'logs/F003/ingest/joints/m1_q2.log')]
    """
    try:
        lines = Path(log).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    out: list[tuple[str, str | None]] = []
    for i, line in enumerate(lines):
        m = _FAILED.match(line)
        if not m:
            continue
        logs = []
        for follow in lines[i + 1 :]:
            lm = _LOG.match(follow)
            if not lm:
                break
            logs.append(lm["log"])
        stages = m["stages"].split("; ")
        out = [(stage, logs[k] if k < len(logs) else None) for k, stage in enumerate(stages)]
    return out


def _digests(paths: Sequence[str]) -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for p in paths:
        try:
            out[p] = artifact.file_sha256(p)
        except OSError:
            out[p] = None
    return out


def run_campaign(
    *,
    name: str,
    folder: str,
    snakefile: Path,
    settings: Mapping[str, Any],
    targets: Sequence[str],
    record: Path | str,
    outputs: Sequence[str],
    cores: int,
    log: Path | str,
    code: str,
) -> Path:
    """Run campaign ``name``'s stages (its own Snakemake run), then write its record.

    Parameters
    ----------
    name, folder : the campaign's name and folder.
    snakefile : the workflow's Snakefile.
    settings : the workflow configuration of the fleet run (config/config.yaml and --config);
        the campaign's run gets it with ``campaign`` set to ``folder``.
    targets : what the campaign's run makes (its results, report and recording).
    record : the record to write (``results/<name>/campaign_run.json``).
    outputs : the files whose SHA-256 the record keeps (report, recording, parameter table).
    cores : the cores of the campaign's run.
    log : where the campaign's run writes what it prints.
    code : the code version of every stage (what the job's param compares).

    Raises
    ------
    SystemExit
        When the campaign's run failed: ``Error in campaign <name>:`` and the failed stages
        with their logs, as its own summary gives them.
    """
    log = Path(log)
    log.parent.mkdir(parents=True, exist_ok=True)
    configfile = Path(".snakemake", "medrue", "campaign_jobs", f"{name}.json")
    configfile.parent.mkdir(parents=True, exist_ok=True)
    artifact.write_text(
        json.dumps({**settings, "campaign": folder, "campaign_jobs": "stages"}, indent=1, sort_keys=True) + "\n",
        configfile,
    )
    env = dict(os.environ)
    env.pop("SNAKEMAKE_PROFILE", None)  # a cluster profile is the fleet run's; this one runs here
    command = campaign_command(snakefile, targets, configfile, cores)
    start = time.time()
    with open(log, "w", encoding="utf-8") as out:
        out.write(f"campaign {name}: its stages, by {' '.join(command[1:])}\n")
        out.flush()
        status = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT, env=env, check=False).returncode
    if status != 0:
        failed = inner_failures(log)
        where = "\n".join(f"  {stage}" + (f"  (log {stage_log})" if stage_log else "") for stage, stage_log in failed)
        raise SystemExit(
            f"Error in campaign {name}: its run stopped (status {status})"
            + (f" at\n{where}" if where else "")
            + f"\nsee {log.as_posix()}"
        )
    body = {
        "version": _RECORD_VERSION,
        "campaign": name,
        "folder": folder,
        "code": code,
        "settings": dict(settings),
        "command": command[1:],
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(start)),
        "seconds": round(time.time() - start, 3),
        "outputs_sha256": _digests(outputs),
    }
    return artifact.write_text(json.dumps(body, indent=1, sort_keys=True) + "\n", record)
