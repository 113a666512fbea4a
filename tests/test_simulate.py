"""The campaign simulator: determinism, the fixture, the noise model, backlash, no truth leak, the CLI."""

from __future__ import annotations

import filecmp
import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.iso.program import iso_program
from calib.kinematics import forward
from calib.model import load_model
from calib.plan.programs import link_program, sweep_program
from calib.simulate import make_scenario, noise_free, random_truth, simulate_campaign
from calib.simulate.__main__ import FIXTURE_SEED
from calib.simulate.__main__ import main as simulate_main
from calib.simulate.robot import execute
from calib.simulate.scenario import TrackerNoise
from calib.simulate.sessions import SessionData, shoot
from calib.simulate.writer import format_table, write_campaign
from tests.support.paths import FIXTURE, FIXTURE_TRUTH, NOMINAL_PATH


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


#: files that depend on the identification: the after-calibration run is the program computed
#: from the identified model, which another CPU's rounding moves by ~1e-9, enough to flip a
#: last digit here and there; they are compared to a few units of their last decimal instead
_IDENTIFIED = "iso/calibrated/"
#: last decimal written: controller joints 1e-6 deg, tracker coordinates 1e-4 mm
_LAST_DIGIT = {".robot.csv": 1e-6, ".tracker.csv": 1e-4}


def _numbers_close(a: Path, b: Path, unit: float) -> None:
    lines_a, lines_b = a.read_text().splitlines(), b.read_text().splitlines()
    assert len(lines_a) == len(lines_b), a.name
    for k, (la, lb) in enumerate(zip(lines_a, lines_b), start=1):
        if la == lb:
            continue
        for fa, fb in zip(la.split(","), lb.split(","), strict=True):
            if fa != fb:
                assert abs(float(fa) - float(fb)) <= 3 * unit, f"{a.name} line {k}: {fa} != {fb}"


@pytest.mark.slow
def test_fixture_regenerates_byte_for_byte(tmp_path: Path) -> None:
    out, truth = tmp_path / "fixture", tmp_path / "truth.yaml"
    assert simulate_main(["fixture", "--out", str(out), "--truth-out", str(truth)]) == 0
    got, want = _digest(out), _digest(FIXTURE)
    assert sorted(got) == sorted(want)
    stale = "raw/fixture is stale: run python -m calib.simulate fixture"
    assert {k: v for k, v in got.items() if not k.startswith(_IDENTIFIED)} == {
        k: v for k, v in want.items() if not k.startswith(_IDENTIFIED)
    }, stale
    for name in (k for k in want if k.startswith(_IDENTIFIED)):
        unit = next(u for suffix, u in _LAST_DIGIT.items() if name.endswith(suffix))
        _numbers_close(out / name, FIXTURE / name, unit)
    assert filecmp.cmp(truth, FIXTURE_TRUTH, shallow=False)


def test_same_seed_same_campaign_other_seed_other_noise(tmp_path: Path, nominal) -> None:
    truth = load_model(FIXTURE_TRUTH)
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        sc = make_scenario(truth, seed)
        write_campaign(tmp_path / name, sc, simulate_campaign(sc, nominal, iso_sessions=0), NOMINAL_PATH, "x")
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    assert _digest(tmp_path / "a")["world/nests.tracker.csv"] != _digest(tmp_path / "c")["world/nests.tracker.csv"]


def test_truth_never_enters_the_campaign_folder() -> None:
    truth_text = FIXTURE_TRUTH.read_text()
    for path in FIXTURE.rglob("*"):
        if path.is_file():
            text = path.read_text()
            assert "l_12" not in text and "518.605" not in text and truth_text not in text
    assert load_model(FIXTURE / "nominal.yaml") == load_model(NOMINAL_PATH)


def test_tracker_noise_is_anisotropic_in_spherical_coordinates(nominal) -> None:
    sc = make_scenario(nominal, 9, noise=TrackerNoise())
    p_W = np.tile([[100.0, 50.0, 200.0]], (20000, 1))
    p_L, sigma = shoot(sc, p_W, np.random.default_rng(1))
    true_L = sc.T_L_W[:3, :3] @ p_W[0] + sc.T_L_W[:3, 3]
    d = np.linalg.norm(true_L)
    r = true_L / d
    dev = p_L - true_L
    radial = dev @ r
    transverse = dev - np.outer(radial, r)
    assert 2000 < d < 4500
    assert radial.std() == pytest.approx(0.004 + 0.2e-6 * d, rel=0.03)
    assert np.sqrt((transverse**2).sum(1).mean() / 2) == pytest.approx(0.005 + 1.25e-6 * d, rel=0.03)
    assert np.allclose(sigma, sigma[0])


@pytest.mark.parametrize(
    "q1, start, expected",
    [
        ([0, 10, 20, 20, 20], 0.0, [-1, -1, -1, -1, -1]),  # moving +x: lags behind by half the backlash
        ([0, -10, -10, 5, 5], 0.0, [-1, 1, 1, -1, -1]),  # the lag follows the last motion
        ([5, 5, 5], 5.0, [-1, -1, -1]),  # q1 never moves: the homing direction (+x)
        ([5, 5, 5], 10.0, [1, 1, 1]),  # the first move is from the start, here downwards
    ],
)
def test_execute_applies_the_truths_backlash(nominal, q1: list[float], start: float, expected: list[float]) -> None:
    """q_true − q_cmd = −s·b_q1/2 on q1 and nothing else, noise-free."""
    truth = nominal.replace(b_q1=0.076)
    q = np.tile(nominal.home_vector(), (len(q1), 1))
    q[:, 0] = q1
    run = execute(noise_free(truth, 1), q, np.random.default_rng(0), start)
    assert (run.q_true - q)[:, 0].tolist() == pytest.approx([0.038 * e for e in expected], abs=1e-12)
    assert (run.q_true[:, 1:] == q[:, 1:]).all()


def _joined(session: SessionData) -> pd.DataFrame:
    """The shots at robot poses joined to the controller log (reference shots left out)."""
    shots = session.tracker[session.tracker["pose"].notna()].astype({"pose": "int64"})
    return shots if session.robot is None else shots.merge(session.robot, on="pose")


def test_reference_design(nominal) -> None:
    sc = make_scenario(load_model(FIXTURE_TRUTH), FIXTURE_SEED)
    s = {x.key: _joined(x) for x in simulate_campaign(sc, nominal)}
    assert list(s) == [
        "world/nests",
        "world/plate",
        "world/origin",
        "world/guide",
        "joints/m1_q2",
        "joints/m1_q3",
        "links/m1",
        "joints/m2_q4",
        "joints/m2_q5",
        "links/m2",
        "tool/ee1",
        "iso/nominal/s01",
    ]
    assert s["world/nests"].groupby("target").size().to_dict() == {"PW1": 5, "PW2": 5, "PW3": 5}
    assert 12 <= len(s["world/plate"]) <= 20 and len(s["world/origin"]) == 5
    guide = s["world/guide"].sort_values("pose")
    assert len(guide) == 25 and np.all(np.diff(guide["q1"]) > 0) and np.ptp(guide["q1"]) == 600
    sweep = s["joints/m2_q4"].drop_duplicates("pose").sort_values("pose")
    assert np.allclose(np.diff(sweep["q4"]), 2.0) and np.ptp(sweep["q4"]) == pytest.approx(130)
    assert (sweep[["q1", "q2", "q3", "q5", "q6"]].to_numpy() == np.array(nominal.home_vector())[[0, 1, 2, 4, 5]]).all()
    assert set(s["joints/m2_q4"]["target"]) == {"N1", "N2", "N3", "N8", "N9", "N10"}
    assert set(s["joints/m2_q5"]["target"]) == {"N4", "N5", "N6", "N7"}
    link = s["links/m1"].drop_duplicates("pose")
    assert len(link) == 51 and s["links/m1"].groupby("pose").size().eq(10).all()
    # q_a and q_c move mostly in opposite directions, about ±55°
    da, dc = link["q2"] - nominal.home["q2"], link["q3"] - nominal.home["q3"]
    assert np.corrcoef(da, dc)[0, 1] < -0.8 and 50 < da.abs().max() < 60
    assert len(s["tool/ee1"]) == 80 and set(s["tool/ee1"]["target"]) == {"SMR_TOOL"}
    assert len(s["iso/nominal/s01"]) == 480


def test_sweeps_stay_assemblable_and_above_the_plate(nominal) -> None:
    truth = load_model(FIXTURE_TRUTH)
    for mech, joint in (("m1", "q2"), ("m1", "q3"), ("m2", "q4"), ("m2", "q5")):
        kin = forward(truth, sweep_program(truth, mech, joint))
        assert min(p[:, 2].min() for p in kin.points.values()) > 0
    kin = forward(truth, link_program(np.array(truth.home_vector()), "m1"))
    assert np.isfinite(kin.points["E1"]).all()


def test_cli_runs_any_controller_program(tmp_path: Path, nominal) -> None:
    """`run` executes a program on the true robot: the same shots as simulate_program."""
    from calib.simulate import simulate_program

    program = tmp_path / "program.csv"
    program.write_text(format_table(iso_program(nominal, make_scenario(nominal, 0).iso)))
    args = [
        "run",
        "--truth",
        str(FIXTURE_TRUTH),
        "--seed",
        "2026",
        "--program",
        str(program),
        "--campaign",
        str(tmp_path / "c"),
        "--session",
        "iso/nominal/s01",
    ]
    assert simulate_main(args) == 0
    written = (tmp_path / "c/iso/nominal/s01.tracker.csv").read_text()
    sc = make_scenario(load_model(FIXTURE_TRUTH), 2026)
    direct = simulate_program(sc, pd.read_csv(program), "iso/nominal/s01")
    assert format_table(direct.tracker) in written
    assert (tmp_path / "c/iso/nominal/s01.robot.csv").read_text() == program.read_text()
    # the campaign's ISO session runs the same log on the same stream: the same shots (another clock)
    in_campaign = simulate_campaign(sc, nominal)[-1]
    assert in_campaign.key == "iso/nominal/s01"
    pd.testing.assert_frame_equal(
        in_campaign.tracker.drop(columns="time"), direct.tracker.drop(columns="time"), atol=1e-9, rtol=0
    )


def _sessions_in(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)).removesuffix(".tracker.csv") for p in folder.rglob("*.tracker.csv"))


def test_cli_campaign_writes_every_session(tmp_path: Path) -> None:
    out = tmp_path / "c"
    assert simulate_main(["campaign", "--truth", str(FIXTURE_TRUTH), "--seed", "5", "--out", str(out)]) == 0
    keys = _sessions_in(out)
    assert len(keys) == 12 and "tool/ee1" in keys and "iso/nominal/s01" in keys
    assert (out / "tool/ee1.robot.csv").read_text().count("\n") == 81
    assert (out / "links/m1.tracker.csv").read_text().count("\n,PW") == 12
    assert sorted(p.name for p in out.iterdir()) == [
        "campaign.yaml",
        "iso",
        "joints",
        "links",
        "nominal.yaml",
        "tool",
        "world",
    ]


def test_cli_campaign_old_format_and_more_tool_sessions(tmp_path: Path) -> None:
    base = ["campaign", "--truth", str(FIXTURE_TRUTH), "--seed", "5", "--iso-sessions", "0"]
    assert simulate_main([*base, "--out", str(tmp_path / "old"), "--tool-sessions", "0", "--no-reference-shots"]) == 0
    assert simulate_main([*base, "--out", str(tmp_path / "two"), "--tool-sessions", "2"]) == 0
    old, two = _sessions_in(tmp_path / "old"), _sessions_in(tmp_path / "two")
    assert len(old) == 10 and not any(k.startswith("tool/") for k in old)
    assert not any("\n," in p.read_text() for p in (tmp_path / "old").rglob("*.tracker.csv"))
    assert [k for k in two if k.startswith("tool/")] == ["tool/ee1", "tool/ee2"]
    assert (tmp_path / "two/tool/ee1.robot.csv").read_text() != (tmp_path / "two/tool/ee2.robot.csv").read_text()


def test_cli_truth_draws_the_backlash(tmp_path: Path, nominal) -> None:
    for seed in (1, 2):
        assert simulate_main(["truth", "--seed", str(seed), "--out", str(tmp_path / f"t{seed}.yaml")]) == 0
    t1, t2 = load_model(tmp_path / "t1.yaml"), load_model(tmp_path / "t2.yaml")
    assert "q1_backlash" in (tmp_path / "t1.yaml").read_text()
    assert 0.02 <= t1["b_q1"] <= 0.12 and 0.02 <= t2["b_q1"] <= 0.12 and t1["b_q1"] != t2["b_q1"]
    assert t1 == random_truth(nominal, np.random.default_rng(1))
