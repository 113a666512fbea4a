"""Benchmark of the workflow on the fixture campaign (a script, not a test).

    .venv/bin/python bench/bench_workflow.py [--repeats 3] [--cores 2] [-- SNAKEMAKE_ARGS…]

Each repeat makes a fresh copy of the project (Snakefile, workflow/, config/, calib/,
profiles/) and of raw/fixture *without* iso/calibrated in a temporary folder, then times
three runs of ``snakemake --cores N`` there, wall clock, start-up included:

- cold:    everything from the raw files to the report and the recording;
- no-op:   the same command again (nothing to do: DAG build and up-to-date checks only);
- partial: after copying iso/calibrated/ in (its ingest, its ISO assessment, the report
           and the recording re-run; nothing else);
- plate:   cold, in another copy whose world/plate has ``--plate-spots`` spots (6000) on the
           fixture's plane instead of 12: a plate scanned densely costs seconds, not minutes.

The targets (issue 16): cold ≤ 10 s, no-op ≤ 1.5 s, partial ≤ a third of the cold run, the
plate within 2 s of the cold run (each the best of the repeats).

Prints every sample, then one table: the best (the least disturbed by other work on the
machine) and the median of each kind, side by side with its target and PASS/FAIL (cold ≤ 10 s
on 2 cores), and the load average before and after; then the time of each stage in the cold
runs as the stages log it ("stage <name> done in <t> s (CPU <c> s)": the work inside the job,
wall clock and the CPU of its thread), with the end-effector stage's target of 2 s.
Arguments after ``--`` go to every snakemake run (e.g. ``-- --scheduler greedy``).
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
#: targets per run (s, wall clock, best of the repeats), where there is one
RUN_TARGETS = {"cold": 10.0, "no-op": 1.5}
#: targets relative to the best cold run: (factor, added s)
RELATIVE_TARGETS = {"partial": (1 / 3, 0.0), "plate": (1.0, 2.0)}
#: the plate's shot noise along its normal (mm), as the fixture's tracker
PLATE_NOISE = 0.0065
#: the stage's last log line (calib.runtime.stage_log.stage); logs of before the CPU figure lack it
_DONE = re.compile(r"stage (\w+) done in ([0-9.]+) s(?: \(CPU ([0-9.]+) s\))?")


def stage_times(project: Path) -> dict[str, list[tuple[float, float]]]:
    """Per stage, (wall, CPU) in s of each of its jobs, from the jobs' logs (CPU NaN if not logged)."""
    out: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    for log in (project / "logs").rglob("*.log"):
        for name, seconds, cpu in _DONE.findall(log.read_text(encoding="utf-8", errors="replace")):
            out[name].append((float(seconds), float(cpu) if cpu else float("nan")))
    return dict(out)


def load() -> str:
    """The load averages over 1, 5 and 15 minutes, as uptime prints them."""
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def make_project(dest: Path) -> Path:
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in PROJECT_FILES:
        src = ROOT / name
        (shutil.copytree(src, dest / name, ignore=ignore) if src.is_dir() else shutil.copy2(src, dest / name))
    shutil.copytree(FIXTURE, dest / "raw" / "fixture", ignore=shutil.ignore_patterns("calibrated"))
    return dest


def dense_plate(folder: Path, spots: int, seed: int = 6000) -> None:
    """Rewrite ``folder``'s world/plate.tracker.csv with ``spots`` spots on the plane of its
    own (uniform over their extent, :data:`PLATE_NOISE` along the normal), its reference shots
    kept at the start and the end."""
    import numpy as np

    path = folder / "world" / "plate.tracker.csv"
    lines = path.read_text(encoding="utf-8").splitlines()
    comments = [x for x in lines if x.startswith("#")]
    rows = [x for x in lines if x and not x.startswith("#")]
    header, data = rows[0], [r.split(",") for r in rows[1:]]
    spot_rows = [r for r in data if r[0].strip()]
    first = next(i for i, r in enumerate(data) if r[0].strip())
    last = max(i for i, r in enumerate(data) if r[0].strip())
    pts = np.array([[float(v) for v in r[2:5]] for r in spot_rows])
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    uv = (pts - centre) @ vt[:2].T
    rng = np.random.default_rng(seed)
    new_uv = rng.uniform(uv.min(axis=0), uv.max(axis=0), (spots, 2))
    new = centre + new_uv @ vt[:2] + rng.normal(0.0, PLATE_NOISE, (spots, 1)) * vt[2]
    stamp, sigma = spot_rows[0][5], spot_rows[0][6]
    out = [*comments, header, *(",".join(r) for r in data[:first])]
    out += [f"{k + 1},PLATE{k + 1:04d},{x:.4f},{y:.4f},{z:.4f},{stamp},{sigma}" for k, (x, y, z) in enumerate(new)]
    out += [",".join(r) for r in data[last + 1 :]]
    path.write_text("\n".join(out) + "\n", encoding="utf-8")


def timed_run(project: Path, cores: str, extra: list[str]) -> float:
    # the target first: Snakemake 9's --quiet takes values, and "all" (print nothing) is one of them
    cmd = [sys.executable, "-m", "snakemake", "all", "--cores", cores, "--quiet", "all", *extra]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=project, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"snakemake failed in {project}:\n{(done.stdout + done.stderr)[-4000:]}")
    return elapsed


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1 :] if "--" in argv else []
    own = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind (default 3)")
    parser.add_argument("--cores", default="2", help="snakemake --cores (default 2, as the targets are set for)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary projects")
    parser.add_argument("--plate-spots", type=int, default=6000, help="spots of the dense plate (default 6000)")
    args = parser.parse_args(own)

    samples: dict[str, list[float]] = {"cold": [], "no-op": [], "partial": [], "plate": []}
    stages: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    load_before = load()
    tmp = Path(tempfile.mkdtemp(prefix="medrue-bench-"))
    try:
        for i in range(args.repeats):
            project = make_project(tmp / f"run{i}")
            samples["cold"].append(timed_run(project, args.cores, extra))
            for name, values in stage_times(project).items():
                stages[name].extend(values)
            samples["no-op"].append(timed_run(project, args.cores, extra))
            shutil.copytree(FIXTURE / "iso" / "calibrated", project / "raw" / "fixture" / "iso" / "calibrated")
            samples["partial"].append(timed_run(project, args.cores, extra))
            dense = make_project(tmp / f"plate{i}")
            dense_plate(dense / "raw" / "fixture", args.plate_spots)
            samples["plate"].append(timed_run(dense, args.cores, extra))
            print(
                f"repeat {i + 1}/{args.repeats}: " + ", ".join(f"{k} {v[-1]:.1f} s" for k, v in samples.items()),
                flush=True,
            )
    finally:
        if args.keep:
            print(f"projects kept in {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    flags = f" {' '.join(extra)}" if extra else ""
    print(f"\nfixture workflow, --cores {args.cores}{flags}, {args.repeats} repeats (wall clock, s)")
    print(f"load average (1, 5, 15 min): {load_before} before, {load()} after; {os.cpu_count()} CPUs")
    print(f"{'run':<10}{'best':>8}{'median':>9}{'max':>8}{'target':>9}  verdict")
    cold = min(samples["cold"])
    for kind, runs in samples.items():
        best, limit = min(runs), RUN_TARGETS.get(kind)
        if kind in RELATIVE_TARGETS:
            factor, added = RELATIVE_TARGETS[kind]
            limit = factor * cold + added
        verdict = "" if limit is None else ("PASS" if best <= limit else "FAIL")
        print(
            f"{kind:<10}{best:>8.2f}{statistics.median(runs):>9.2f}{max(runs):>8.2f}"
            f"{'' if limit is None else f'≤ {limit:.2f}':>9}  {verdict}"
        )

    print(f"\nstages of the cold runs (inside the job, s; {args.repeats} repeats)")
    print(f"{'stage':<13}{'jobs':>6}{'median':>9}{'max':>9}{'CPU':>9}{'target':>9}")
    for name, jobs in sorted(stages.items(), key=lambda kv: -max(w for w, _ in kv[1])):
        walls, cpus = [w for w, _ in jobs], [c for _, c in jobs]
        target = f"≤ {STAGE_TARGETS[name]:g}" if name in STAGE_TARGETS else ""
        flag = "  over target" if name in STAGE_TARGETS and max(walls) > STAGE_TARGETS[name] else ""
        print(
            f"{name:<13}{len(jobs) // args.repeats:>6}{statistics.median(walls):>9.2f}{max(walls):>9.2f}"
            f"{statistics.median(cpus):>9.2f}{target:>9}{flag}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
