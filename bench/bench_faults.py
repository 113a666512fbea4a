"""Benchmark: a faulty campaign costs no more than a clean one, +50 % (a script, not a test).

    .venv/bin/python bench/bench_faults.py [--seeds 101 102 103]

For each seed, times the whole identification (``calib.identify.identify``: registration,
robust direct fits, end-effector fit and refinement), in one process, on the clean
simulated campaign, on the same campaign with 2 % of its shots carrying gross errors of
0.5–5 mm (reference shots and tool shots included), and with the tracker at a new station for
every session. Prints the times side by side and the ratio to the clean run.
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from calib.campaign import read_campaign  # noqa: E402
from calib.identify import identify  # noqa: E402
from calib.model import load_model  # noqa: E402
from calib.simulate import make_scenario, random_truth, simulate_campaign  # noqa: E402
from calib.simulate.writer import write_campaign  # noqa: E402

NOMINAL = ROOT / "raw" / "nominal.yaml"
LIMIT = 1.5  # a fault run may take this much of a clean run's time


def contaminate(folder: Path, rng: np.random.Generator, share: float = 0.02) -> int:
    """Move ``share`` of the shots of every non-ISO tracker file by 0.5–5 mm; returns how many."""
    planted = 0
    for path in sorted(folder.rglob("*.tracker.csv")):
        if "iso" in path.relative_to(folder).parts:
            continue
        lines = path.read_text().splitlines()
        start = next(i for i, line in enumerate(lines) if line and not line.startswith("#")) + 1
        header = lines[start - 1].split(",")
        rows = [i for i in range(start, len(lines)) if lines[i].strip()]
        for i in rng.choice(rows, math.ceil(share * len(rows)), replace=False):
            fields = lines[i].split(",")
            d = rng.normal(size=3)
            d *= rng.uniform(0.5, 5.0) / np.linalg.norm(d)
            for axis, v in zip("xyz", d):
                k = header.index(axis)
                fields[k] = f"{float(fields[k]) + v:.4f}"
            lines[i] = ",".join(fields)
            planted += 1
        path.write_text("\n".join(lines) + "\n")
    return planted


def timed(folder: Path) -> float:
    campaign = read_campaign(folder)
    start = time.perf_counter()
    identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103])
    args = parser.parse_args(argv)
    nominal = load_model(NOMINAL)
    tmp = Path(tempfile.mkdtemp(prefix="medrue-faults-"))
    rows = []
    try:
        for seed in args.seeds:
            truth = random_truth(nominal, np.random.default_rng(seed))
            clean = tmp / f"clean{seed}"
            scenario = make_scenario(truth, seed)
            write_campaign(clean, scenario, simulate_campaign(scenario, nominal, iso_sessions=0), NOMINAL)
            dirty = tmp / f"dirty{seed}"
            shutil.copytree(clean, dirty)
            contaminate(dirty, np.random.default_rng(seed + 1000))
            moved = tmp / f"moved{seed}"
            scenario = make_scenario(truth, seed, restation=True)
            write_campaign(moved, scenario, simulate_campaign(scenario, nominal, iso_sessions=0), NOMINAL)
            timed(clean)  # warm the imports and caches
            rows.append((seed, timed(clean), timed(dirty), timed(moved)))
            print(
                f"seed {seed}: clean {rows[-1][1]:.2f} s, 2 % outliers {rows[-1][2]:.2f} s, "
                f"re-stationed {rows[-1][3]:.2f} s",
                flush=True,
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\nidentification of one campaign (s), {len(rows)} seeds; a fault run may take ≤ {LIMIT:g}× the clean one")
    print(f"{'campaign':<16}{'median':>9}{'max':>9}{'× clean':>9}")
    for label, k in (("clean", 1), ("2 % outliers", 2), ("re-stationed", 3)):
        values = [r[k] for r in rows]
        ratio = max(r[k] / r[1] for r in rows)
        flag = "  over the limit" if ratio > LIMIT else ""
        print(f"{label:<16}{statistics.median(values):>9.2f}{max(values):>9.2f}{ratio:>9.2f}{flag}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
