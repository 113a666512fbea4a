"""The workflow through SLURM: a real single-node cluster (scripts/slurm_cluster.sh) runs the
fixture with profiles/slurm, and every result equals that of a local run of the same project.

Needs root (to install slurm-wlm and munge, and for slurmd) or SLURM installed; skipped only
on a machine that has neither. A cluster already started by the script is used and left
running; one this module starts is stopped at the end.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.test_workflow import make_project, ok, results, snakemake

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "slurm_cluster.sh"
SBIN = os.pathsep.join((os.environ.get("PATH", ""), "/usr/sbin", "/sbin"))
CAN_RUN = os.geteuid() == 0 or shutil.which("slurmctld", path=SBIN) is not None
SLURM_ARGS = ("--workflow-profile", "profiles/slurm", "--slurm-keep-successful-logs")
#: byte for byte (the Parquet artifacts carry their creation time: compared as tables), the
#: model after its provenance header (creation time, inputs' checksums)
TEXT_ARTIFACTS = ("model/calibrated.yaml", "model/iso_program_calibrated.csv")

pytestmark = pytest.mark.skipif(
    not CAN_RUN, reason="cannot run SLURM here: not root (to install slurm-wlm) and SLURM is not installed"
)

_SUBMITTED = re.compile(r"has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.")
_JOB = re.compile(r"^(local)?rule (\w+):\n((?:    .*\n?)*)", re.M)
_WILDCARDS = re.compile(r"^    wildcards: (.*)$", re.M)


def cluster(command: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), command], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="session")
def slurm_conf():
    """The cluster's slurm.conf, with SLURM_CONF set to it for the runs."""
    started = cluster("status").returncode != 0
    done = cluster("start")
    assert done.returncode == 0, f"scripts/slurm_cluster.sh start failed:\n{done.stdout}{done.stderr}"
    conf = re.search(r"export SLURM_CONF=(\S+)", done.stdout)
    assert conf, done.stdout
    with pytest.MonkeyPatch.context() as env:
        env.setenv("SLURM_CONF", conf.group(1))
        yield Path(conf.group(1))
    if started:
        stopped = cluster("stop")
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
def runs(slurm_conf, tmp_path_factory):
    """One project copied twice and run to the end: locally, and through SLURM."""
    top = tmp_path_factory.mktemp("slurm")
    local = make_project(top / "local")
    cluster_copy = top / "cluster"
    shutil.copytree(local, cluster_copy, symlinks=True)
    timings = {}
    start = time.perf_counter()
    local_text = ok(snakemake(local))
    timings["local"] = time.perf_counter() - start
    start = time.perf_counter()
    slurm_text = ok(snakemake(cluster_copy, *SLURM_ARGS))
    timings["slurm"] = time.perf_counter() - start
    print(f"\nfixture: local run {timings['local']:.0f} s, SLURM run {timings['slurm']:.0f} s")
    return local, local_text, cluster_copy, slurm_text


def test_every_parquet_artifact_has_the_local_runs_data(runs):
    local, _, cluster_copy, _ = runs
    names = sorted(p.relative_to(results(local)) for p in results(local).rglob("*.parquet"))
    assert len(names) > 50  # the fixture has 80 or so: a run that made few would pass below
    assert sorted(p.relative_to(results(cluster_copy)) for p in results(cluster_copy).rglob("*.parquet")) == names
    for name in names:
        here, there = table_bytes(results(local) / name), table_bytes(results(cluster_copy) / name)
        assert there == here, f"{name}: the SLURM run's table differs from the local run's"


@pytest.mark.parametrize("name", TEXT_ARTIFACTS)
def test_model_and_iso_program_are_byte_identical(runs, name):
    local, _, cluster_copy, _ = runs
    expected = without_comment_header((results(local) / name).read_bytes())
    assert expected
    assert without_comment_header((results(cluster_copy) / name).read_bytes()) == expected


def test_reports_are_made(runs):
    _, _, cluster_copy, _ = runs
    for name in ("report.html", "campaign.rrd"):
        assert (cluster_copy / "reports" / "fixture" / name).stat().st_size > 0


def test_every_rule_job_ran_in_a_slurm_job(runs, slurm_conf):
    _, local_text, cluster_copy, slurm_text = runs
    submitted = {int(jobid): Path(log) for jobid, log in _SUBMITTED.findall(slurm_text)}
    assert submitted, slurm_text[-3000:]
    # the SLURM jobs' own logs (kept with --slurm-keep-successful-logs), named by their job id
    logs = sorted((cluster_copy / ".snakemake" / "slurm_logs").rglob("*.log"))
    assert {int(log.stem) for log in logs} == set(submitted)
    assert all(log.is_relative_to(cluster_copy / ".snakemake" / "slurm_logs") for log in submitted.values())
    # inside them, every job of the local run (where all are local) but the local rule's
    # (all: only targets), and no other
    kept_local = announced(slurm_text, local=True)
    assert {rule for rule, _ in kept_local} == {"all"}
    expected = announced(local_text) - kept_local
    assert len(expected) > 30 and ("report", "c=fixture") in expected
    assert announced(slurm_text, local=False) == expected
    assert set().union(*(announced(log.read_text()) for log in logs)) == expected
    # and slurmctld recorded exactly these jobs as completed in that project (no sacct without
    # accounting: the cluster's job completion log; job ids start again at each cluster start)
    config = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True, check=True).stdout
    jobcomp = Path(re.search(r"^JobCompLoc\s*=\s*(\S+)", config, re.M).group(1)).read_text()
    here = [line for line in jobcomp.splitlines() if f" WorkDir={cluster_copy} " in line]
    states = {
        int(re.search(r"^JobId=(\d+) ", line).group(1)): re.search(r" JobState=(\w+) ", line).group(1) for line in here
    }
    assert len(here) == len(states) == len(submitted)
    assert states == dict.fromkeys(submitted, "COMPLETED")
