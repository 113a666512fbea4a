"""Benchmark of the workflow on the fixture campaign (a script, not a test).

    .venv/bin/python bench/bench_workflow.py [--repeats 3] [--cores N]

Each repeat makes a fresh copy of the project (Snakefile, workflow/, config/, calib/) and
of raw/fixture *without* iso/calibrated in a temporary folder, then times three runs of
``snakemake --cores N`` there, wall clock, start-up included:

- cold:    everything from the raw files to the report and the recording;
- no-op:   the same command again (nothing to do: DAG build and up-to-date checks only);
- partial: after copying iso/calibrated/ in (its ingest, its ISO assessment, the report
           and the recording re-run; nothing else).

Prints every sample and the median of each, then the time of each stage in the cold runs,
side by side, as the stages log it ("stage <name> done in <t> s": the work inside the job,
without the interpreter start-up), with the end-effector stage's target of 2 s.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "raw" / "fixture"
PROJECT_FILES = ("Snakefile", "workflow", "config", "calib", "profiles")
#: targets per stage (s, inside the job), where there is one
STAGE_TARGETS = {"endeffector": 2.0}
_DONE = re.compile(r"stage (\w+) done in ([0-9.]+) s")


def stage_times(project: Path) -> dict[str, list[float]]:
    """Per stage, the time of each of its jobs, from the jobs' logs."""
    out: dict[str, list[float]] = collections.defaultdict(list)
    for log in (project / "logs").rglob("*.log"):
        for name, seconds in _DONE.findall(log.read_text(encoding="utf-8", errors="replace")):
            out[name].append(float(seconds))
    return dict(out)


def make_project(dest: Path) -> Path:
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in PROJECT_FILES:
        src = ROOT / name
        (shutil.copytree(src, dest / name, ignore=ignore) if src.is_dir() else shutil.copy2(src, dest / name))
    shutil.copytree(FIXTURE, dest / "raw" / "fixture", ignore=shutil.ignore_patterns("calibrated"))
    return dest


def timed_run(project: Path, cores: str) -> float:
    cmd = [sys.executable, "-m", "snakemake", "--cores", cores, "--quiet", "all"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=project, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"snakemake failed in {project}:\n{(done.stdout + done.stderr)[-4000:]}")
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind (default 3)")
    parser.add_argument("--cores", default=str(os.cpu_count() or 1), help="snakemake --cores (default: all)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary projects")
    args = parser.parse_args(argv)

    samples: dict[str, list[float]] = {"cold": [], "no-op": [], "partial": []}
    stages: dict[str, list[float]] = collections.defaultdict(list)
    tmp = Path(tempfile.mkdtemp(prefix="medrue-bench-"))
    try:
        for i in range(args.repeats):
            project = make_project(tmp / f"run{i}")
            samples["cold"].append(timed_run(project, args.cores))
            for name, values in stage_times(project).items():
                stages[name].extend(values)
            samples["no-op"].append(timed_run(project, args.cores))
            shutil.copytree(FIXTURE / "iso" / "calibrated", project / "raw" / "fixture" / "iso" / "calibrated")
            samples["partial"].append(timed_run(project, args.cores))
            print(
                f"repeat {i + 1}/{args.repeats}: " + ", ".join(f"{k} {v[-1]:.1f} s" for k, v in samples.items()),
                flush=True,
            )
    finally:
        if args.keep:
            print(f"projects kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    print(f"\nfixture workflow, --cores {args.cores}, {args.repeats} repeats (wall clock, s)")
    print(f"{'run':<10}{'median':>9}{'min':>9}{'max':>9}")
    for kind, values in samples.items():
        print(f"{kind:<10}{statistics.median(values):>9.2f}{min(values):>9.2f}{max(values):>9.2f}")

    print(f"\nstages of the cold runs (inside the job, s; {args.repeats} repeats)")
    print(f"{'stage':<13}{'jobs':>6}{'median':>9}{'max':>9}{'target':>9}")
    for name, values in sorted(stages.items(), key=lambda kv: -max(kv[1])):
        target = f"≤ {STAGE_TARGETS[name]:g}" if name in STAGE_TARGETS else ""
        flag = "  over target" if name in STAGE_TARGETS and max(values) > STAGE_TARGETS[name] else ""
        print(
            f"{name:<13}{len(values) // args.repeats:>6}{statistics.median(values):>9.2f}{max(values):>9.2f}"
            f"{target:>9}{flag}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
