"""The simulator's end-effector session, the guide's backlash and the reference shots.

Everything is checked on the simulator's own SessionData and CSV text, noise-free where exact
values are asserted (``noise_free``: no tracker, encoder or q1 jitter; the backlash stays).
"""

from __future__ import annotations

import hashlib
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.backlash import backlash_direction, with_backlash
from calib.iso.program import iso_program
from calib.kinematics import forward, to_world
from calib.model import Model
from calib.params import names_in_group
from calib.plan.programs import REFERENCE_REPEATS, TOOL_HALF_BOX, five_bar_margin_ok, tool_program
from calib.rotations import apply
from calib.simulate import make_scenario, noise_free, random_truth, simulate_campaign, simulate_program
from calib.simulate.__main__ import fixture_truth
from calib.simulate.robot import execute
from calib.simulate.sessions import program_q1_start, simulate_tool_session
from calib.simulate.writer import format_table, write_campaign
from tests.support.paths import NOMINAL_PATH

SEED = 7
WORLD = ["PW1", "PW1", "PW2", "PW2", "PW3", "PW3"]


@pytest.fixture(scope="module")
def truth(nominal: Model) -> Model:
    return random_truth(nominal, np.random.default_rng(SEED))


@pytest.fixture(scope="module")
def quiet(truth: Model, nominal: Model):
    """A noise-free scenario, its tool poses (drawn as the session draws them) and the session."""
    sc = noise_free(truth, SEED)
    poses = tool_program(truth, nominal, sc.iso["centre"], sc.rng("tool/ee1"))
    return sc, poses, simulate_tool_session(sc, nominal, "tool/ee1")


def _pose_rows(tracker: pd.DataFrame) -> pd.DataFrame:
    return tracker[tracker["pose"].notna()].reset_index(drop=True)


def _wrist_angles(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(α, β) in deg of R = Rx(γ) Ry(β) Rz(α): its first row is [cos β cos α, −cos β sin α, sin β]."""
    return np.degrees(np.arctan2(-R[:, 0, 1], R[:, 0, 0])), np.degrees(np.arcsin(R[:, 0, 2]))


def test_noise_free_scenario(truth: Model) -> None:
    sc = noise_free(truth, SEED, reference_shots=False)
    assert (sc.noise.range_a, sc.noise.range_b, sc.noise.trans_a, sc.noise.trans_b) == (0, 0, 0, 0)
    assert sc.encoder_std == 0 and sc.q1_std == 0 and not sc.reference_shots
    assert sc.truth["b_q1"] == truth["b_q1"] > 0
    # the same set-up as the noisy scenario of the seed
    assert np.array_equal(sc.T_L_W, make_scenario(truth, SEED).T_L_W)


def test_tool_session_poses(quiet, truth: Model, nominal: Model) -> None:
    sc, poses, session = quiet
    q = poses.q
    assert q.shape == (80, 6)
    assert session.key == "tool/ee1" and session.robot is not None
    assert session.robot["pose"].tolist() == list(range(1, 81))
    assert np.array_equal(session.robot[["q1", "q2", "q3", "q4", "q5", "q6"]].to_numpy(), q)
    shots = _pose_rows(session.tracker)
    assert shots["pose"].tolist() == list(range(1, 81)) and set(shots["target"]) == {"SMR_TOOL"}

    # the shots are exactly the truth's SMR at the carriage's q1 (from home), in Φ_L
    q_true = with_backlash(truth, q, nominal.home["q1"])
    expected_L = apply(sc.T_L_W, to_world(truth, forward(truth, q_true).p_S))
    np.testing.assert_allclose(shots[["x", "y", "z"]].to_numpy(), expected_L, rtol=0, atol=1e-9)
    assert (shots["sigma"] == 0).all()

    # the targets fill the box around the ISO centre
    centre, box = np.asarray(sc.iso["centre"]), np.asarray(TOOL_HALF_BOX)
    rel = (poses.target_W - centre) / box
    assert np.abs(rel).max() <= 1.0
    assert (rel.min(axis=0) < -0.8).all() and (rel.max(axis=0) > 0.8).all()
    # the ±3° wiggle takes the true SMR up to about a decimetre off its target (mostly along y)
    p_W = to_world(truth, forward(truth, q_true).p_S)
    assert 20.0 < np.linalg.norm(p_W - poses.target_W, axis=1).max() < 150.0
    assert np.ptp(p_W[:, 0]) > 350.0

    # γ spread over 140°–220°; the wiggle tilts the wrist (α, β ≠ 0) by a few degrees
    assert 140.0 <= poses.gamma.min() < 150.0 and 210.0 < poses.gamma.max() <= 220.0
    alpha, beta = _wrist_angles(forward(truth, q).R_0w)
    assert np.abs(alpha).max() > 5.0 and np.abs(beta).max() > 5.0

    # q1 is approached from both sides
    s = backlash_direction(q[:, 0], nominal.home["q1"])
    assert (s > 0).sum() >= 20 and (s < 0).sum() >= 20
    assert np.ptp(q[:, 0]) > 300.0


def test_tool_poses_are_assemblable_with_margin(quiet, truth: Model, nominal: Model) -> None:
    _, poses, _ = quiet
    assert five_bar_margin_ok(truth, poses.q).all() and five_bar_margin_ok(nominal, poses.q).all()
    # the margin check does reject: here |B−D| lies within 150–350 mm of [0, 1040] mm
    assert not five_bar_margin_ok(nominal, poses.q, margin=0.4).any()
    # legs l_12 = l_14 = 300 mm: |B1D1| = 492, 583, 622 mm at q3 = −30°, −10°, 0° (q2 = −90°)
    short = nominal.replace(l_12=300.0, l_14=300.0)
    q = np.tile(nominal.home_vector(), (3, 1))
    q[:, 1], q[:, 2] = -90.0, [-30.0, -10.0, 0.0]
    assert five_bar_margin_ok(short, q).tolist() == [True, False, False]  # fine, within 5 %, apart


def test_backlash_applied_is_minus_half_b_per_pose(quiet, truth: Model, nominal: Model) -> None:
    sc, poses, _ = quiet
    run = execute(sc, poses.q, np.random.default_rng(0), nominal.home["q1"])
    s = backlash_direction(poses.q[:, 0], nominal.home["q1"])
    np.testing.assert_allclose(run.q_true[:, 0] - poses.q[:, 0], -0.5 * truth["b_q1"] * s, rtol=0, atol=1e-12)
    assert np.array_equal(run.q_true[:, 1:], poses.q[:, 1:])
    # a truth without backlash reaches the command
    flat = execute(noise_free(truth.replace(b_q1=0.0), SEED), poses.q, np.random.default_rng(0), 0.0)
    assert np.array_equal(flat.q_true, poses.q)


def test_iso_program_starts_at_p1(truth: Model, nominal: Model) -> None:
    """An ISO path's first move is P1 → P9, whatever home is: the start is P1's commanded q1."""
    sc = noise_free(truth, SEED, reference_shots=False)
    # P1 at q1 = 200, P9 at q1 = 80: from P1 the first move is down (from home it would be up)
    program = iso_program(nominal, {**sc.iso, "centre": [215.0, -3.7, 106.6], "cycles": 2})
    assert program["point"].iloc[0] == "P9" and program["point"].iloc[1] == "P1"
    start = program_q1_start(program, nominal.home["q1"])
    assert start == pytest.approx(200.0, abs=1e-6) and program["q1"].iloc[0] == pytest.approx(80.0, abs=1e-6)
    assert program_q1_start(program.drop(columns="point"), 0.0) == 0.0

    session = simulate_program(sc, program, "iso/nominal/s01")
    q = np.round(program[["q1", "q2", "q3", "q4", "q5", "q6"]].to_numpy(), 6)  # the controller runs its log
    assert backlash_direction(q[:, 0], start)[0] == -1.0
    expected = apply(sc.T_L_W, to_world(truth, forward(truth, with_backlash(truth, q, start)).p_S))
    got = session.tracker[["x", "y", "z"]].to_numpy()
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    # from home instead, pose 1 would sit b_q1 further along x_0
    from_home = simulate_program(sc, program, "iso/nominal/s01", q1_start=nominal.home["q1"])
    shift = from_home.tracker[["x", "y", "z"]].to_numpy() - got
    assert np.linalg.norm(shift[0]) == pytest.approx(truth["b_q1"], rel=1e-6)
    assert np.allclose(shift[1:], 0.0, atol=1e-9)


def test_reference_shots_open_and_close_every_session_but_world_nests(truth: Model, nominal: Model) -> None:
    sc = noise_free(truth, SEED)
    sessions = simulate_campaign(sc, nominal, iso_sessions=1)
    nests_L = apply(sc.T_L_W, np.stack([sc.world_nests[n] for n in WORLD]))
    assert REFERENCE_REPEATS == 2
    for session in sessions:
        t = session.tracker
        times = pd.to_datetime(t["time"])
        assert (times.diff().iloc[1:] == pd.Timedelta(seconds=4)).all(), session.key
        if session.key == "world/nests":
            assert t["pose"].notna().all() and t["pose"].dtype == np.int64
            continue
        ref = t["pose"].isna().to_numpy()
        assert ref.sum() == 12 and ref[:6].all() and ref[-6:].all() and not ref[6:-6].any(), session.key
        assert t["target"][ref].tolist() == WORLD + WORLD
        np.testing.assert_allclose(
            t.loc[ref, ["x", "y", "z"]].to_numpy(), np.vstack([nests_L, nests_L]), rtol=0, atol=1e-9
        )
        # the written export leaves the pose cell empty
        lines = format_table(t).splitlines()
        assert sum(line.startswith(",PW") for line in lines) == 12 and lines[1].startswith(",PW1,")
    assert [s.key for s in sessions if s.key.startswith("tool/")] == ["tool/ee1"]


def test_reference_shots_change_no_other_shot(truth: Model, nominal: Model) -> None:
    with_ref = simulate_campaign(make_scenario(truth, SEED), nominal, iso_sessions=0)
    without = simulate_campaign(make_scenario(truth, SEED, reference_shots=False), nominal, iso_sessions=0)
    assert [s.key for s in with_ref] == [s.key for s in without]
    for a, b in zip(with_ref, without):
        assert b.tracker["pose"].dtype == np.int64 and b.tracker["pose"].notna().all()
        rows = _pose_rows(a.tracker).astype({"pose": "int64"})
        pd.testing.assert_frame_equal(rows.drop(columns="time"), b.tracker.drop(columns="time"))
        # the session's own shots come after the six opening reference shots
        offset = 0 if a.key == "world/nests" else 24
        assert (pd.to_datetime(rows["time"]) - pd.to_datetime(b.tracker["time"])).eq(pd.Timedelta(seconds=offset)).all()


def test_tool_sessions_have_their_own_streams(truth: Model, nominal: Model) -> None:
    sc = make_scenario(truth, SEED)
    one = {s.key: s for s in simulate_campaign(sc, nominal, iso_sessions=0)}
    two = {s.key: s for s in simulate_campaign(sc, nominal, iso_sessions=0, tool_sessions=2)}
    none = [s.key for s in simulate_campaign(sc, nominal, iso_sessions=0, tool_sessions=0)]
    assert "tool/ee2" not in one and not any(k.startswith("tool/") for k in none)
    assert len(two) == len(one) + 1 == len(none) + 2
    pd.testing.assert_frame_equal(one["tool/ee1"].robot, two["tool/ee1"].robot)
    pd.testing.assert_frame_equal(one["tool/ee1"].tracker, two["tool/ee1"].tracker)
    assert not np.array_equal(two["tool/ee1"].robot.to_numpy(), two["tool/ee2"].robot.to_numpy())
    assert len(two["tool/ee2"].robot) == 80


def test_random_truth_draws_the_backlash(nominal: Model) -> None:
    truths = [random_truth(nominal, np.random.default_rng(seed)) for seed in range(20)]
    b = np.array([t["b_q1"] for t in truths])
    assert ((0.02 <= b) & (b <= 0.12)).all() and len(set(b.tolist())) == 20
    assert b.min() < 0.04 and b.max() > 0.10
    t = truths[0]
    tool = [n for n in names_in_group(5) if n != "dq1"]
    assert all(t[n] != nominal[n] for n in tool) and t["dq1"] == nominal["dq1"]
    assert max(abs(t[n] - nominal[n]) for n in tool) <= 0.3
    assert random_truth(nominal, np.random.default_rng(3)) == random_truth(nominal, np.random.default_rng(3))
    with pytest.raises(ValueError, match="backlash range"):
        random_truth(nominal, np.random.default_rng(0), backlash=(-0.01, 0.1))


def test_fixture_truth_has_the_manufacturers_backlash(nominal: Model) -> None:
    assert fixture_truth(nominal)["b_q1"] == 0.076


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_campaign_written_twice_is_byte_identical(tmp_path: Path, truth: Model, nominal: Model) -> None:
    for name in ("a", "b"):
        sc = make_scenario(truth, SEED)
        write_campaign(tmp_path / name, sc, simulate_campaign(sc, nominal), NOMINAL_PATH, "x")
    a = _digest(tmp_path / "a")
    assert a == _digest(tmp_path / "b")
    assert {"tool/ee1.tracker.csv", "tool/ee1.robot.csv", "iso/nominal/s01.tracker.csv"} <= set(a)
    text = (tmp_path / "a/tool/ee1.tracker.csv").read_text()
    assert text.count("\n,PW") == 12 and "<NA>" not in text and "nan" not in text
    first = datetime.fromisoformat(text.splitlines()[5].split(",")[5])
    assert first.minute == 0 and first.second == 0


@pytest.mark.parametrize("half_x", [220.0, 290.0])
def test_the_tool_session_fills_the_box_it_is_given(truth: Model, nominal: Model, half_x: float) -> None:
    # the reference design's ±220 mm, and one over the guide's travel (the carriage's map then
    # reaches the targets beyond the ISO box, docs/METHOD.md "Beyond the tool poses' travel")
    box = (half_x, 90.0, 70.0)
    sc = noise_free(truth, SEED, tool_half_box=None if half_x == TOOL_HALF_BOX[0] else box)
    session = simulate_tool_session(sc, nominal, "tool/ee1")
    q1 = session.robot["q1"].to_numpy()
    expected = tool_program(truth, nominal, sc.iso["centre"], sc.rng("tool/ee1"), half_box=box).q[:, 0]
    np.testing.assert_array_equal(q1, expected)
    assert half_x - 15.0 < max(-q1.min(), q1.max()) <= half_x + 15.0
