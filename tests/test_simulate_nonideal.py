"""The simulator's errors outside the geometric model (calib.simulate.nonideal).

Exact values are asserted noise-free (``noise_free``: no tracker, encoder or q1 jitter), against
references computed here from the planted coefficients, not with the module's own functions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from conftest import FIXTURE_TRUTH
from scipy.spatial.transform import Rotation

from calib.backlash import with_backlash
from calib.iso.program import iso_program
from calib.kinematics import angle_of, base_joints, forward, to_base, to_world
from calib.model import Model, load_model
from calib.plan.programs import five_bar_margin_ok
from calib.rotations import apply, invert
from calib.simulate import (
    OutsideModel,
    make_scenario,
    noise_free,
    random_outside_model,
    random_truth,
    simulate_campaign,
    simulate_program,
    true_smr_positions,
)
from calib.simulate.__main__ import main as simulate_main
from calib.simulate.nonideal import (
    Cyclic,
    Profile,
    carriage_transform,
    cyclic_error,
    from_dict,
    load_outside_model,
    outside_for_level,
    profile,
    save_outside_model,
    to_dict,
)
from calib.simulate.robot import execute, nest_position
from calib.simulate.sessions import SessionData
from calib.simulate.writer import format_table

SEED = 11
#: the guide session's SMR on the carriage, set so that the lever arms are round numbers (Φ_0, mm)
BASE_SMR = np.array([-150.0, -250.0, 60.0])


@pytest.fixture(scope="module")
def truth(nominal: Model) -> Model:
    return random_truth(nominal, np.random.default_rng(SEED))


def _p3(u: np.ndarray) -> np.ndarray:
    return 0.5 * (5.0 * u**3 - 3.0 * u)


def _shots_0(sc, session: SessionData) -> pd.DataFrame:
    """The session's shots at robot poses, in Φ_0 (a noise-free tracker without bumps)."""
    t = session.tracker[session.tracker["pose"].notna()].reset_index(drop=True)
    p_W = apply(invert(sc.station(session.key)), t[["x", "y", "z"]].to_numpy())
    return t.assign(**dict(zip(("x", "y", "z"), to_base(sc.truth, p_W).T)))


def _sessions(sc, nominal: Model, **kw) -> dict[str, SessionData]:
    return {s.key: s for s in simulate_campaign(sc, nominal, **kw)}


# -- the functional forms ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "p, x, expected",
    [
        (Profile(bow=0.03), [0.0, 150.0, -300.0], [0.0, 0.0075, 0.03]),
        # P3(0.5) = (0.625 − 1.5)/2 = −0.4375, P3(−1) = −1
        (Profile(s_curve=0.02), [0.0, 150.0, -300.0], [0.0, -0.00875, -0.02]),
        # λ = 600 mm: ω = π, trend m = 3/π; f = 0.01 (sin πu − 3u/π)
        (Profile(wave=0.01, wavelength=600.0), [0.0, 150.0, 300.0], [0.0, 0.01 * (1 - 1.5 / np.pi), -0.03 / np.pi]),
        # φ = 90°: cos φ = 0, no trend; f = 0.01 (cos πu − 1)
        (Profile(wave=0.01, wavelength=600.0, phase=90.0), [0.0, 150.0, -300.0], [0.0, -0.01, -0.02]),
    ],
)
def test_profile_terms(p: Profile, x: list[float], expected: list[float]) -> None:
    np.testing.assert_allclose(profile(p, x), expected, rtol=0, atol=1e-15)


def test_every_drawn_profile_is_zero_at_home_without_trend() -> None:
    """f(0) = 0 and ∫ u f(u) du = 0 over [−1, 1] (Gauss–Legendre, 60 nodes) for drawn robots."""
    u, w = np.polynomial.legendre.leggauss(60)
    for seed in range(10):
        om = random_outside_model(np.random.default_rng(seed))
        for name in ("y", "z", "roll", "pitch", "yaw"):
            p = getattr(om, name)
            assert profile(p, [0.0])[0] == 0.0
            f = profile(p, 300.0 * u)
            assert abs(np.sum(w * u * f)) < 1e-12 * np.abs(f).max()
            # a bow plus waviness, never a lone polynomial
            assert p.bow != 0.0 and p.wave != 0.0


@pytest.mark.parametrize(
    "c, theta, expected",
    [
        # 0.002 sin(θ + 30°) + 0.001 sin(2θ)
        (Cyclic((0.002, 0.001), (30.0, 0.0)), 60.0, 0.002 + 0.001 * np.sqrt(3) / 2),
        (Cyclic((0.002, 0.001), (30.0, 0.0)), 0.0, 0.001),
        (Cyclic((0.002, 0.001), (30.0, 0.0)), -90.0, -0.001 * np.sqrt(3)),
        (Cyclic((0.0, 0.004), (0.0, 90.0)), 45.0, 0.0),  # 0.004 cos(2θ)
        (Cyclic((0.0, 0.004), (0.0, 90.0)), 180.0, 0.004),
    ],
)
def test_cyclic_error(c: Cyclic, theta: float, expected: float) -> None:
    assert cyclic_error(c, [theta])[0] == pytest.approx(expected, abs=1e-15)


# -- zero errors change nothing ---------------------------------------------------------------


@pytest.mark.parametrize("quiet", [False, True])
def test_zero_errors_give_todays_output(truth: Model, nominal: Model, quiet: bool) -> None:
    build = noise_free if quiet else make_scenario
    plain, zero = build(truth, SEED), build(truth, SEED, outside=OutsideModel.none())
    assert plain.outside is None
    a, b = simulate_campaign(plain, nominal), simulate_campaign(zero, nominal)
    assert [s.key for s in a] == [s.key for s in b]
    for x, y in zip(a, b):
        pd.testing.assert_frame_equal(x.tracker, y.tracker, check_exact=True)
        assert format_table(x.tracker) == format_table(y.tracker)
    np.testing.assert_array_equal(
        carriage_transform(OutsideModel.none(), [-300.0, 0.0, 250.0]), np.tile(np.eye(4), (3, 1, 1))
    )


# -- the guide ----------------------------------------------------------------------------------

#: planted profiles and their values as functions of u = x/300 (straightness mm, rotations deg)
GUIDE_CASES: dict[str, tuple[dict[str, Any], dict[str, Callable[[np.ndarray], np.ndarray]]]] = {
    "bow in y": (
        {"y": Profile(bow=0.025)},
        {"y": lambda u: 0.025 * u**2},
    ),
    "S and wave in z": (
        {"z": Profile(s_curve=0.02, wave=0.01, wavelength=600.0, phase=90.0)},
        {"z": lambda u: 0.02 * _p3(u) + 0.01 * (np.cos(np.pi * u) - 1.0)},
    ),
    "rotations": (
        {"roll": Profile(bow=0.002), "pitch": Profile(s_curve=-0.0015), "yaw": Profile(wave=0.001, wavelength=600.0)},
        {
            "roll": lambda u: 0.002 * u**2,
            "pitch": lambda u: -0.0015 * _p3(u),
            "yaw": lambda u: 0.001 * (np.sin(np.pi * u) - 3.0 * u / np.pi),
        },
    ),
    "all five": (
        {
            "y": Profile(bow=-0.02),
            "z": Profile(bow=0.01, s_curve=0.01),
            "roll": Profile(s_curve=0.001),
            "pitch": Profile(bow=0.0015),
            "yaw": Profile(bow=-0.002),
        },
        {
            "y": lambda u: -0.02 * u**2,
            "z": lambda u: 0.01 * u**2 + 0.01 * _p3(u),
            "roll": lambda u: 0.001 * _p3(u),
            "pitch": lambda u: 0.0015 * u**2,
            "yaw": lambda u: -0.002 * u**2,
        },
    ),
}


@pytest.mark.parametrize("case", list(GUIDE_CASES))
def test_guide_smr_deviates_by_straightness_and_lever_arm(truth: Model, nominal: Model, case: str) -> None:
    planted, values = GUIDE_CASES[case]
    sc = dataclasses.replace(noise_free(truth, SEED, outside=OutsideModel(**planted)), base_smr=BASE_SMR)
    shots = _shots_0(sc, _sessions(sc, nominal, iso_sessions=0, tool_sessions=0)["world/guide"])
    q_cmd = sc.truth.home["q1"] + np.linspace(-300.0, 300.0, 25)
    x = with_backlash(truth, np.column_stack([q_cmd, np.zeros((25, 5))]), truth.home["q1"])[:, 0]
    u = x / 300.0
    f = {name: values.get(name, lambda u: 0.0 * u)(u) for name in ("y", "z", "roll", "pitch", "yaw")}
    R = Rotation.from_euler("XYZ", np.column_stack([f["roll"], f["pitch"], f["yaw"]]), degrees=True).as_matrix()
    straight = BASE_SMR + np.column_stack([x, np.zeros((25, 2))])
    expected = straight + np.column_stack([np.zeros(25), f["y"], f["z"]]) + (R - np.eye(3)) @ BASE_SMR
    np.testing.assert_allclose(shots[["x", "y", "z"]].to_numpy(), expected, rtol=0, atol=1e-9)


#: at q1 = +300 (u = 1, no backlash): the lever arm of BASE_SMR = (−150, −250, 60) mm, to first
#: order θ × r; θ = 0.001° = 1.7453e-5 rad
LEVER_ARM_CASES = [
    ({"y": Profile(bow=0.02)}, (0.0, 0.02, 0.0)),
    ({"roll": Profile(bow=0.001)}, (0.0, -60.0 * 1.745329e-5, -250.0 * 1.745329e-5)),
    ({"pitch": Profile(bow=0.001)}, (60.0 * 1.745329e-5, 0.0, 150.0 * 1.745329e-5)),
    ({"yaw": Profile(bow=0.001)}, (250.0 * 1.745329e-5, -150.0 * 1.745329e-5, 0.0)),
]


@pytest.mark.parametrize("planted, deviation", LEVER_ARM_CASES)
def test_guide_smr_at_the_end_of_travel(
    truth: Model, nominal: Model, planted: dict[str, Any], deviation: tuple[float, float, float]
) -> None:
    sc = noise_free(truth.replace(b_q1=0.0), SEED, outside=OutsideModel(**planted))
    sc = dataclasses.replace(sc, base_smr=BASE_SMR)
    last = _shots_0(sc, _sessions(sc, nominal, iso_sessions=0, tool_sessions=0)["world/guide"]).iloc[-1]
    got = last[["x", "y", "z"]].to_numpy(dtype=float) - (BASE_SMR + np.array([300.0, 0.0, 0.0]))
    np.testing.assert_allclose(got, deviation, rtol=0, atol=1e-7)


@pytest.mark.parametrize("kappa, b_q1", [(30e-6, 0.0), (-20e-6, 0.0), (25e-6, 0.076)])
def test_scale_error_stretches_the_guide(truth: Model, nominal: Model, kappa: float, b_q1: float) -> None:
    sc = noise_free(truth.replace(b_q1=b_q1), SEED, outside=OutsideModel(q1_scale=kappa))
    shots = _shots_0(sc, _sessions(sc, nominal, iso_sessions=0, tool_sessions=0)["world/guide"])
    q_cmd = np.linspace(-300.0, 300.0, 25)
    # from home (0) down to −300 first: pose 1 lags +b/2, the rest −b/2
    lagged = q_cmd - 0.5 * b_q1 * np.where(np.arange(25) == 0, -1.0, 1.0)
    np.testing.assert_allclose(shots["x"], sc.base_smr[0] + lagged * (1.0 + kappa), rtol=0, atol=1e-9)
    np.testing.assert_allclose(shots[["y", "z"]].to_numpy(), np.tile(sc.base_smr[1:], (25, 1)), rtol=0, atol=1e-9)
    if b_q1 == 0.0:
        assert np.ptp(shots["x"]) == pytest.approx(600.0 * (1.0 + kappa), abs=1e-9)


def test_points_on_the_carriage_move_rigidly(truth: Model) -> None:
    """Away from home every point the carriage carries moves, and no distance between two of them changes."""
    tilted = OutsideModel(
        y=Profile(bow=0.03),
        z=Profile(wave=0.02),
        roll=Profile(bow=0.004),
        pitch=Profile(s_curve=0.004),
        yaw=Profile(bow=-0.004),
    )
    sc = noise_free(truth, SEED, outside=tilted)
    q = np.tile(truth.home_vector(), (3, 1))
    q[:, 0] = [-250.0, 120.0, 280.0]
    run = execute(sc, q, np.random.default_rng(0), 0.0)
    ideal = forward(truth, run.q_true)
    nests = [n.name for n in sc.nests]
    moved = {**run.kin.points, "p_S": run.p_S, **{n.name: run.nest(n) for n in sc.nests}}
    still = {**ideal.points, "p_S": ideal.p_S, **{n.name: nest_position(ideal, n) for n in sc.nests}}
    assert min(np.linalg.norm(moved[k] - still[k], axis=1).min() for k in moved) > 0.002
    for a in ("A1", "E1", "F2", "p_S"):
        for b in [*nests, "C2", "D1"]:
            d_moved = np.linalg.norm(moved[a] - moved[b], axis=1)
            np.testing.assert_allclose(d_moved, np.linalg.norm(still[a] - still[b], axis=1), rtol=0, atol=1e-9)
    # the wrist turns with the carriage, and the tool SMR stays on it
    np.testing.assert_allclose(
        run.kin.R_0w @ np.swapaxes(run.kin.R_0w, 1, 2), np.tile(np.eye(3), (3, 1, 1)), atol=1e-12
    )
    t_S = np.array([truth["smr_x"], truth["smr_y"], truth["smr_z"]])
    np.testing.assert_allclose(run.kin.p_w + run.kin.R_0w @ t_S, run.p_S, rtol=0, atol=1e-9)


# -- the revolute joints -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "mech, joint, link, about",
    [("m1", "q2", "L11", "A"), ("m1", "q3", "L13", "C"), ("m2", "q4", "L21", "A"), ("m2", "q5", "L23", "C")],
)
def test_sweep_nest_turns_by_command_offset_and_cyclic_error(
    truth: Model, nominal: Model, mech: str, joint: str, link: str, about: str
) -> None:
    a, phi = (0.003, 0.002), (40.0, 250.0)
    joints = tuple(
        Cyclic(a, phi) if q == joint else Cyclic((0.001, 0.0), (0.0, 0.0)) for q in ("q2", "q3", "q4", "q5", "q6")
    )
    sc = noise_free(truth, SEED, outside=OutsideModel(joints=joints))
    key = f"joints/{mech}_{joint}"
    session = _sessions(sc, nominal, iso_sessions=0, tool_sessions=0)[key]
    shots = _shots_0(sc, session).astype({"pose": "int64"}).merge(session.robot, on="pose")
    A, C = base_joints(truth, mech, np.zeros(1))
    centre = (A if about == "A" else C)[0]
    for spec in (n for n in sc.nests if n.link == link):
        rows = shots[shots["target"] == spec.name]
        # the nest sits atan2(t, s) ahead of the link's direction, about the joint's axis
        turned = angle_of(rows[["x", "y", "z"]].to_numpy() - centre) - np.degrees(np.arctan2(spec.t, spec.s))
        theta = np.radians(rows[joint].to_numpy() + truth[f"d{joint}"])
        planted = a[0] * np.sin(theta + np.radians(phi[0])) + a[1] * np.sin(2 * theta + np.radians(phi[1]))
        deviation = (turned - rows[joint].to_numpy() + 180.0) % 360.0 - 180.0
        np.testing.assert_allclose(deviation, truth[f"d{joint}"] + planted, rtol=0, atol=1e-9)
        assert np.ptp(planted) > 0.003  # the sweep's 130° sees the error change


# -- random robots ---------------------------------------------------------------------------------


def _peaks(om: OutsideModel) -> dict[str, float]:
    x = np.linspace(-300.0, 300.0, 12001)  # 50 μm steps
    return {n: float(np.abs(profile(getattr(om, n), x)).max()) for n in ("y", "z", "roll", "pitch", "yaw")}


#: the drawn peaks are exact on the module's 0.1 mm grid; between its points a profile may rise a little more
TIGHT = 1.0 + 1e-5


def test_random_outside_model_sizes() -> None:
    mm, urad = 1.0, np.radians(1.0) * 1e6  # the profiles' units to mm and μrad
    peaks, kappas, amps = [], [], []
    for seed in range(40):
        om = random_outside_model(np.random.default_rng(seed))
        twice = random_outside_model(np.random.default_rng(seed), scale=2.0)
        p = _peaks(om)
        peaks.append([p["y"] * mm, p["z"] * mm] + [p[n] * urad for n in ("roll", "pitch", "yaw")])
        kappas.append(om.q1_scale)
        amps += [a for c in om.joints for a in c.amplitude]
        # twice the errors, the same shapes and phases
        x = np.linspace(-300.0, 300.0, 61)
        for name in ("y", "z", "roll", "pitch", "yaw"):
            np.testing.assert_array_equal(profile(getattr(twice, name), x), 2.0 * profile(getattr(om, name), x))
        assert twice.q1_scale == 2.0 * om.q1_scale
        assert [c.phase for c in twice.joints] == [c.phase for c in om.joints]
        assert [c.amplitude for c in twice.joints] == [(2 * c.amplitude[0], 2 * c.amplitude[1]) for c in om.joints]
        d = _peaks(twice)
        assert (
            max(d["y"], d["z"]) <= 0.060 * TIGHT and max(d[n] for n in ("roll", "pitch", "yaw")) * urad <= 80.0 * TIGHT
        )
    table = np.array(peaks, dtype=float)
    straight, rot = table[:, :2], table[:, 2:]
    assert (straight >= 0.010 / TIGHT).all() and (straight <= 0.030 * TIGHT).all()
    assert straight.min() < 0.012 and straight.max() > 0.028
    assert (rot >= 10.0 / TIGHT).all() and (rot <= 40.0 * TIGHT).all()
    assert rot.min() < 13.0 and rot.max() > 37.0
    k = np.array(kappas)
    assert (np.abs(k) <= 30e-6).all() and k.min() < -20e-6 and k.max() > 20e-6
    assert 0.001 <= min(amps) < 0.0012 and 0.0028 < max(amps) <= 0.003
    assert _peaks(random_outside_model(np.random.default_rng(0), scale=0.0)) == dict.fromkeys(_peaks(om), 0.0)
    with pytest.raises(ValueError, match="scale must be"):
        random_outside_model(np.random.default_rng(0), scale=-1.0)


def test_truth_file_round_trip(tmp_path: Path) -> None:
    om = random_outside_model(np.random.default_rng(3))
    save_outside_model(om, tmp_path / "o.yaml", header="a test")
    assert (tmp_path / "o.yaml").read_text().startswith("# a test\n")
    assert load_outside_model(tmp_path / "o.yaml") == om
    bad = to_dict(om)
    bad["guide"]["y"]["bowl"] = bad["guide"]["y"].pop("bow")
    with pytest.raises(ValueError, match=r"guide\.y: expected keys"):
        from_dict(bad)


# -- the true robot -------------------------------------------------------------------------------


def test_true_smr_positions(truth: Model, nominal: Model) -> None:
    sc = make_scenario(truth, SEED)
    q = iso_program(nominal, {**sc.iso, "cycles": 2})[["q1", "q2", "q3", "q4", "q5", "q6"]].to_numpy()
    start = float(q[1, 0])  # P1's
    ideal = to_world(truth, forward(truth, with_backlash(truth, np.round(q, 6), start)).p_S)
    np.testing.assert_array_equal(true_smr_positions(sc, q, np.random.default_rng(0), start, noise=False), ideal)
    noisy = true_smr_positions(sc, q, np.random.default_rng(0), start)
    assert 1e-5 < np.abs(noisy - ideal).max() < 0.02
    # a pure bow of the guide in z: the SMR moves by R_W0 [0, 0, δz(x)]
    bowed = dataclasses.replace(sc, outside=OutsideModel(z=Profile(bow=0.03)))
    x = with_backlash(truth, np.round(q, 6), start)[:, 0]
    z0_W = to_world(truth, [0.0, 0.0, 1.0]) - to_world(truth, np.zeros(3))
    shift = true_smr_positions(bowed, q, np.random.default_rng(0), start, noise=False) - ideal
    np.testing.assert_allclose(shift, np.outer(0.03 * (x / 300.0) ** 2, z0_W), rtol=0, atol=1e-9)
    # the same as the shots of the program's session, noise-free
    quiet = dataclasses.replace(noise_free(truth, SEED), outside=random_outside_model(np.random.default_rng(1)))
    program = iso_program(nominal, {**sc.iso, "cycles": 2})
    shots = simulate_program(quiet, program, "iso/x").tracker
    shots_W = apply(invert(quiet.T_L_W), shots[shots["pose"].notna()][["x", "y", "z"]].to_numpy())
    np.testing.assert_allclose(true_smr_positions(quiet, q, np.random.default_rng(5), start), shots_W, atol=1e-9)


@pytest.mark.parametrize("seed, scale", [(1, 1.0), (2, 1.0), (3, 2.0)])
def test_campaign_with_errors_outside_the_model(nominal: Model, seed: int, scale: float) -> None:
    truth = random_truth(nominal, np.random.default_rng(seed))
    om = random_outside_model(np.random.default_rng([seed, 1]), scale)
    with_errors = _sessions(make_scenario(truth, seed, outside=om), nominal)
    without = _sessions(make_scenario(truth, seed), nominal)
    assert list(with_errors) == list(without) and len(with_errors) == 12
    for key, s in with_errors.items():
        p, p_ideal = (x.tracker[["x", "y", "z"]].to_numpy() for x in (s, without[key]))
        assert np.isfinite(p).all(), key
        moved = np.abs(p - p_ideal).max()
        if key in ("world/nests", "world/plate", "world/origin"):
            assert moved == 0.0, key  # fixed to the ground
        else:
            assert 1e-4 < moved < 0.2 * scale, key  # µm to a tenth of a mm
    log = with_errors["tool/ee1"].robot
    assert log is not None
    tool = log[["q1", "q2", "q3", "q4", "q5", "q6"]].to_numpy()
    run = execute(make_scenario(truth, seed, outside=om), tool, np.random.default_rng(0), truth.home["q1"])
    assert five_bar_margin_ok(truth, run.q_true).all()


# -- the command line -----------------------------------------------------------------------------


def test_cli_campaign_writes_the_outside_truth_beside_the_model_truth(tmp_path: Path) -> None:
    truth = tmp_path / "truth.yaml"
    truth.write_text(FIXTURE_TRUTH.read_text())
    base = ["campaign", "--truth", str(truth), "--seed", "5", "--iso-sessions", "0", "--tool-sessions", "0"]
    assert simulate_main([*base, "--out", str(tmp_path / "plain")]) == 0
    assert not (tmp_path / "truth.outside.yaml").exists()
    assert simulate_main([*base, "--out", str(tmp_path / "c"), "--outside", "realistic"]) == 0
    written = load_outside_model(tmp_path / "truth.outside.yaml")
    assert written == outside_for_level("realistic", 5) and outside_for_level("none", 5) is None
    assert not any("outside" in p.name for p in (tmp_path / "c").rglob("*"))
    guide = (tmp_path / "c/world/guide.tracker.csv").read_text()
    assert guide != (tmp_path / "plain/world/guide.tracker.csv").read_text()
    assert (tmp_path / "c/world/plate.tracker.csv").read_text() == (
        tmp_path / "plain/world/plate.tracker.csv"
    ).read_text()
    other = tmp_path / "double.yaml"
    assert simulate_main([*base, "--out", str(tmp_path / "d"), "--outside", "double", "--outside-out", str(other)]) == 0
    assert load_outside_model(other).q1_scale == 2.0 * written.q1_scale
    with pytest.raises(SystemExit):
        simulate_main(
            [*base, "--out", str(tmp_path / "e"), "--outside", "realistic", "--outside-out", str(tmp_path / "e/o.yaml")]
        )


def test_cli_run_executes_on_the_robot_with_its_errors(tmp_path: Path, nominal: Model) -> None:
    om = random_outside_model(np.random.default_rng(8))
    save_outside_model(om, tmp_path / "o.yaml")
    program = iso_program(nominal, {**make_scenario(nominal, 0).iso, "cycles": 2})
    (tmp_path / "p.csv").write_text(format_table(program))
    args = ["run", "--truth", str(FIXTURE_TRUTH), "--seed", "2026", "--program", str(tmp_path / "p.csv")]
    assert simulate_main([*args, "--campaign", str(tmp_path / "c"), "--outside-truth", str(tmp_path / "o.yaml")]) == 0
    written = (tmp_path / "c/iso/calibrated/s01.tracker.csv").read_text()
    sc = make_scenario(load_model(FIXTURE_TRUTH), 2026, outside=om)
    direct = simulate_program(sc, pd.read_csv(tmp_path / "p.csv"), "iso/calibrated/s01")
    assert format_table(direct.tracker) in written
    assert simulate_main([*args, "--campaign", str(tmp_path / "plain")]) == 0
    assert (tmp_path / "plain/iso/calibrated/s01.tracker.csv").read_text() != written
