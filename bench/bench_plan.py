"""The selected tool poses against poses drawn at random (issue "medrue plan"), side by side.

For each number of poses: the worst U of the parameters over the ISO box by the design's linear
model (predicted), and the U the pipeline reports (the parameters' part and the whole budget)
after measuring the plan on simulated true robots as far from the nominal as the paper's
(realised, the mean over the robots, the same robots for every row); with the reference design's
5 shots of each world nest and with 20 (the plan's advice). Run:
``python bench/bench_plan.py [--robots 3]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from calib.identify import identify  # noqa: E402
from calib.model import load_model  # noqa: E402
from calib.plan.design import DESIGN_NAMES, design_covariance, predicted_u  # noqa: E402
from calib.plan.make import make_plan, shot_sigma, tool_table  # noqa: E402
from calib.plan.predict import campaign_budget, measure_plan  # noqa: E402
from calib.plan.programs import tool_program  # noqa: E402
from calib.simulate import random_truth  # noqa: E402
from calib.uncertainty.map import uncertainty_map  # noqa: E402
from calib.uncertainty.propagation import smr_jacobian  # noqa: E402
from tests.support.plans import plan_folder  # noqa: E402


def realised(nominal, plan, programs, seeds, world_shots: int = 5) -> tuple[float, float]:
    """Mean over the robots of the worst reported U over the ISO box: (parameters' part, whole)."""
    parts, whole = [], []
    for seed in seeds:
        truth = random_truth(nominal, np.random.default_rng(seed))
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / "c"
            c = measure_plan(
                nominal, plan.config, plan.iso, programs, seed, folder, truth=truth, world_shots=world_shots
            )
            ident = identify(c.sessions, c.config, c.nominal, c.smr_radius)
        grid = uncertainty_map(ident.calibrated, campaign_budget(ident, c.sessions, 3e-6), plan.iso)
        box = grid[grid["region"] == "ISO box"]
        parts.append(float(box["U_parameters"].max()))
        whole.append(float(box["U"].max()))
    return float(np.mean(parts)), float(np.mean(whole))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--poses", type=int, nargs="*", default=[40, 80])
    args = parser.parse_args()
    nominal = load_model(ROOT / "raw" / "nominal.yaml")
    seeds = range(301, 301 + args.robots)
    print(
        f"{'poses':>5} {'design':>9} {'world':>6} {'predicted U_param':>18} {'realised U_param':>17} "
        f"{'realised U':>11}  (mm; world: shots of each world nest)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = plan_folder(Path(tmp) / "campaign")
        for n in args.poses:
            t = time.perf_counter()
            plan = make_plan(folder, poses=n)
            made = time.perf_counter() - t
            rnd = tool_program([nominal], nominal, plan.iso["centre"], np.random.default_rng(n), n)
            sigma = shot_sigma(None)
            J_sel = smr_jacobian(nominal, DESIGN_NAMES, plan.design.poses.q, s=plan.design.s)
            # the direct sessions' prior alone: the design's information less its tool shots'
            prior = np.linalg.inv(plan.design.cov) - np.einsum("nik,nil->kl", J_sel, J_sel) / sigma**2
            C_rnd = design_covariance(nominal, rnd.q, prior, sigma, float(nominal.home["q1"]))
            rows = {
                "selected": (plan.selected_u, plan.programs),
                "random": (
                    float(predicted_u(nominal, C_rnd, plan.iso).max()),
                    {**plan.programs, "tool/ee1": tool_table(rnd)},
                ),
            }
            for shots in (5, 20):
                for name, (linear, programs) in rows.items():
                    part, whole = realised(nominal, plan, programs, seeds, world_shots=shots)
                    print(f"{n:>5} {name:>9} {shots:>6} {linear:>18.4f} {part:>17.4f} {whole:>11.4f}")
            print(f"      (the plan of {n} poses took {made:.1f} s)")


if __name__ == "__main__":
    main()
