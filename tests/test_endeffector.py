"""Groups 5 and 6 from the end-effector sessions against the truth of simulated campaigns.

Acceptance of the end-effector identification: the closed loop (the calibrated, backlash-
compensated ISO program executed on the true robot) reaches max APA and RPA ≤ 0.03 mm; the
observable combinations are within 0.25 mm / 0.25° and b_q1 within 0.01 mm; σ are honest
over 20 campaigns; a session that cannot determine the tool group stops with a message.
"""

from __future__ import annotations

import functools
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.backlash import backlash_direction
from calib.campaign import read_campaign
from calib.identify import EndEffectorError, identify
from calib.identify.tool_names import CONVENTION, FREE
from calib.iso.assess import assess, summary
from calib.iso.program import iso_program
from calib.model import JOINTS
from calib.plan.programs import tool_program
from calib.simulate import make_scenario, simulate_program
from calib.simulate.sessions import START
from calib.simulate.writer import write_session
from tests.support.campaigns import Simulated, old_format_seed, simulated_seed, simulated_seeds
from tests.support.paths import SEEDS

#: acceptance limits
MAX_APA = MAX_RPA = 0.03
#: the combinations absorb what groups 1–4 leave: 0.25 mm or 0.25°, b_q1 0.01 mm
COMBINATION_TOL = {"b_q1": 0.01}
DEFAULT_TOL = 0.25


def _table(before: pd.DataFrame, after: pd.DataFrame) -> str:
    cols = ["point", "APA", "RP", "RPA"]
    both = before[cols].merge(after[cols], on="point", suffixes=(" before", " after"))
    return both.to_string(index=False, float_format=lambda v: f"{v:.4f}")


@functools.cache
def closed_loop(seed: int, root: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The seed's campaign, its calibrated ISO program run on the true robot: (before, after)."""
    sim = simulated_seed(seed, root)
    folder = sim.campaign.root
    program = iso_program(sim.ident.calibrated, sim.campaign.iso or {})
    write_session(folder, simulate_program(make_scenario(sim.truth, seed), program, "iso/calibrated/s01"))
    sessions = read_campaign(folder).sessions
    before = assess(sim.ident.world, {k: v for k, v in sessions.items() if k.startswith("iso/nominal/")}, "nominal")
    after = assess(
        sim.ident.world, {k: v for k, v in sessions.items() if k.startswith("iso/calibrated/")}, "calibrated"
    )
    return before, after


def test_fixture_closes_the_loop(fixture_result: Simulated) -> None:
    """raw/fixture's iso/calibrated is the pipeline's program run on the true robot."""
    c, ident = fixture_result.campaign, fixture_result.ident
    program = iso_program(ident.calibrated, c.iso or {})
    logged = c.sessions["iso/calibrated/s01"]
    logged = logged[~logged["reference"]].drop_duplicates("pose").sort_values("pose")
    np.testing.assert_allclose(
        logged[list(JOINTS)].to_numpy(float), program[list(JOINTS)].to_numpy(float), atol=1e-6
    )  # the controller logs 6 decimals
    iso = {
        m: assess(ident.world, {k: v for k, v in c.sessions.items() if k.startswith(f"iso/{m}/")}, m)
        for m in ("nominal", "calibrated")
    }
    print(_table(iso["nominal"], iso["calibrated"]))
    after = summary(iso["calibrated"])
    assert after["max_APA"] <= MAX_APA and after["max_RPA"] <= MAX_RPA, after
    assert summary(iso["nominal"])["max_APA"] > 10.0  # the robot really was far off before


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS[:2])  # two more in tests/test_plan_prediction.py, on a plan's programs
def test_other_robots_close_the_loop(seed: int, campaigns_dir: str) -> None:
    before, after = closed_loop(seed, campaigns_dir)
    print(f"seed {seed}\n{_table(before, after)}")
    figures = summary(after)
    assert figures["max_APA"] <= MAX_APA and figures["max_RPA"] <= MAX_RPA, figures
    assert summary(before)["max_APA"] > 100 * figures["max_APA"]


def _assert_combinations(sim: Simulated) -> None:
    t = sim.combination_errors()
    t["tol"] = [COMBINATION_TOL.get(c, DEFAULT_TOL) for c in t["combination"]]
    print(t.to_string())
    bad = t[t["error"].abs() > t["tol"]]
    assert bad.empty, f"outside tolerance:\n{bad.to_string()}"


def test_fixture_combinations_within_tolerance(fixture_result: Simulated) -> None:
    _assert_combinations(fixture_result)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS[:5])
def test_random_robot_combinations_within_tolerance(seed: int, campaigns_dir: str) -> None:
    _assert_combinations(simulated_seed(seed, campaigns_dir))


@pytest.mark.slow
def test_group_5_6_uncertainties_are_honest(campaigns_dir: str) -> None:
    """Over 20 campaigns, the share of combination errors beyond 2σ lies in [1 %, 12 %]."""
    errors = pd.concat([sim.combination_errors() for sim in simulated_seeds(SEEDS, campaigns_dir)])
    share = float((errors["z"].abs() > 2).mean())
    rms_z = errors.groupby("combination")["z"].apply(lambda z: float(np.sqrt(np.mean(z**2))))
    print(f"share beyond 2σ: {share:.3f} of {len(errors)}\n{rms_z.round(2).to_string()}")
    assert 0.01 <= share <= 0.12
    assert rms_z.between(0.4, 2.0).all(), rms_z[~rms_z.between(0.4, 2.0)]


@pytest.mark.slow
def test_refined_groups_1_to_4_are_honest_and_no_worse(campaigns_dir: str) -> None:
    """The refinement's σ are honest too, and it brings groups 1–4 closer to the truth."""
    sims = simulated_seeds(SEEDS, campaigns_dir)
    refined = pd.concat([s.errors() for s in sims])
    direct = pd.concat([s.direct_errors() for s in sims])
    share = float((refined["z"].abs() > 2).mean())
    print(
        f"refined: share beyond 2σ {share:.3f}; rms error refined "
        f"{np.sqrt(np.mean(refined['error'] ** 2)):.4f} vs direct {np.sqrt(np.mean(direct['error'] ** 2)):.4f}"
    )
    assert 0.01 <= share <= 0.12
    # no σ grows (the tool shots only add information); the two are propagated through the
    # nonlinear map from joint points to parameters at different points (the refined and the
    # direct solution), which moves a σ the shots do not inform by ~1e-6 of itself
    assert (refined["std"].to_numpy() <= direct["std"].to_numpy() * (1 + 1e-5)).all()
    assert np.sqrt(np.mean(refined["error"] ** 2)) < np.sqrt(np.mean(direct["error"] ** 2))


def test_parameter_table_says_what_was_identified_and_how(fixture_result: Simulated) -> None:
    t = fixture_result.ident.parameters.set_index("parameter")
    assert len(t) == 37 and t.loc["b_q1", "group"] == 6 and t.loc["b_q1", "unit"] == "mm"
    for name in FREE:
        assert t.loc[name, "std"] > 0 and t.loc[name, "method"].startswith("end-effector fit (tool/ee1: ")
    for name in CONVENTION:
        assert np.isnan(t.loc[name, "std"]) and t.loc[name, "identified"] == t.loc[name, "nominal"]
        assert "not observable from the tool SMR" in t.loc[name, "method"]
    direct = t[t["group"] <= 4]
    assert direct["method"].str.startswith("refined by the end-effector fit").all()
    assert fixture_result.ident.calibrated["b_q1"] == pytest.approx(0.076, abs=0.01)


def test_identifiability_finds_the_four_null_directions(fixture_result: Simulated) -> None:
    fit = fixture_result.ident.end_effector
    assert fit is not None
    table = fit.identifiability_table()
    full = table[table["problem"] == "all groups 5-6"]
    null = full[full["status"] == "null"]
    assert len(full) == 11 and len(null) == 4
    assert sorted(null["direction"]) == sorted(["+1 d_e1", "+1 d_e2", "−1 d_f1 −1 d_f2 +1 dq1", "+1 d_fw −1 smr_x"])
    reduced = table[table["problem"] == "after the convention"]
    assert len(reduced) == 7 and (reduced["status"] == "observable").all()
    assert 1.0 < reduced["condition"].iloc[0] < 1e3


@pytest.mark.slow
def test_without_tool_sessions_groups_1_to_4_are_todays(campaigns_dir: str) -> None:
    """An old-format campaign (no tool/, no reference shots, no q1_backlash in its model) gives
    exactly the direct values of the same campaign measured with the new sessions, and groups
    5 and 6 stay nominal with the reason."""
    old = old_format_seed(SEEDS[0], campaigns_dir)
    new = simulated_seed(SEEDS[0], campaigns_dir)
    assert old.ident.end_effector is None
    assert "b_q1" in old.campaign.nominal.values and old.campaign.nominal["b_q1"] == 0.0
    a, b = old.errors(), new.direct_errors()
    np.testing.assert_allclose(a["identified"].to_numpy(), b["identified"].to_numpy(), rtol=0, atol=1e-9)
    t = old.ident.parameters
    rest = t[t["group"] >= 5]
    assert (rest["identified"] == rest["nominal"]).all() and rest["std"].isna().all()
    assert (
        rest["method"] == "nominal: the campaign has no tool/ session, which the end-effector "
        "identification of groups 5 and 6 needs"
    ).all()


# --------------------------------------------------------------------------------------
# Sessions that cannot determine the tool group stop with a message, not with numbers
# --------------------------------------------------------------------------------------


def _with_tool_program(sim: Simulated, dest: Path, q: np.ndarray) -> Simulated:
    """A copy of ``sim``'s campaign whose tool/ee1 is the program ``q`` run on the true robot."""
    shutil.copytree(sim.campaign.root, dest)
    for f in (dest / "tool").iterdir():
        f.unlink()
    program = pd.DataFrame(q, columns=list(JOINTS))
    program.insert(0, "pose", np.arange(1, len(q) + 1))
    seed = int(sim.campaign.root.name.removeprefix("seed"))
    write_session(
        dest,
        simulate_program(
            make_scenario(sim.truth, seed), program, "tool/ee1", start=START, q1_start=sim.truth.home["q1"]
        ),
    )
    return Simulated(sim.truth, read_campaign(dest), sim.ident)


def _tool_q(sim: Simulated, seed: int = 1, **kwargs: object) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return tool_program(sim.truth, sim.campaign.nominal, sim.campaign.iso["centre"], rng, **kwargs).q  # type: ignore


def _identify(sim: Simulated):
    c = sim.campaign
    return identify(c.sessions, c.config, c.nominal, c.smr_radius)


@pytest.mark.slow
def test_one_orientation_fails_with_the_message(campaigns_dir: str, tmp_path: Path) -> None:
    sim = simulated_seed(SEEDS[1], campaigns_dir)
    q = _tool_q(sim, gamma=(180.0, 180.0), wiggle=0.0)
    bad = _with_tool_program(sim, tmp_path / "one-orientation", q)
    with pytest.raises(EndEffectorError) as err:
        _identify(bad)
    message = str(err.value)
    # commanded at one γ; the model that computes γ is not the one that commanded it
    assert re.match(
        r"the tool sessions cannot determine groups 5 and 6:\ntool/ee1: the wrist roll γ spans only "
        r"[0-4]\.\d° \(needs ≥ 20°, the reference design 140°–220°\): with one orientation the SMR "
        r"offset, dq6 and d_f1 cannot be told apart$",
        message,
    ), message


@pytest.mark.slow
def test_one_sided_q1_fails_with_the_message(campaigns_dir: str, tmp_path: Path) -> None:
    sim = simulated_seed(SEEDS[1], campaigns_dir)
    q = _tool_q(sim)
    q = q[np.argsort(q[:, 0])]  # visited in increasing q1: every move but the first is +x
    s = backlash_direction(q[:, 0], sim.truth.home["q1"])
    assert (s < 0).sum() <= 1
    bad = _with_tool_program(sim, tmp_path / "one-side", q)
    with pytest.raises(
        EndEffectorError,
        match=r"tool/ee1: q1 is approached from one side only \(79 pose\(s\) after "
        r"a move in \+x, 1 after a move in −x\): the guide's backlash b_q1 "
        r"cannot be told from d_f1",
    ):
        _identify(bad)


@pytest.mark.slow
def test_too_few_poses_fail_with_the_message(campaigns_dir: str, tmp_path: Path) -> None:
    sim = simulated_seed(SEEDS[1], campaigns_dir)
    bad = _with_tool_program(sim, tmp_path / "few", _tool_q(sim, n=8))
    with pytest.raises(EndEffectorError, match=r"tool/ee1: 8 tool pose\(s\); the end-effector fit needs at least 12"):
        _identify(bad)


@pytest.mark.slow
def test_a_beam_break_is_left_out_and_named(campaigns_dir: str, tmp_path: Path) -> None:
    """One shot 2 mm off: listed as an outlier, and the fit is as good as without it."""
    sim = simulated_seed(SEEDS[2], campaigns_dir)
    dest = tmp_path / "beam-break"
    shutil.copytree(sim.campaign.root, dest)
    path = dest / "tool" / "ee1.tracker.csv"
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("17,"))
    fields = lines[k].split(",")
    fields[3] = f"{float(fields[3]) + 2.0:.4f}"
    lines[k] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    broken = Simulated(sim.truth, read_campaign(dest), sim.ident)
    fit = _identify(broken).end_effector
    assert fit is not None
    out = fit.residuals[fit.residuals["outlier"]]
    assert out[["session", "pose", "line"]].values.tolist() == [["tool/ee1", 17, k + 1]]
    assert out["r"].iloc[0] == pytest.approx(2.0, abs=0.05)
    clean = sim.ident.end_effector
    assert clean is not None
    for name in FREE:
        assert abs(fit.values[name] - clean.values[name]) < 0.5 * clean.std[name] + 1e-4, name
