"""No stale mixtures: a failed re-run leaves nothing that looks current but is not; a kill -9
is recovered by one documented command with the results of an uninterrupted run."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from calib import artifact
from calib.runtime.stale import stale_outputs
from tests.support.paths import ROOT
from tests.support.workflow import (
    CAMPAIGN,
    NAME,
    TIMEOUT,
    clone,
    environment,
    finished_fixture,
    make_project,
    output_of,
    results,
    snakemake,
    start_snakemake,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def finished(shared_dir: Path) -> Path:
    """The fixture without iso/calibrated, run to the end (only read here; cloned to change)."""
    return finished_fixture(shared_dir)


def _outputs(project: Path) -> set[str]:
    return {
        p.relative_to(project).as_posix()
        for d in ("results", "reports")
        for p in (project / d).rglob("*")
        if p.is_file()
    }


def test_a_finished_run_has_nothing_stale(finished: Path) -> None:
    assert stale_outputs(finished) == []


def test_failed_rerun_removes_what_the_change_made_stale(finished: Path, tmp_path: Path) -> None:
    work = clone(finished, tmp_path / "project")
    before = _outputs(work)
    path = work / CAMPAIGN / "joints" / "m2_q4.tracker.csv"
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("7,N2,"))
    fields = lines[k].split(",")
    fields[2] = "12.5O"  # a letter O typed for a zero
    lines[k] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")

    done = snakemake(work)
    assert done.returncode != 0
    text = output_of(done)
    assert f"{CAMPAIGN.as_posix()}/joints/m2_q4.tracker.csv line {k + 1}: column 'x': not a number: '12.5O'" in text
    assert "removed " in text and "made from data that has changed since" in text
    after = _outputs(work)
    gone = before - after
    # everything downstream of the sweep of q4: its axes, m2's points and groups, the model, the report
    for name in (
        f"results/{NAME}/axes/joints/m2_q4.parquet",
        f"results/{NAME}/joints/m2.parquet",
        f"results/{NAME}/lengths/m2.parquet",
        f"results/{NAME}/model/calibrated.yaml",
        f"results/{NAME}/model/calibrated_37.yaml",
        f"results/{NAME}/model/parameters.parquet",
        f"results/{NAME}/model/iso_program_calibrated.csv",
        f"results/{NAME}/endeffector/parameters.parquet",
        f"reports/{NAME}/report.html",
        f"reports/{NAME}/campaign.rrd",
    ):
        assert name in gone, name
    # and nothing that does not depend on it
    for name in (
        f"results/{NAME}/world.parquet",
        f"results/{NAME}/joints/m1.parquet",
        f"results/{NAME}/iso/nominal.parquet",
        f"results/{NAME}/ingest/links/m2.parquet",
    ):
        assert name in after, name
    assert stale_outputs(work) == []


def test_a_broken_campaign_yaml_removes_its_outputs_but_a_dry_run_does_not(finished: Path, tmp_path: Path) -> None:
    work = clone(finished, tmp_path / "project")
    yaml = work / CAMPAIGN / "campaign.yaml"
    yaml.write_text(yaml.read_text().replace("smr_diameter:", "smr_diametre:"))
    dry = snakemake(work, "-n")
    assert dry.returncode != 0 and (work / "reports" / NAME / "report.html").exists()
    done = snakemake(work)
    assert done.returncode != 0
    assert "unknown key 'smr_diametre' at top level" in output_of(done)
    assert not (work / "reports" / NAME / "report.html").exists()
    assert not (results(work) / "model" / "calibrated.yaml").exists()


def test_kill_9_is_recovered_by_the_recover_script(finished: Path, tmp_path: Path) -> None:
    project = make_project(tmp_path / "killed")
    for name in ("scripts", "requirements.txt", "requirements.lock"):
        src = ROOT / name
        shutil.copytree(src, project / name) if src.is_dir() else shutil.copy2(src, project / name)
    (project / ".venv").symlink_to(Path(sys.prefix))  # the environment the tests run in
    if not (project / ".venv" / ".requirements.sha256").exists():
        pytest.skip("tests not running in the project's .venv")
    proc = start_snakemake(project)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((project / "results").rglob("axes/joints/*.parquet")):
        time.sleep(0.2)
    time.sleep(1.0)  # some jobs running now
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (project / ".snakemake" / "locks").exists() and any((project / ".snakemake" / "locks").iterdir())
    plain = snakemake(project)
    assert plain.returncode != 0 and "--unlock" in output_of(plain)  # what a user meets, and what it says

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(
        ["bash", "scripts/recover.sh", "--config", f"campaign={(project / CAMPAIGN).resolve()}"],
        cwd=project,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env=env,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    # identical results to the uninterrupted run
    for name in ("model/parameters.parquet", "endeffector/parameters.parquet", "iso/nominal.parquet", "world.parquet"):
        pd.testing.assert_frame_equal(
            artifact.read_table(results(project) / name),
            artifact.read_table(results(finished) / name),
            check_exact=True,
        )
    assert (results(project) / "model" / "iso_program_calibrated.csv").read_text() == (
        results(finished) / "model" / "iso_program_calibrated.csv"
    ).read_text()
    assert (project / "reports" / NAME / "report.html").exists()
    assert stale_outputs(project) == []


def test_a_write_cut_short_leaves_nothing_that_looks_current(finished: Path, tmp_path: Path) -> None:
    """A kill -9 during an atomic write leaves its hidden temporary file: stale, whatever its
    kind, and it does not make the current report stale; a live writer's is left alone."""
    project = clone(finished, tmp_path / "cut")
    dead = 999_999_999  # no such process
    planted = [
        results(project) / f".world.tmp{dead}-0a1b2c3d.parquet",
        results(project) / "model" / f".calibrated.tmp{dead}-0a1b2c3d.yaml",
        project / "reports" / NAME / f".report.tmp{dead}-0a1b2c3d.html",
    ]
    live = results(project) / f".verdict.tmp{os.getpid()}-0a1b2c3d.parquet"
    for p in [*planted, live]:
        p.write_bytes(b"half written")
    assert sorted(stale_outputs(project)) == sorted(planted)
    done = subprocess.run(
        [sys.executable, "-m", "calib.runtime.stale"], cwd=project, capture_output=True, text=True, env=environment()
    )
    assert done.returncode == 0 and "removed 3 output(s)" in done.stdout
    assert not any(p.exists() for p in planted) and live.exists()
    assert (project / "reports" / NAME / "report.html").exists()
