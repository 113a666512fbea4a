"""Benchmark of the workflow on fleets of 1, 10 and 100 campaigns (a script, not a test).

    .venv/bin/python bench/bench_fleet.py [--sizes 1 10 100] [--cold-max 10] [--cores 2]

The fleet is written by the simulator: ``--distinct`` campaigns (default 4, one robot's history,
``python -m calib.simulate history``) are simulated once, and the fleet of n campaigns is made
of copies of them under new names (``F001`` …) and serials (four campaigns per robot). A copy
costs the workflow exactly what its original does (the same files, shot for shot), so the
times are those of n different campaigns without simulating n of them.

For each size, in a fresh copy of the project (Snakefile, workflow/, config/, calib/), wall
clock, start-up included:

- plan (first):  ``snakemake -n`` with no parse cache yet (.snakemake/medrue/campaigns);
- plan:          ``snakemake -n`` again (the campaigns' discovery from the cache);
- cold:          ``snakemake --cores N``: everything, raw files to reports, index and histories;
- no-op:         the same command again (nothing to do: parse, DAG, up-to-date checks).

Each run's CPU time (user + system of snakemake and the processes it waits for; not the stage
processes of a run on 2 cores, which the fork server forks and waits for) is printed too: on a machine
where the slurm executor plugin's ``scontrol show config`` hangs until its timeout (slurm
installed, no controller running), every snakemake invocation waits ~9 s of wall clock for
it at start-up, which the CPU time does not count. So the runs are made with a ``scontrol``
first on PATH that fails at once (the jobs run in the snakemake process and never need
slurm); ``--keep-slurm-probe`` measures with the machine's own.

Each size is planned as the workflow plans it (config ``campaign_jobs: auto``, docs/FLEET.md):
10 campaigns or fewer as stage jobs, 11 or more as one job per campaign; the table says which,
with the number of jobs planned.

Cold and no-op runs are made only for sizes up to ``--cold-max`` (a cold run of 100 campaigns
takes ~15 minutes on 2 cores: ``--cold-max 100`` measures it). Above it, cold is estimated by
the straight line through the measured sizes and no-op as that size's plan plus the mean
(no-op − plan) of the measured sizes planned alike (a no-op does a plan's work, then checks
that the outputs are current), each printed as such ("est."). Prints the table and writes
``bench/fleet_scaling.html`` (plotly, offline: plotly.js inlined) and ``bench/fleet_scaling.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROJECT_FILES = ("Snakefile", "workflow", "config", "calib", "profiles")
OUT_HTML = ROOT / "bench" / "fleet_scaling.html"
OUT_JSON = ROOT / "bench" / "fleet_scaling.json"
#: campaigns per robot in the synthetic fleet
PER_ROBOT = 4
#: the targets of issue 10 for a fleet of 100 campaigns (s)
TARGETS = {"plan": 5.0, "no-op": 5.0}
KINDS = ("plan (first)", "plan", "no-op", "cold")


def simulate(dest: Path, distinct: int, seed: int, iso_cycles: int | None) -> list[Path]:
    """``distinct`` campaigns of one robot, by the simulator's history command."""
    cmd = [sys.executable, "-m", "calib.simulate", "history", "--out", str(dest), "--serial", "BENCH"]
    cmd += ["--campaigns", str(distinct), "--seed", str(seed)]
    if iso_cycles is not None:
        cmd += ["--iso-cycles", str(iso_cycles)]
    subprocess.run(cmd, check=True, cwd=ROOT, capture_output=True, timeout=3600)
    return sorted(p for p in dest.iterdir() if p.is_dir())


def make_fleet(project: Path, sources: list[Path], n: int) -> None:
    """``n`` campaigns under project/raw: copies of ``sources`` named F001 …, four per serial."""
    project.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in PROJECT_FILES:
        src = ROOT / name
        (shutil.copytree(src, project / name, ignore=ignore) if src.is_dir() else shutil.copy2(src, project / name))
    for k in range(n):
        folder = project / "raw" / f"F{k + 1:03d}"
        shutil.copytree(sources[k % len(sources)], folder)
        config = folder / "campaign.yaml"
        text = re.sub(r"(?m)^name: .*$", f"name: F{k + 1:03d}", config.read_text())
        text = re.sub(r"(?m)^robot_serial: .*$", f'robot_serial: "R{k // PER_ROBOT + 1:03d}"', text)
        config.write_text(text)


#: CPU seconds (user + system) of each timed run's snakemake process and its jobs, by kind and size
CPU: dict[str, dict[int, float]] = {}


#: a folder put first on PATH whose ``scontrol`` fails at once (:func:`main`), or None
NO_PROBE: Path | None = None


#: by size: how the run planned the campaigns (stages or campaigns, config campaign_jobs) and
#: how many jobs its first plan had
PLANS: dict[int, tuple[str, int]] = {}


def _plan_of(text: str) -> tuple[str, int]:
    """(mode, jobs) of a dry run's output: its job stats' total, campaign_run jobs or not."""
    total = re.search(r"^total\s+(\d+)$", text, re.M)
    return ("campaigns" if re.search(r"^campaign_run\s+\d+$", text, re.M) else "stages"), int(total[1]) if total else 0


def timed(project: Path, kind: str, n: int, *args: str) -> float:
    """Wall clock of ``snakemake *args`` in ``project``; its CPU time goes to :data:`CPU`."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if NO_PROBE is not None:
        env["PATH"] = f"{NO_PROBE}{os.pathsep}{env.get('PATH', '')}"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "snakemake", *args], cwd=project, capture_output=True, text=True, env=env
    )
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU.setdefault(kind, {})[n] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise SystemExit(f"snakemake {' '.join(args)} failed in {project}:\n{(done.stdout + done.stderr)[-4000:]}")
    if kind == "plan (first)":
        PLANS[n] = _plan_of(done.stdout + done.stderr)
    return seconds


def fit(sizes: list[int], seconds: list[float]) -> tuple[float, float]:
    """(intercept, slope) of the least-squares line through (size, seconds)."""
    slope, intercept = np.polyfit(np.asarray(sizes, float), np.asarray(seconds, float), 1)
    return float(intercept), float(slope)


def plot(results: dict[str, dict[int, tuple[float, bool]]], path: Path) -> None:
    import plotly.graph_objects as go

    fig = go.Figure()
    colours = {"plan (first)": "#9467bd", "plan": "#1f77b4", "no-op": "#2ca02c", "cold": "#d62728"}
    for kind, points in results.items():
        sizes = sorted(points)
        if len(sizes) < 1:
            continue
        seconds = [points[s][0] for s in sizes]
        symbols = ["circle-open" if points[s][1] else "circle" for s in sizes]
        fig.add_trace(
            go.Scatter(
                x=sizes,
                y=seconds,
                mode="markers",
                marker={"color": colours[kind], "size": 10, "symbol": symbols},
                name=kind,
            )
        )
        measured = [s for s in sizes if not points[s][1]]
        if len(measured) >= 2:
            a, b = fit(measured, [points[s][0] for s in measured])
            xs = np.linspace(0, max(sizes), 50)
            fig.add_trace(
                go.Scatter(
                    x=xs,
                    y=a + b * xs,
                    mode="lines",
                    line={"color": colours[kind], "dash": "dot"},
                    name=f"{kind}: {a:.1f} s + {b:.2f} s × n",
                )
            )
    for kind, target in TARGETS.items():
        fig.add_hline(y=target, line={"dash": "dash", "color": "#888"}, annotation_text=f"{kind} target {target:g} s")
    fig.update_layout(
        title="Workflow cost against the number of campaigns (open markers: estimated from the line)",
        xaxis_title="campaigns",
        yaxis_title="wall clock (s), log scale",
        yaxis_type="log",
        template="plotly_white",
    )
    fig.write_html(path, include_plotlyjs=True, full_html=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 100])
    parser.add_argument("--cold-max", type=int, default=10, help="largest fleet run cold (above: estimated)")
    parser.add_argument("--cores", default="2")
    parser.add_argument("--distinct", type=int, default=PER_ROBOT, help="campaigns simulated (then copied)")
    parser.add_argument("--seed", type=int, default=10)
    parser.add_argument("--iso-cycles", type=int, help="cycles of each ISO run (default: the reference 30)")
    parser.add_argument("--keep-slurm-probe", action="store_true", help="leave scontrol on PATH as it is")
    args = parser.parse_args()
    global NO_PROBE

    results: dict[str, dict[int, tuple[float, bool]]] = {k: {} for k in KINDS}
    with tempfile.TemporaryDirectory(prefix="bench_fleet_") as tmp:
        if not args.keep_slurm_probe:
            NO_PROBE = Path(tmp) / "bin"
            NO_PROBE.mkdir()
            (NO_PROBE / "scontrol").write_text("#!/bin/sh\nexit 1\n")
            (NO_PROBE / "scontrol").chmod(0o755)
        t0 = time.perf_counter()
        sources = simulate(Path(tmp) / "sources", args.distinct, args.seed, args.iso_cycles)
        print(f"simulated {len(sources)} campaigns in {time.perf_counter() - t0:.0f} s", flush=True)
        for n in sorted(args.sizes):
            project = Path(tmp) / f"fleet{n}"
            make_fleet(project, sources, n)
            results["plan (first)"][n] = (timed(project, "plan (first)", n, "-n", "--cores", args.cores), False)
            results["plan"][n] = (timed(project, "plan", n, "-n", "--cores", args.cores), False)
            if n <= args.cold_max:
                results["cold"][n] = (timed(project, "cold", n, "--cores", args.cores), False)
                results["no-op"][n] = (timed(project, "no-op", n, "--cores", args.cores), False)
            print(f"{n:4d} campaigns: " + ", ".join(f"{k} {v[n][0]:.1f} s" for k, v in results.items() if n in v))
            shutil.rmtree(project)
    measured = sorted(results["cold"])
    if len(measured) >= 2:
        a, b = fit(measured, [results["cold"][s][0] for s in measured])
        ca, cb = fit(measured, [CPU["cold"][s] for s in measured])
        for n in args.sizes:
            if n not in results["cold"]:
                results["cold"][n] = (a + b * n, True)
                CPU["cold"][n] = ca + cb * n
    for n in args.sizes:
        # a no-op not run: the plan plus the (no-op - plan) of the measured sizes planned alike
        alike = [s for s in set(results["no-op"]) & set(results["plan"]) if PLANS.get(s, ("",))[0] == PLANS[n][0]]
        if n not in results["no-op"] and n in results["plan"] and alike:
            extra = float(np.mean([results["no-op"][s][0] - results["plan"][s][0] for s in alike]))
            extra_cpu = float(np.mean([CPU["no-op"][s] - CPU["plan"][s] for s in alike]))
            results["no-op"][n] = (results["plan"][n][0] + extra, True)
            CPU["no-op"][n] = CPU["plan"][n] + extra_cpu

    print(f"\n{'campaigns':>10}{'planned as':>12}{'jobs':>7}" + "".join(f"{k:>16}" for k in KINDS))
    for n in sorted(args.sizes):
        mode, jobs = PLANS.get(n, ("?", 0))
        cells = []
        for kind in KINDS:
            if n in results[kind]:
                seconds, estimated = results[kind][n]
                cells.append(f"{seconds:11.1f} s{' est' if estimated else '    '}")
            else:
                cells.append(f"{'—':>16}")
        print(f"{n:>10}{mode:>12}{jobs:>7}" + "".join(f"{c:>16}" for c in cells))
    print(
        f"\nCPU (user + system of snakemake and what it waits for, not the fork server's stages)\n{'campaigns':>10}"
        + "".join(f"{k:>16}" for k in KINDS)
    )
    for n in sorted(args.sizes):
        cells = [
            f"{CPU[k][n]:11.1f} s{' est' if results[k][n][1] else '    '}" if n in CPU.get(k, {}) else f"{'—':>16}"
            for k in KINDS
        ]
        print(f"{n:>10}" + "".join(f"{c:>16}" for c in cells))
    for kind, target in TARGETS.items():
        biggest = max(results[kind]) if results[kind] else None
        if biggest is not None:
            seconds, estimated = results[kind][biggest]
            verdict = "meets" if seconds <= target else "misses"
            print(
                f"{kind} at {biggest} campaigns: {seconds:.1f} s{' (est.)' if estimated else ''} {verdict} {target:g} s"
            )
    print(
        "est.: cold from the straight line through the measured sizes; no-op as the plan of that size plus the "
        "(no-op − plan) of the measured sizes planned alike; '—': none planned alike was measured"
    )
    OUT_JSON.write_text(
        json.dumps(
            {
                k: {
                    str(n): {
                        "seconds": s,
                        "estimated": e,
                        "cpu_seconds": CPU.get(k, {}).get(n),
                        "planned_as": PLANS.get(n, ("?", 0))[0],
                        "jobs": PLANS.get(n, ("?", 0))[1],
                    }
                    for n, (s, e) in v.items()
                }
                for k, v in results.items()
            },
            indent=1,
        )
    )
    plot(results, OUT_HTML)
    print(f"wrote {OUT_HTML.relative_to(ROOT)} and {OUT_JSON.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
