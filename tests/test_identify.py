"""Identification groups 1–4 against the truth of simulated campaigns (issue #2 acceptance)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from calib.identify import Bounds, identify
from calib.params import NAMES, names_in_group
from tests.support.campaigns import Simulated, simulated_seed, simulated_seeds, tolerance
from tests.support.paths import SEEDS


def assert_within_tolerance(result: Simulated) -> None:
    t = result.errors()
    t["tol"] = [tolerance(p, u) for p, u in zip(t["parameter"], t["unit"])]
    print(t[["parameter", "truth", "identified", "std", "error", "tol"]].to_string())
    bad = t[t["error"].abs() > t["tol"]]
    assert bad.empty, f"outside tolerance:\n{bad.to_string()}"


def test_fixture_groups_1_to_4_within_tolerance(fixture_result: Simulated) -> None:
    assert_within_tolerance(fixture_result)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS[:5])
def test_random_robot_within_tolerance(seed: int, campaigns_dir: str) -> None:
    assert_within_tolerance(simulated_seed(seed, campaigns_dir))


def test_every_group_1_to_4_parameter_is_identified(fixture_result: Simulated) -> None:
    t = fixture_result.ident.parameters
    ident = t[t["group"] < 5]
    assert len(ident) == 26
    assert (ident["std"] > 0).all() and np.isfinite(ident["std"]).all()
    assert list(t["parameter"][:6]) == names_in_group(1)
    assert list(t["parameter"]) == list(NAMES) and len(t) == 37  # groups 5 and 6: tests/test_endeffector.py


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS[:5])
def test_direct_values_within_tolerance(seed: int, campaigns_dir: str) -> None:
    """The direct method alone (before the end-effector refinement) meets the tolerances too."""
    t = simulated_seed(seed, campaigns_dir).direct_errors()
    t["tol"] = [tolerance(p, u) for p, u in zip(t["parameter"], t["unit"])]
    bad = t[t["error"].abs() > t["tol"]]
    assert bad.empty, f"outside tolerance:\n{bad.to_string()}"


@pytest.mark.slow
def test_uncertainties_are_honest(campaigns_dir: str) -> None:
    """Over 20 campaigns the share of |error| > 2σ of the direct method lies in [1 %, 12 %]
    (4.6 % if Gaussian)."""
    errors = pd.concat([sim.direct_errors() for sim in simulated_seeds(SEEDS, campaigns_dir)])
    share = float((errors["z"].abs() > 2).mean())
    rms_z = errors.groupby("parameter")["z"].apply(lambda z: float(np.sqrt(np.mean(z**2))))
    print(f"share beyond 2σ: {share:.3f} of {len(errors)}\n{rms_z.round(2).to_string()}")
    assert 0.01 <= share <= 0.12
    # no parameter's uncertainty is off by more than a factor of two
    assert rms_z.between(0.5, 2.0).all(), rms_z[~rms_z.between(0.5, 2.0)]


def test_short_arc_estimate_counts_little(fixture_result: Simulated) -> None:
    """D from a q_a sweep (≈22° arc) is weighted far below D from the link session."""
    est = fixture_result.ident.joints["m2"].estimates
    d = est[est["joint"] == "D2"]
    sweep = d[d["session"].str.startswith("joints/")]
    link = d[d["session"].str.startswith("links/")]
    assert sweep["arc_deg"].max() < 30 and link["arc_deg"].min() > 60
    assert sweep["weight"].sum() < link["weight"].sum()
    assert (sweep["std_z"] > 2 * link["std_z"].max()).all()


@pytest.mark.slow
def test_smr_radius_matters(fixture_result: Simulated) -> None:
    """Trap 1: forgetting the SMR radius puts the plate surface 19.05 mm too high."""
    c = fixture_result.campaign
    # (the plausibility check would stop it: Φ_0 moves by a radius, past the assembly bound)
    wrong = identify(c.sessions, c.config, c.nominal, smr_radius=0.0, bounds=Bounds.from_config({"assembly_mm": 50.0}))
    right = fixture_result.ident.parameters.set_index("parameter")["identified"]
    wrong_p = wrong.parameters.set_index("parameter")["identified"]
    # Φ_0's origin moves along z_0 ≈ z_W by one radius
    assert wrong_p["z_W"] - right["z_W"] == pytest.approx(c.smr_radius, abs=0.01)
    assert abs(fixture_result.truth["z_W"] - right["z_W"]) < 0.04


def test_lengths_are_between_axes_not_circle_centres(fixture_result: Simulated) -> None:
    """Trap 2: nests sit 15–60 mm off the mid-plane, so 3D centre distances differ by mm."""
    axes = fixture_result.ident.axes
    a_est = [e for e in axes["joints/m2_q4"].estimates if e.joint == "A2"]
    b_est = [e for e in axes["joints/m2_q5"].estimates if e.joint == "B2"]
    T = fixture_result.ident.world.T_0_L()
    pairs = [(T[:3, :3] @ (b.centre - a.centre)) for a in a_est for b in b_est]
    delta = max(pairs, key=lambda d: abs(d[0]))  # the nests farthest apart along x_0
    naive = float(np.linalg.norm(delta))
    truth = fixture_result.truth["l_21"]
    l21 = fixture_result.ident.parameters.set_index("parameter").loc["l_21", "identified"]
    assert abs(delta[0]) > 10.0
    # eq. 36–37 would be off by about Δx² / 2l
    assert naive - truth == pytest.approx(delta[0] ** 2 / (2 * truth), rel=0.05, abs=0.02)
    assert abs(l21 - truth) < 0.04 < naive - truth


@pytest.mark.slow
def test_repeat_sessions_are_combined(fixture_result: Simulated) -> None:
    """A second link session and a second q4 sweep add estimates; the points get no worse."""
    from calib.plan.programs import link_program, sweep_program
    from calib.simulate import make_scenario
    from calib.simulate.sessions import START, _nest_session, sweep_nests

    truth = fixture_result.truth
    scenario = make_scenario(truth, 2026)
    c = fixture_result.campaign
    extra = {
        "links/m1_b": _nest_session(
            scenario,
            "links/m1_b",
            link_program(np.array(truth.home_vector()), "m1"),
            [n for link in scenario.layout["m1"].values() for n in link],
            START,
        ),
        "joints/m2_q4_b": _nest_session(
            scenario, "joints/m2_q4_b", sweep_program(truth, "m2", "q4"), sweep_nests(scenario, "m2", "q4"), START
        ),
    }
    sessions = dict(c.sessions)
    for key, s in extra.items():  # as the reader gives them: each pose's log line, the session's key
        log = s.robot.assign(log_line=np.arange(len(s.robot)) + 2)
        sessions[key] = s.tracker.merge(log, on="pose").assign(session=key)
    more = identify(sessions, c.config, c.nominal, c.smr_radius, refine=False)
    est = more.joints["m1"].estimates
    assert set(est[est["joint"] == "E1"]["session"]) == {"links/m1", "links/m1_b"}
    assert (more.joints["m2"].estimates["session"] == "joints/m2_q4_b").sum() == 6
    before = identify(c.sessions, c.config, c.nominal, c.smr_radius, refine=False).parameters.set_index("parameter")
    after = more.parameters.set_index("parameter")
    for name in ("l_12", "l_14", "l_24", "dq4"):
        assert after.loc[name, "std"] < before.loc[name, "std"]
        assert abs(after.loc[name, "identified"] - truth[name]) < tolerance(name, after.loc[name, "unit"])
    # m1's world and m2's link-only points are untouched by m1's new session
    assert after.loc["x_W", "identified"] == before.loc["x_W", "identified"]
