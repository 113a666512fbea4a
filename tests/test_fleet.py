"""Fleet runs: many campaigns in one run, a broken one not stopping the others, the summary.

The summary's wording is checked on hand-made folders (calib.runtime.summary), then the workflow runs
a fleet of three simulated robots, one with a non-number in a tracker file, with --keep-going.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib import artifact, schemas
from calib.model import load_model
from calib.runtime.summary import Failure, failures, fleet_summary
from calib.simulate.history import write_history
from calib.simulate.scenario import random_truth
from tests.support.paths import NOMINAL_PATH
from tests.support.workflow import clone, make_project, snakemake

NOMINAL = NOMINAL_PATH
TIMEOUT = 1500


# --------------------------------------------------------------------------------------
# calib.runtime.summary on hand-made folders
# --------------------------------------------------------------------------------------


def _iso(path: Path, apa: float) -> None:
    """An ISO table of two points: APA ``apa`` then ``apa/2``, RPA ``apa`` at P2, RP 0.01, 0.02."""
    columns = schemas.kind("iso").columns
    table = pd.DataFrame({c: [0.0, 0.0] for c in columns})
    table["model"], table["point"], table["n"] = path.stem, ["P1", "P2"], [10, 10]
    table["APA"], table["RPA"], table["RP"] = [apa, apa / 2], [float("nan"), apa], [0.01, 0.02]
    artifact.write_table(table, path, kind="iso", stage="test", inputs=[], params={})


def test_failures_from_jobs() -> None:
    jobs = [
        ("model", {"c": "b"}, ["logs/b/model.log"]),
        ("ingest", {"c": "b", "key": "joints/m1_q2"}, ["logs/b/ingest/joints/m1_q2.log"]),
        ("history", {"serial": "MR-1"}, ["logs/robots/MR-1.log"]),  # of no campaign
        ("all", {}, []),  # the default target: never the one to look at
    ]
    assert failures(jobs) == [
        Failure("", "history", "MR-1", "logs/robots/MR-1.log"),
        Failure("b", "ingest", "joints/m1_q2", "logs/b/ingest/joints/m1_q2.log"),
        Failure("b", "model", "", "logs/b/model.log"),
    ]


def test_fleet_summary_names_each_outcome(tmp_path: Path) -> None:
    results, reports = tmp_path / "results", tmp_path / "reports"
    _iso(results / "good" / "iso" / "nominal.parquet", 30.0)
    _iso(results / "good" / "iso" / "calibrated.parquet", 0.02)
    (reports / "good").mkdir(parents=True)
    (reports / "good" / "report.html").write_text("<html></html>")
    failed = [
        Failure("bad", "ingest", "joints/m1_q2", "logs/bad/ingest/joints/m1_q2.log"),
        Failure("", "history", "MR-1", "logs/robots/MR-1.log"),
    ]
    lines = fleet_summary({"good": None, "bad": None, "later": None}, results, reports, failed)
    assert lines == [
        "3 campaigns: 1 done, 1 failed, 1 not run",
        "bad: FAILED at ingest (joints/m1_q2)",
        "  log        logs/bad/ingest/joints/m1_q2.log",
        "good: PASS  max APA 30.000 → 0.020 mm, RPA 30.000 → 0.020 mm, RP 0.020 → 0.020 mm",
        f"  report     {(reports / 'good' / 'report.html').as_posix()}",
        "later: not run (stopped before its report; run again to finish it)",
        "history (MR-1): FAILED",
        "  log        logs/robots/MR-1.log",
    ]


def test_one_done_campaign_has_no_count_line(tmp_path: Path) -> None:
    (tmp_path / "reports" / "c").mkdir(parents=True)
    (tmp_path / "reports" / "c" / "report.html").write_text("")
    lines = fleet_summary({"c": None}, tmp_path / "results", tmp_path / "reports")
    assert lines[0].startswith("c: PENDING  max APA — → — mm")


# --------------------------------------------------------------------------------------
# The workflow on a fleet of three robots, one campaign broken
# --------------------------------------------------------------------------------------

SERIALS = ("FL-A", "FL-B", "FL-C")
BROKEN = "FL-B-c01"
BROKEN_FILE = Path("joints") / "m1_q2.tracker.csv"


def _break(path: Path) -> int:
    """Put a non-number in the x of the first shot after the header; its line number (1-based)."""
    lines = path.read_text().splitlines(keepends=True)
    header = next(k for k, line in enumerate(lines) if line.startswith("pose,"))
    cells = lines[header + 1].split(",")
    cells[2] = "abc"
    lines[header + 1] = ",".join(cells)
    path.write_text("".join(lines))
    return header + 2


def _snakemake(project: Path, *args: str) -> subprocess.CompletedProcess:
    """A run of every campaign under the project's raw/."""
    return snakemake(project, *args, campaign=False, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess, int]:
    """Three robots of one campaign each (ISO runs of 2 cycles, no calibrated run), one with
    a broken tracker file, run with --keep-going. (The tests below change the project; a copy
    as the run left it is kept in ``<project>-as-run`` for the campaign-jobs tests.)"""
    project, line = _broken_fleet(tmp_path_factory.mktemp("fleet"))
    run = _snakemake(project, "--keep-going")
    clone(project, project.with_name(project.name + "-as-run"))
    return project, run, line


def _broken_fleet(project: Path) -> tuple[Path, int]:
    """The workflow and the three robots' campaigns in ``project``, BROKEN broken: the line."""
    make_project(project, campaign=False)
    nominal = load_model(NOMINAL)
    for seed, serial in enumerate(SERIALS, start=21):
        truth = random_truth(nominal, np.random.default_rng(seed))
        write_history(project / "raw", serial, truth, nominal, NOMINAL, seed, 1, iso_cycles=2, calibrated=False)
    return project, _break(project / "raw" / BROKEN / BROKEN_FILE)


@pytest.mark.slow
def test_a_broken_campaign_does_not_stop_the_others(fleet: tuple[Path, subprocess.CompletedProcess, int]) -> None:
    project, run, _ = fleet
    assert run.returncode != 0
    for name in ("FL-A-c01", "FL-C-c01"):
        assert (project / "reports" / name / "report.html").is_file(), name
        assert (project / "reports" / "robots" / f"{name[:4]}.html").is_file(), name
    assert not (project / "reports" / BROKEN / "report.html").exists()
    assert not (project / "reports" / "robots" / "FL-B.html").exists()
    assert not (project / "reports" / "index.html").exists()  # it lists every campaign


@pytest.mark.slow
def test_the_summary_names_the_broken_campaign_its_stage_and_log(
    fleet: tuple[Path, subprocess.CompletedProcess, int],
) -> None:
    project, run, line = fleet
    text = run.stdout + run.stderr
    log = f"logs/{BROKEN}/ingest/joints/m1_q2.log"
    assert "3 campaigns: 2 done, 1 failed" in text
    assert f"{BROKEN}: FAILED at ingest (joints/m1_q2)\n  log        {log}\n" in text
    for name in ("FL-A-c01", "FL-C-c01"):
        assert re.search(rf"^{name}: PENDING  max APA \d+\.\d{{3}} → — mm", text, re.M), name
        assert f"  report     reports/{name}/report.html" in text
    logged = (project / log).read_text()
    assert f"{BROKEN_FILE.as_posix()}" in logged and "line" in logged and "abc" in logged, logged
    del line


@pytest.mark.slow
def test_the_fixed_campaign_completes_the_fleet(fleet: tuple[Path, subprocess.CompletedProcess, int]) -> None:
    project, _, _ = fleet
    nominal = load_model(NOMINAL)
    truth = random_truth(nominal, np.random.default_rng(22))
    shutil.rmtree(project / "raw" / BROKEN)
    write_history(project / "raw", "FL-B", truth, nominal, NOMINAL, 22, 1, iso_cycles=2, calibrated=False)
    run = _snakemake(project)
    text = run.stdout + run.stderr
    assert run.returncode == 0, text[-4000:]
    assert "3 campaigns: 3 done" in text and "index       reports/index.html" in text
    index = (project / "reports" / "index.html").read_text()
    for serial in SERIALS:
        assert f'<a href="{serial}-c01/report.html">{serial}-c01</a>' in index
        assert f'<a href="robots/{serial}.html" class="ok">stable</a>' in index


@pytest.mark.slow
def test_the_parse_cache_sees_every_change(fleet: tuple[Path, subprocess.CompletedProcess, int]) -> None:
    """Each campaign's discovery is kept in .snakemake/medrue/campaigns; a new session file or
    an edited campaign.yaml is seen at the next parse, dry runs included."""
    project, _, _ = fleet
    assert len(list((project / ".snakemake" / "medrue" / "campaigns").glob("*.json"))) == 3
    assert "Nothing to be done" in (_snakemake(project, "-n").stdout + _snakemake(project, "-n").stderr)
    tool = project / "raw" / "FL-A-c01" / "tool"
    for suffix in (".tracker.csv", ".robot.csv"):
        shutil.copy2(tool / f"ee1{suffix}", tool / f"ee2{suffix}")
    plan = _snakemake(project, "-n")
    assert plan.returncode == 0 and "wildcards: c=FL-A-c01, key=tool/ee2" in plan.stdout + plan.stderr
    config = project / "raw" / "FL-C-c01" / "campaign.yaml"
    config.write_text(config.read_text() + "colour: blue\n")
    plan = _snakemake(project, "-n")
    assert plan.returncode != 0
    assert "raw/FL-C-c01/campaign.yaml: unknown key 'colour' at top level" in plan.stdout + plan.stderr


# --------------------------------------------------------------------------------------
# The same fleet with one job per campaign (campaign_jobs: campaigns, calib.runtime.campaign_jobs)
# --------------------------------------------------------------------------------------


def _planned(run: subprocess.CompletedProcess) -> dict[str, set[str]]:
    """rule -> the wildcards of each job a dry run plans (its "wildcards:" lines, "" for none)."""
    text = run.stdout + run.stderr
    assert run.returncode == 0, text[-4000:]
    planned: dict[str, set[str]] = {}
    for block in re.split(r"\n(?=rule \w+:)", text):
        m = re.match(r"rule (\w+):", block)
        if m:
            w = re.search(r"^\s+wildcards: (.+)$", block, re.M)
            planned.setdefault(m[1], set()).add(w[1] if w else "")
    return planned


@pytest.fixture(scope="module")
def campaign_jobs(
    fleet: tuple[Path, subprocess.CompletedProcess, int], tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, subprocess.CompletedProcess]:
    """The stage-mode fleet as its run left it (FL-B broken), FL-C's results, report and logs
    removed, run again with one job per campaign: FL-A's job finds its stages made, FL-C's
    makes them afresh (to compare with the stage jobs'), FL-B's fails at its ingest."""
    stages, _, _ = fleet
    project = clone(stages.with_name(stages.name + "-as-run"), tmp_path_factory.mktemp("campaign_jobs") / "project")
    for top in ("results", "reports", "logs"):
        shutil.rmtree(project / top / "FL-C-c01")
    plan = _snakemake(project, "-n", "--config", "campaign_jobs=campaigns")
    assert _planned(plan) == {
        "campaign_run": {f"c={s}-c01" for s in SERIALS},
        "history": {f"serial={s}" for s in SERIALS},
        "index": {""},
        "all": {""},
    }
    return project, _snakemake(project, "--keep-going", "--config", "campaign_jobs=campaigns")


@pytest.mark.slow
def test_campaign_jobs_name_the_failed_stage_of_the_broken_campaign(
    campaign_jobs: tuple[Path, subprocess.CompletedProcess],
) -> None:
    project, run = campaign_jobs
    text = run.stdout + run.stderr
    assert run.returncode != 0
    assert "3 campaigns: 2 done, 1 failed" in text
    log = f"logs/{BROKEN}/ingest/joints/m1_q2.log"
    assert f"{BROKEN}: FAILED at ingest (joints/m1_q2)\n  log        {log}\n" in text
    assert "abc" in (project / log).read_text()
    assert not (project / "results" / BROKEN / "campaign_run.json").exists()


@pytest.mark.slow
def test_campaign_jobs_make_what_the_stage_jobs_make(
    fleet: tuple[Path, subprocess.CompletedProcess, int], campaign_jobs: tuple[Path, subprocess.CompletedProcess]
) -> None:
    stages, _, _ = fleet
    project, _ = campaign_jobs
    inner = (project / "logs" / "FL-C-c01" / "campaign.log").read_text()
    assert "wildcards: c=FL-C-c01, key=tool/ee1" in inner  # FL-C made afresh in its campaign job
    for rel in ("model/parameters.parquet", "iso/nominal.parquet", "world.parquet", "joints/m1.parquet"):
        a, b = (artifact.read_table(p / "results" / "FL-C-c01" / rel) for p in (stages, project))
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=f"FL-C-c01/{rel}")
    for name in ("FL-A-c01", "FL-C-c01"):
        record = json.loads((project / "results" / name / "campaign_run.json").read_text())
        assert record["campaign"] == name and record["folder"] == f"raw/{name}"
        report = project / "reports" / name / "report.html"
        assert record["outputs_sha256"][f"reports/{name}/report.html"] == artifact.file_sha256(report)


@pytest.mark.slow
def test_campaign_jobs_rerun_only_the_campaign_that_changed(
    campaign_jobs: tuple[Path, subprocess.CompletedProcess],
) -> None:
    project, _ = campaign_jobs
    nominal = load_model(NOMINAL)
    shutil.rmtree(project / "raw" / BROKEN)
    write_history(
        project / "raw", "FL-B", random_truth(nominal, np.random.default_rng(22)), nominal, NOMINAL, 22, 1,
        iso_cycles=2, calibrated=False,
    )  # fmt: skip
    config = ("--config", "campaign_jobs=campaigns")
    run = _snakemake(project, *config)
    assert run.returncode == 0 and "3 campaigns: 3 done" in run.stdout + run.stderr, (run.stdout + run.stderr)[-4000:]
    assert "Nothing to be done" in (lambda r: r.stdout + r.stderr)(_snakemake(project, *config))
    tool = project / "raw" / "FL-A-c01" / "tool"
    for suffix in (".tracker.csv", ".robot.csv"):
        shutil.copy2(tool / f"ee1{suffix}", tool / f"ee2{suffix}")
    (project / "reports" / "FL-C-c01" / "report.html").unlink()  # its record is then forgotten
    assert _planned(_snakemake(project, "-n", *config)) == {
        "campaign_run": {"c=FL-A-c01", "c=FL-C-c01"},
        "history": {"serial=FL-A", "serial=FL-C"},
        "index": {""},
        "all": {""},
    }
    run = _snakemake(project, *config)
    assert run.returncode == 0, (run.stdout + run.stderr)[-4000:]
    inner = (project / "logs" / "FL-A-c01" / "campaign.log").read_text()
    assert "wildcards: c=FL-A-c01, key=tool/ee2" in inner  # the new session's ingest ran
    assert "key=joints/m1_q2" not in inner  # and not the others'
    assert (project / "reports" / "FL-C-c01" / "report.html").is_file()
