"""The workflow as a user runs it: project copies, the one snakemake command, its outputs.

A test project is a throw-away folder with the workflow (Snakefile, workflow/, config/,
profiles/), the calib package and a copy of the fixture campaign. :func:`finished_fixture`
is one such project run to the end, made once per pytest session; a test that changes
anything works on a :func:`clone` of it (files with their modification times, snakemake's
records included), so only the first pays for a full run.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from calib.campaign import read_campaign
from calib.identify import identify
from tests.support.paths import FIXTURE, ROOT
from tests.support.shared import folder_once

PROJECT_FILES = ("Snakefile", "workflow", "config", "calib", "profiles")
CAMPAIGN = Path("raw") / "fixture"  # inside each test project
NAME = "fixture"
#: seconds a snakemake run of a test may take before it counts as stuck
TIMEOUT = 900


def make_project(dest: Path, *, with_calibrated: bool = False, campaign: bool = True) -> Path:
    """A fresh project: the workflow, config and calib package, and (``campaign``) a copy of
    the fixture, without ``iso/calibrated`` unless ``with_calibrated``. ``dest`` may exist, empty."""
    dest.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in PROJECT_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        else:
            shutil.copy2(src, dest / name)
    if campaign:
        skip = shutil.ignore_patterns("__pycache__") if with_calibrated else shutil.ignore_patterns("calibrated")
        shutil.copytree(FIXTURE, dest / CAMPAIGN, ignore=skip)
    return dest


def clone(project: Path, dest: Path) -> Path:
    """A copy of a finished project, modification times and snakemake's records included."""
    shutil.copytree(project, dest, symlinks=True)
    return dest


def environment(**extra: str) -> dict[str, str]:
    """The environment of a snakemake run: this one without PYTHONPATH (the workflow finds its
    calib package itself, as a user's run does), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(extra)
    return env


def snakemake_command(project: Path, *args: str, campaign: bool | Path = True, cores: int = 2) -> list[str]:
    """``python -m snakemake --cores N ARGS [--config campaign=FOLDER]``.

    ``campaign`` True: the project's copy of the fixture, as an absolute path (the one-folder
    form, as a user outside the project would type it); a path: that folder; False: none
    (every campaign under ``raw/``).
    """
    cmd = [sys.executable, "-m", "snakemake", "--cores", str(cores), *args]
    if campaign is True:
        cmd += ["--config", f"campaign={(project / CAMPAIGN).resolve()}"]
    elif campaign:
        cmd += ["--config", f"campaign={campaign}"]
    return cmd


def snakemake(
    project: Path,
    *args: str,
    campaign: bool | Path = True,
    cores: int = 2,
    timeout: float = TIMEOUT,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess:
    """Run snakemake in ``project`` (:func:`snakemake_command`) to its end; output captured as text."""
    return subprocess.run(
        snakemake_command(project, *args, campaign=campaign, cores=cores),
        cwd=project,
        capture_output=True,
        text=True,
        errors="backslashreplace",
        timeout=timeout,
        env=environment() if env is None else env,
    )


def start_snakemake(project: Path, *args: str, campaign: bool | Path = True, cores: int = 2) -> subprocess.Popen:
    """:func:`snakemake` started in a session of its own and not waited for (to be killed)."""
    return subprocess.Popen(
        snakemake_command(project, *args, campaign=campaign, cores=cores),
        cwd=project,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=environment(),
        start_new_session=True,
    )


def output_of(done: subprocess.CompletedProcess) -> str:
    return done.stdout + done.stderr


def ok(done: subprocess.CompletedProcess) -> str:
    """The output of a run that must have succeeded."""
    text = output_of(done)
    assert done.returncode == 0, f"snakemake failed ({done.returncode}):\n{text[-6000:]}"
    return text


_JOB = re.compile(r"^(?:local)?rule (\w+):$")
_STATS = re.compile(r"^Job stats:\njob +count\n[- ]+\n((?:\S+ +\d+\n)+)total +(\d+)", re.M)


def planned(done: subprocess.CompletedProcess) -> Counter:
    """The jobs of a dry run as a Counter of (rule, ((wildcard, value), …)).

    Parsed from the per-job blocks and cross-checked against the "Job stats" table.
    """
    text = ok(done)
    jobs: list[tuple[str, dict[str, str]]] = []
    for line in text.splitlines():
        m = _JOB.match(line.strip())
        if m:
            jobs.append((m.group(1), {}))
        elif jobs and line.strip().startswith("wildcards:"):
            for item in line.split(":", 1)[1].split(","):
                name, _, value = item.strip().partition("=")
                jobs[-1][1][name] = value
    counted = Counter((rule, tuple(sorted(wc.items()))) for rule, wc in jobs)
    stats = _STATS.search(text.replace("\r", ""))
    if not jobs:
        assert stats is None and "Nothing to be done" in text, text[-3000:]
        return counted
    assert stats, f"no job stats table in:\n{text[-3000:]}"
    table = {row.split()[0]: int(row.split()[1]) for row in stats.group(1).splitlines()}
    assert table == dict(Counter(rule for rule, _ in jobs)), (table, jobs)
    assert int(stats.group(2)) == len(jobs)
    return counted


def job(rule: str, **wildcards: str) -> tuple[str, tuple[tuple[str, str], ...]]:
    return rule, tuple(sorted(wildcards.items()))


def results(project: Path) -> Path:
    return project / "results" / NAME


def identify_copy(project: Path):
    """The project's copy of the fixture, read and identified in memory."""
    campaign = read_campaign(project / CAMPAIGN)
    return campaign, identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)


def renoised_copy(tracker: Path, dest: Path, seed: int = 7, sigma: float = 0.004) -> None:
    """A repeat of a session: the same poses (its log copied), the tracker coordinates re-noised.

    ``tracker`` is ``<stem>.tracker.csv``; ``dest`` the new ``<stem>.tracker.csv``.
    """
    rng = np.random.default_rng(seed)
    lines, header = [], None
    for line in tracker.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            lines.append(line)
        elif header is None:
            header = line.split(",")
            lines.append(line)
        else:
            fields = line.split(",")
            for axis in ("x", "y", "z"):
                k = header.index(axis)
                fields[k] = f"{float(fields[k]) + rng.normal(0.0, sigma):.4f}"
            lines.append(",".join(fields))
    dest.write_text("\n".join(lines) + "\n")
    robot = ".robot.csv"
    shutil.copy(str(tracker).replace(".tracker.csv", robot), str(dest).replace(".tracker.csv", robot))


def perturbed_sweep(src: Path, dest: Path, seed: int = 7, sigma: float = 0.004) -> None:
    """A second sweep of q4 (``joints/m2_q4_b``)."""
    renoised_copy(src.with_suffix("").with_suffix(".tracker.csv"), dest / "m2_q4_b.tracker.csv", seed, sigma)


def _run_fixture(dest: Path) -> None:
    project = make_project(dest)
    (project / "run.log").write_text(ok(snakemake(project)))


def finished_fixture(shared: Path) -> Path:
    """The fixture without ``iso/calibrated``, run to the end (report and recording included),
    once per session (``shared``: :func:`tests.support.shared.shared_root`). Read it, or
    :func:`clone` it to change anything; its run's output is in ``run.log``."""
    return folder_once(shared, "fixture-project", _run_fixture)
