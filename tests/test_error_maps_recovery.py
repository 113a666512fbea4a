"""The error maps on simulated robots whose errors outside the model are known (issue 18).

- exact robots get no map at all, so they lose nothing;
- a planted transmission error is recovered over its sweep;
- the tool shots refine the joints' maps where they can, and the robot reaches its targets better;
- the calibrated program, run on the true robot without its jitter, misses 300 random
  targets over twice the ISO box by less with the maps than without, at both levels of
  errors outside the model.
"""

from __future__ import annotations

import numpy as np
import pytest

from calib.error_maps import joint_errors
from calib.identify import error_maps, identify, refinement
from calib.iso.program import target_program
from calib.model import Model
from calib.simulate.nonideal import cyclic_error
from calib.simulate.robot import true_smr_positions
from tests.support.campaigns import Simulated, random_targets, scenario_of, simulated_seed

pytestmark = pytest.mark.slow

#: robots of their own (the coverage tests use 101–120 and 201–210)
EXACT_SEEDS = (301, 302, 305)
OUTSIDE_SEEDS = (302, 303)
#: the gain at the targets, measured on 10 robots (docs/METHOD.md, "Error maps"): mean p95
#: 21.6 → 14.3 µm (realistic), 43.0 → 22.8 µm (doubled). These two robots' p95 (realistic:
#: 28.5 → 11.0 and 34.7 → 16.8 µm) are among the larger errors of the ten, where a map has
#: the most to correct; on the ones with the smallest the maps change little either way
GAIN_SEEDS = (302, 305)
#: a realistic robot whose joints' maps, from its sweeps alone, the tool shots refine: p95 18.8 →
#: 11.0 µm (the largest gain of the ten)
JOINT_SEED = 302


def systematic_p95(sim: Simulated, model: Model, level: str, seed: int) -> float:
    """The 95th percentile (mm) of the true SMR's distance from 300 random targets when the
    program of ``model`` runs on the true robot, its joints' jitter off."""
    p_W = random_targets(sim, seed)
    gamma = np.full(len(p_W), float(sim.campaign.config["iso"].get("gamma", 180.0)))
    labels = [f"target {k + 1}" for k in range(len(p_W))]
    made = target_program(model, p_W, gamma, labels, float(model.home["q1"]), np.arange(1, len(p_W) + 1))
    scenario = scenario_of(seed, level)
    q = made.table[[f"q{j}" for j in range(1, 7)]].to_numpy(dtype=float)
    rng = np.random.default_rng([seed, 555])
    p = true_smr_positions(scenario, q, rng, float(scenario.truth.home["q1"]), noise=False)
    return float(np.percentile(np.linalg.norm(p - p_W, axis=1), 95))


def without_maps(sim: Simulated) -> Model:
    c = sim.campaign
    return identify(c.sessions, c.config, c.nominal, c.smr_radius, use_maps=False).calibrated


@pytest.mark.parametrize("seed", EXACT_SEEDS)
def test_a_robot_that_is_its_model_gets_no_map(seed: int, campaigns_dir) -> None:
    sim = simulated_seed(seed, campaigns_dir)
    assert sim.ident.calibrated.maps.empty, sim.ident.calibrated.maps
    assert all(f.order == 0 for f in sim.ident.maps)
    assert sim.ident.end_effector.joint_cov.size == 0  # the tool shots did not refine the joints
    # the guide's lack of fit: without a carriage map, its rows before and after are the same
    guide = sim.ident.end_effector.guide
    assert guide.shape == (25, 7)
    np.testing.assert_array_equal(guide[:, 1:4], guide[:, 4:7])


@pytest.mark.parametrize("seed", OUTSIDE_SEEDS)
def test_the_planted_transmission_errors_are_recovered(seed: int, campaigns_dir) -> None:
    sim = simulated_seed(seed, campaigns_dir, "double")
    truth, outside = scenario_of(seed, "double").truth, scenario_of(seed, "double").outside
    assert outside is not None
    maps = sim.ident.calibrated.maps
    for j, joint in enumerate(("q2", "q3", "q4", "q5")):
        lo, hi = maps.joints[joint].span
        q = np.zeros((61, 6))
        q[:, j + 1] = np.linspace(lo, hi, 61)
        offset = truth[f"d{joint}"]
        true = cyclic_error(outside.joints[j], q[:, j + 1] + offset)
        true -= cyclic_error(outside.joints[j], np.array([truth.home[joint] + offset]))[0]
        error = joint_errors(maps, q)[:, j + 1] - true
        rms_true, rms_error = float(np.sqrt(np.mean(true**2))), float(np.sqrt(np.mean(error**2)))
        # within the sweep the map is the joint's error to about a mdeg (its noise); a joint
        # whose error is below that may stay without a map
        assert rms_error <= max(0.5 * rms_true, 0.0015), (joint, rms_true, rms_error)


@pytest.mark.parametrize("level", ["realistic", "double"])
def test_the_maps_bring_the_error_at_the_targets_down(level: str, campaigns_dir) -> None:
    with_maps, without = [], []
    for seed in GAIN_SEEDS:
        sim = simulated_seed(seed, campaigns_dir, level)
        with_maps.append(systematic_p95(sim, sim.ident.calibrated, level, seed))
        without.append(systematic_p95(sim, without_maps(sim), level, seed))
    um = lambda v: np.round(1e3 * np.array(v), 1)  # noqa: E731
    summary = f"{level}: p95 with the maps {um(with_maps)} µm, without {um(without)} µm"
    print(summary)
    assert np.mean(with_maps) <= 0.8 * np.mean(without), summary


def test_the_tool_shots_refine_the_joints_maps_where_the_sweeps_leave_them_mixed(campaigns_dir, monkeypatch) -> None:
    """Over a sweep's 130° alone the harmonics mix; the tool shots then refine them. With the link
    sessions joined (the default) the maps see about 185° and the criterion refines none of the
    ten realistic robots; without them, seed 302 is refined as before."""
    c = simulated_seed(JOINT_SEED, campaigns_dir, "realistic").campaign
    sim = simulated_seed(JOINT_SEED, campaigns_dir, "realistic")
    assert sim.ident.end_effector.joint_cov.size == 0  # the link sessions joined: nothing to refine
    monkeypatch.setattr(error_maps, "same_base", lambda *a: False)  # the sweeps alone
    ident = identify(c.sessions, c.config, c.nominal, c.smr_radius)
    fit = ident.end_effector
    joints = sorted(fit.maps.joints)
    assert joints == ["q2", "q3", "q4", "q5"] and fit.joint_cov.shape == (16, 16)
    # every refined map has both harmonics, with the refinement's uncertainties
    by_joint = {f.map: f for f in ident.maps}
    for i, joint in enumerate(joints):
        assert len(fit.maps.joints[joint].sin) == 2 and by_joint[joint].order == 2
        std = np.sqrt(np.diag(fit.joint_cov)[4 * i : 4 * i + 4])
        np.testing.assert_allclose(by_joint[joint].std, std)
        assert (std < 0.005).all()  # the data narrowed the prior of 5 mdeg
        # over the sweeps' 130° and the tool poses, two of the four directions are the data's
        # (the second harmonic's σ about 2.4 mdeg), the first harmonic mostly its prior's (4.5–4.8)
        assert by_joint[joint].determined == 2
    refined = systematic_p95(sim, ident.calibrated, "realistic", JOINT_SEED)
    monkeypatch.setattr(refinement, "joint_score", lambda *a: 0.0)
    sweeps_only = identify(c.sessions, c.config, c.nominal, c.smr_radius)
    assert sweeps_only.end_effector.joint_cov.size == 0
    unrefined = systematic_p95(sim, sweeps_only.calibrated, "realistic", JOINT_SEED)
    summary = f"p95 with the joints' maps refined {1e3 * refined:.1f} µm, sweeps' maps {1e3 * unrefined:.1f} µm"
    print(summary)
    assert refined <= 0.8 * unrefined, summary


def test_the_workflow_calibrates_a_robot_that_is_not_its_model(tmp_path, campaigns_dir) -> None:
    """A doubled robot (its guide bowed, its joints' transmission errors) through the workflow:
    the maps are identified and used, their lack of fit says what they took, and the best 37 are
    refitted for a controller without maps."""
    import yaml

    from calib import artifact
    from tests.support.workflow import make_project, ok, snakemake

    sim = simulated_seed(302, campaigns_dir, "double")
    project = make_project(tmp_path / "project", campaign=False)
    ok(snakemake(project, "all_results", campaign=sim.campaign.root))
    results = project / "results" / sim.campaign.config["name"]
    maps = artifact.read_table(results / "endeffector" / "maps.parquet")
    ordered = maps.groupby("map")["order"].first()
    assert (ordered.loc[["q2", "q3", "q4", "q5"]] > 0).all() and ordered.loc["carriage"] > 0
    model = yaml.safe_load((results / "model" / "calibrated.yaml").read_text())
    assert model["error_maps"]["version"] == 1 and set(model["error_maps"]["joints"]) == {"q2", "q3", "q4", "q5"}
    # the same maps as the in-memory identification
    assert sim.ident.calibrated.maps.joints.keys() == {"q2", "q3", "q4", "q5"}
    lack = artifact.read_table(results / "endeffector" / "lack_of_fit.parquet")
    summary = lack[lack["row"] == "summary"].set_index("map")
    # q3's 6 mdeg RMS error over its sweep and link session comes down to their noise; the tool
    # residuals along y_W, 33 µm without the carriage's bow, to under 10 µm
    assert summary.loc["q3", "value"] > 0.005 and summary.loc["q3", "residual"] < 0.0015
    assert summary.loc["tool y", "value"] > 0.025 and summary.loc["tool y", "residual"] < 0.010
    # the guide SMR about the carriage's path: the bow (y₀ 18 µm, z₀ 27 µm RMS) taken out to
    # about twice the straight guide's scatter (6 and 8 µm on an exact robot)
    assert summary.loc["guide y", "value"] > 0.015 and summary.loc["guide y", "residual"] < 0.012
    assert summary.loc["guide z", "value"] > 0.022 and summary.loc["guide z", "residual"] < 0.015
    assert (lack.loc[lack["row"] == "data", "map"] == "guide x").sum() == 25
    # the tool residuals' length against each mapped joint's angle: one point per shot in the fit
    residuals = artifact.read_table(results / "endeffector" / "residuals.parquet")
    inliers = int((~residuals["outlier"].astype(bool)).sum())
    for joint in ("q2", "q3", "q4", "q5"):
        rows = lack[lack["map"] == f"tool vs {joint}"]
        assert len(rows) == inliers and set(rows["row"]) == {"data"}
        kept = residuals[~residuals["outlier"].astype(bool)]
        np.testing.assert_allclose(sorted(rows["x"]), sorted(kept[joint]))
    # the link sessions against the fitted model: 19 and 11 µm RMS per component without the maps,
    # about the tracker's σ (7–8 µm) with them; one point per nest shot against each proximal joint
    for session, joints in (("links/m1", ("q2", "q3")), ("links/m2", ("q4", "q5"))):
        before, after = summary.loc[session, ["value", "residual"]]
        assert after < 0.010 and after < 0.8 * before, (session, before, after)
        for joint in joints:
            rows = lack[lack["map"] == f"{session} vs {joint}"]
            assert len(rows) == 51 * 10 and set(rows["row"]) == {"data"}, session
    geometric = (results / "model" / "calibrated_37.yaml").read_text()
    assert "refitted to the calibrated model with its error maps over 1× the ISO box (375 poses)" in geometric
    assert "error_maps" not in yaml.safe_load(geometric)
