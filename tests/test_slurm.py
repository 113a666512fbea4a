"""The workflow through SLURM: a real single-node cluster (scripts/slurm_cluster.sh) re-makes one
job of every rule of the finished fixture with profiles/slurm, each job a SLURM job of its own,
and every result equals that of the local run.

The cluster lives in a private folder (SLURM_CLUSTER_DIR, the test's temporary folder) and is
stopped whatever ends the test: the fixture's finalizer, and the script's watchdog on this
process (a test run killed with SIGKILL included). The SLURM executor plugin is installed into
an environment of its own on top of the tests' (requirements-cluster.lock), so that the local
runs of the other tests never load it.

Needs root (to install slurm-wlm and munge, and for slurmd) or SLURM installed; skipped only
on a machine that has neither.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.support.paths import ROOT
from tests.support.slurm import plugin_environment
from tests.support.workflow import (
    CAMPAIGN,
    clone,
    environment,
    finished_fixture,
    ok,
    planned,
    results,
    snakemake,
)

SCRIPT = ROOT / "scripts" / "slurm_cluster.sh"
SBIN = os.pathsep.join((os.environ.get("PATH", ""), "/usr/sbin", "/sbin"))
CAN_RUN = os.geteuid() == 0 or shutil.which("slurmctld", path=SBIN) is not None
SLURM_ARGS = ("--workflow-profile", "profiles/slurm", "--slurm-keep-successful-logs")
#: byte for byte (the Parquet artifacts carry their creation time: compared as tables), the
#: model after its provenance header (creation time, inputs' checksums)
TEXT_ARTIFACTS = ("model/calibrated.yaml", "model/calibrated_37.yaml", "model/iso_program_calibrated.csv")
#: what the SLURM run re-makes: the world frame (so that everything that depends on it follows:
#: the joints, groups 2–4 of both mechanisms, the end effector, the model, the programs, the
#: ISO assessment, the report, the recording and the index), one sweep's ingest (its circle
#: fits follow) and the verdict (the shared run has no iso/calibrated: it reads only
#: campaign.yaml): one job at least of every rule of the fixture's run, half of its jobs
REMADE = ("world.parquet", "ingest/joints/m2_q5.parquet", "ingest/joints/m2_q5.station.parquet", "verdict.parquet")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not CAN_RUN, reason="cannot run SLURM here: not root (to install slurm-wlm) and SLURM is not installed"
    ),
]

_SUBMITTED = re.compile(r"has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.")
_JOB = re.compile(r"^(local)?rule (\w+):\n((?:    .*\n?)*)", re.M)
_WILDCARDS = re.compile(r"^    wildcards: (.*)$", re.M)
_EXPORT = re.compile(r"export SLURM_CONF=(\S+) PATH=(\S+):\$PATH")
#: a process that ends when its parent does
OWNER = "import os, time\nparent = os.getppid()\nwhile os.getppid() == parent:\n    time.sleep(0.2)\n"


def _cluster(command: str, env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), command, *args], capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory):
    """A private cluster: (its folder, the environment of runs on it, the python with the plugin)."""
    state = tmp_path_factory.mktemp("slurm")
    env = environment(SLURM_CLUSTER_DIR=str(state))
    # the cluster's owner: a process that ends with this one (however this one ends), or when
    # the last test ends it
    owner = subprocess.Popen([sys.executable, "-c", OWNER])
    started = _cluster("start", env, "--owner", str(owner.pid))
    try:
        assert started.returncode == 0, f"scripts/slurm_cluster.sh start failed:\n{started.stdout}{started.stderr}"
        exports = _EXPORT.search(started.stdout)
        assert exports, started.stdout
        env = environment(SLURM_CONF=exports.group(1), PATH=f"{exports.group(2)}:{os.environ['PATH']}")
        python = plugin_environment(state / "venv")
        yield state, env, python, owner
    finally:
        owner.kill()
        stopped = _cluster("stop", environment(SLURM_CLUSTER_DIR=str(state)))
        assert stopped.returncode == 0, stopped.stdout + stopped.stderr


def table_bytes(path: Path) -> bytes:
    """A Parquet artifact's schema and data as Arrow IPC, without the schema's metadata (the
    provenance, with its creation time). Bytes, not Table.equals: that never finds a NaN
    inside a list equal to itself."""
    table = pq.read_table(path)
    table = table.replace_schema_metadata(None).combine_chunks()
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue().to_pybytes()


def announced(text: str, *, local: bool | None = None) -> set[tuple[str, str]]:
    """(rule, its wildcards as snakemake prints them) of every job a snakemake output
    announces; with ``local``, only those it runs itself (True) or submits (False)."""
    jobs = set()
    for prefix, rule, body in _JOB.findall(text):
        if local is None or local == bool(prefix):
            wildcards = _WILDCARDS.search(body)
            jobs.add((rule, wildcards.group(1) if wildcards else ""))
    return jobs


def without_comment_header(text: bytes) -> bytes:
    lines = text.splitlines(keepends=True)
    while lines and lines[0].startswith(b"#"):
        lines.pop(0)
    return b"".join(lines)


@pytest.fixture(scope="module")
def runs(cluster, shared_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """The finished local run, and a copy of it whose :data:`REMADE` outputs SLURM makes again:
    (local project, the copy, the jobs a dry run planned for the copy, the SLURM run's output)."""
    _, env, python, _ = cluster
    local = finished_fixture(shared_dir)
    work = clone(local, tmp_path_factory.mktemp("slurm-run") / "project")
    for name in REMADE:
        (results(work) / name).unlink()
    plan = planned(snakemake(work, "-n"))
    start = time.perf_counter()
    done = subprocess.run(
        [str(python), "-m", "snakemake", "--cores", "2", *SLURM_ARGS, "--config", f"campaign={work / CAMPAIGN}"],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
    )
    print(f"\nSLURM run of {sum(plan.values())} jobs: {time.perf_counter() - start:.0f} s")
    return local, work, plan, ok(done)


def test_every_rule_of_the_fixture_is_remade(runs, shared_dir):
    local, _, plan, _ = runs
    rules_of_a_full_run = {rule for rule, _ in announced((local / "run.log").read_text())}
    assert {rule for rule, _ in plan} == rules_of_a_full_run  # one job of each at least
    assert sum(plan.values()) >= 15


def test_every_parquet_artifact_has_the_local_runs_data(runs):
    local, work, _, _ = runs
    names = sorted(p.relative_to(results(local)) for p in results(local).rglob("*.parquet"))
    assert len(names) > 50  # the fixture has 80 or so: a run that made few would pass below
    assert sorted(p.relative_to(results(work)) for p in results(work).rglob("*.parquet")) == names
    for name in names:
        here, there = table_bytes(results(local) / name), table_bytes(results(work) / name)
        assert there == here, f"{name}: the SLURM run's table differs from the local run's"


@pytest.mark.parametrize("name", TEXT_ARTIFACTS)
def test_model_and_iso_program_are_byte_identical(runs, name):
    local, work, _, _ = runs
    expected = without_comment_header((results(local) / name).read_bytes())
    assert expected
    assert without_comment_header((results(work) / name).read_bytes()) == expected


def _as_seen(project: Path) -> str:
    """The project's report without its issue time, and with the SHA-256 of the model file it
    lists (whose headers record when they were written) named instead of given."""
    report = (project / "reports" / "fixture" / "report.html").read_text(encoding="utf-8")
    # the time is written as text, and in the print style sheet with - and : escaped (\2d, \3a)
    dash, colon = r"(?:-|\\2d ?)", r"(?::|\\3a ?)"
    when = rf"\d{{4}}{dash}\d{{2}}{dash}\d{{2}} \d{{2}}{colon}\d{{2}} UTC"
    report = re.sub(when, "<time>", report)
    for name in ("calibrated.yaml", "calibrated_37.yaml"):
        digest = hashlib.sha256((results(project) / "model" / name).read_bytes()).hexdigest()
        assert digest in report  # the "load these files" block names the file the run made
        report = report.replace(digest, f"<sha256 of {name}>")
    return report


def test_the_report_is_the_local_runs_but_for_its_time_and_model_header(runs):
    local, work, _, _ = runs
    here = _as_seen(local)
    assert "<time>" in here
    assert _as_seen(work) == here


def test_every_planned_job_ran_in_a_slurm_job(runs, cluster):
    _, work, plan, slurm_text = runs
    _, env, _, _ = cluster
    submitted = {int(jobid): Path(log) for jobid, log in _SUBMITTED.findall(slurm_text)}
    assert submitted, slurm_text[-3000:]
    # the SLURM jobs' own logs (kept with --slurm-keep-successful-logs), named by their job id
    logs = sorted((work / ".snakemake" / "slurm_logs").rglob("*.log"))
    assert {int(log.stem) for log in logs} == set(submitted)
    assert all(log.is_relative_to(work / ".snakemake" / "slurm_logs") for log in submitted.values())
    # inside them, every planned job but the local rule's (all: only targets), and no other
    kept_local = announced(slurm_text, local=True)
    assert {rule for rule, _ in kept_local} == {"all"}
    expected = announced(slurm_text) - kept_local
    assert {rule for rule, _ in expected} == {rule for rule, _ in plan} - {"all"}
    assert len(expected) == sum(plan.values()) - 1 and ("report", "c=fixture") in expected
    assert announced(slurm_text, local=False) == expected
    assert set().union(*(announced(log.read_text()) for log in logs)) == expected
    # and slurmctld recorded exactly these jobs as completed in that project (no sacct without
    # accounting: the cluster's job completion log; job ids start again at each cluster start)
    config = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True, check=True, env=env).stdout
    jobcomp = Path(re.search(r"^JobCompLoc\s*=\s*(\S+)", config, re.M).group(1)).read_text()
    here = [line for line in jobcomp.splitlines() if f" WorkDir={work} " in line]
    states = {
        int(re.search(r"^JobId=(\d+) ", line).group(1)): re.search(r" JobState=(\w+) ", line).group(1) for line in here
    }
    assert len(here) == len(states) == len(submitted)
    assert states == dict.fromkeys(submitted, "COMPLETED")


def test_the_cluster_writes_nothing_outside_its_folder(cluster):
    state, env, _, _ = cluster
    assert not Path("/etc/slurm/slurm.conf").exists()
    assert Path(env["SLURM_CONF"]).is_relative_to(state)
    srun = state / "bin" / "srun"
    assert f"SLURM_CONF='{state / 'slurm.conf'}'" in srun.read_text()


def _daemons(state: Path) -> list[str]:
    """The command lines of the running processes that belong to the cluster in ``state``."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            line = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if str(state) in line and any(d in line for d in ("munged", "slurmctld", "slurmd")):
            found.append(line)
    return found


def test_the_cluster_stops_when_its_owner_ends(cluster, runs):
    state, env, _, owner = cluster
    assert _daemons(state)
    owner.kill()
    owner.wait()
    deadline = time.monotonic() + 30
    while _daemons(state) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert _daemons(state) == []
    assert _cluster("status", env).returncode == 3
