"""Speed of the two numerical kernels in the hot loops (a script, not a test).

    .venv/bin/python bench/bench_speed.py [--poses 100000] [--repeats 20] [--points 65] [--circle-candidate FILE]

- Forward kinematics of the SMR centre: :func:`calib.kinematics.smr_positions` over one
  batch of ``--poses`` random poses about home, and the same function called pose by pose
  (a Python loop over ``--loop-poses``), with :func:`calib.kinematics.forward` (the full
  kinematics, every point) beside them; targets ≥ 5 M poses/s batched and ≥ 200 times the
  loop. The largest difference between the two paths' p_S is printed with them.
- The circle fit of one nest (:func:`calib.fit.fit_circle`, ``--points`` shots on a 130°
  arc of 400 mm radius, 0.02 mm noise, 5 m from the tracker); target ≤ 0.5 ms. With
  ``--circle-candidate FILE`` (another version of ``calib/fit/circle.py``), that version's
  fit too, and the largest difference of the two fits' results.

Every figure is the best of ``--repeats`` timings (ten times as many for the circle), one
core, in the process's CPU time (``--clock wall`` for the wall clock): on a shared machine the
wall clock also counts the time given to other processes, and the best is the figure least
disturbed by them.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from calib.fit import CircleFit, fit_circle
from calib.kinematics import forward, smr_positions
from calib.model import Model, load_model

ROOT = Path(__file__).resolve().parents[1]
#: the poses: home ± this (q1 mm, q2 … q6 deg), all of them reachable
SPREAD = np.array([200.0, 15.0, 12.0, 15.0, 12.0, 40.0])
FK_RATE_TARGET = 5e6  # poses/s, batched
FK_RATIO_TARGET = 200.0  # batched over pose by pose
CIRCLE_TARGET = 0.5e-3  # s


CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}


def best_time(fn: Callable[[], object], repeats: int, clock: Callable[[], float] = time.process_time) -> float:
    """The least of ``repeats`` timings of ``fn()`` (s) by ``clock``.

    CPU time by default, not the wall clock: on a shared machine the wall clock also counts
    the time the scheduler gives other processes (everything here runs on one thread).
    """
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return min(times)


def bench_model() -> Model:
    """The nominal robot with every group moved off nominal, so that no term vanishes."""
    nominal = load_model(ROOT / "raw" / "nominal.yaml")
    rng = np.random.default_rng(1)
    return nominal.replace(**{n: v + rng.normal(scale=0.5) for n, v in nominal.values.items() if n != "b_q1"})


def nest_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) shots of a nest turning 130° on a 400 mm circle, 0.02 mm noise, 5 m away."""
    angle = np.radians(np.linspace(0.0, 130.0, n) + 20.0)
    local = np.column_stack([400.0 * np.cos(angle), 400.0 * np.sin(angle), np.zeros(n)])
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return local @ rotation.T + np.array([5000.0, -800.0, 300.0]) + rng.normal(scale=0.02, size=(n, 3))


def load_candidate(path: str) -> Callable[..., CircleFit]:
    """``fit_circle`` of another version of ``calib/fit/circle.py`` (a file), to time beside this one."""
    spec = importlib.util.spec_from_file_location("calib.fit._candidate_circle", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"--circle-candidate {path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module.fit_circle


def circle_difference(a: CircleFit, b: CircleFit) -> tuple[float, float]:
    """(largest difference of centre, normal and radius; of the covariance relative to its largest term)."""
    geometry = max(np.abs(a.centre - b.centre).max(), np.abs(a.normal - b.normal).max(), abs(a.radius - b.radius))
    return float(geometry), float(np.abs(a.cov - b.cov).max() / np.abs(a.cov).max())


# ----------------------------------------------------------------------------------------------


def row(label: str, value: str, reference: str = "", target: str = "", ok: bool | None = None) -> str:
    """One line of the tables: the figure, the reference implementation's, the target, PASS/FAIL."""
    verdict = "" if ok is None else "PASS" if ok else "FAIL"
    return f"{label:<33}{value:>14}{reference:>13}{target:>10}{verdict:>6}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--poses", type=int, default=100_000, help="poses in the batch (default 100000)")
    parser.add_argument("--loop-poses", type=int, default=300, help="poses of the pose-by-pose loop (default 300)")
    parser.add_argument("--points", type=int, default=65, help="shots of the nest's circle (default 65)")
    parser.add_argument("--repeats", type=int, default=20, help="timings of each figure, best taken (default 20)")
    parser.add_argument(
        "--circle-candidate",
        metavar="FILE",
        help="another version of calib/fit/circle.py whose fit_circle to time beside this one, and compare",
    )
    parser.add_argument(
        "--clock", choices=("cpu", "wall"), default="cpu", help="time by CPU time (default) or the wall clock"
    )
    args = parser.parse_args(argv)
    clock = CLOCKS[args.clock]
    timed = lambda fn, repeats: best_time(fn, repeats, clock)  # noqa: E731

    model = bench_model()
    rng = np.random.default_rng(2)
    q = np.array(model.home_vector()) + rng.uniform(-1.0, 1.0, (args.poses, 6)) * SPREAD
    q_loop = q[: args.loop_poses]
    fk_diff = float(np.abs(smr_positions(model, q) - forward(model, q).p_S).max())
    t_batch = timed(lambda: smr_positions(model, q), args.repeats)
    t_loop = timed(lambda: [smr_positions(model, qk) for qk in q_loop], max(3, args.repeats // 4))
    t_fwd_batch = timed(lambda: forward(model, q), max(3, args.repeats // 4))
    t_fwd_loop = timed(lambda: [forward(model, qk) for qk in q_loop], max(3, args.repeats // 4))
    rate, loop_rate = args.poses / t_batch, len(q_loop) / t_loop
    fwd_rate, fwd_loop_rate = args.poses / t_fwd_batch, len(q_loop) / t_fwd_loop

    points = nest_points(args.points, rng)
    circle_repeats = 10 * args.repeats
    t_fit = timed(lambda: fit_circle(points, min_arc_deg=20.0), circle_repeats)
    candidate = load_candidate(args.circle_candidate) if args.circle_candidate else None
    if candidate is not None:
        geometry_diff, cov_diff = circle_difference(candidate(points), fit_circle(points, min_arc_deg=20.0))
        t_candidate = timed(lambda: candidate(points), circle_repeats)

    clock_name = "CPU time" if args.clock == "cpu" else "wall clock"
    print(f"forward kinematics of the SMR: {args.poses} poses batched, {len(q_loop)} pose by pose ({clock_name})")
    print(row("", "smr_positions", "forward", "target"))
    print(row("batched (M poses/s)", f"{rate / 1e6:.2f}", f"{fwd_rate / 1e6:.2f}", "≥ 5", rate >= FK_RATE_TARGET))
    print(row("pose by pose (k poses/s)", f"{loop_rate / 1e3:.1f}", f"{fwd_loop_rate / 1e3:.1f}"))
    ratio, fwd_ratio = rate / loop_rate, fwd_rate / fwd_loop_rate
    print(row("batched / pose by pose", f"{ratio:.0f}", f"{fwd_ratio:.0f}", "≥ 200", ratio >= FK_RATIO_TARGET))
    print(row("max |p_S − forward's| (mm)", f"{fk_diff:.1e}", "", "≤ 1e-12", fk_diff <= 1e-12))

    print(f"\ncircle fit of one nest: {args.points} points, best of {circle_repeats} ({clock_name})")
    if candidate is None:
        print(row("", "fit_circle", "", "target"))
        print(row("time (ms)", f"{t_fit * 1e3:.3f}", "", "≤ 0.5", t_fit <= CIRCLE_TARGET))
    else:
        print(row("", "candidate", "fit_circle", "target"))
        print(row("time (ms)", f"{t_candidate * 1e3:.3f}", f"{t_fit * 1e3:.3f}", "≤ 0.5", t_candidate <= CIRCLE_TARGET))
        print(row("max diff centre, normal, radius", f"{geometry_diff:.1e}", "", "≤ 1e-12", geometry_diff <= 1e-12))
        print(row("max diff covariance (relative)", f"{cov_diff:.1e}", "", "≤ 1e-12", cov_diff <= 1e-12))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
