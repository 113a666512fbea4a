"""The link sessions against the fitted model (calib.identify.link_lack), and the link sessions'
angles joining a sweep's joint map (calib.identify.error_maps.joint_map).

Everything here is built by hand or from the nominal model with seeded noise: a nest fixed to a
link is where the model puts it, a planted transmission error is what the map recovers.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.error_maps import ErrorMaps, JointMap
from calib.identify.axes import AxisEstimate
from calib.identify.error_maps import harmonics, joint_map, nest_angles
from calib.identify.lack_of_fit import link_rows
from calib.identify.link_lack import LINK_JOINTS, link_frames, link_residuals, without_left_out
from calib.identify.sweep_angles import SweepLogError
from calib.kinematics import forward
from calib.model import Model, load_model
from tests.support.paths import NOMINAL_PATH


@pytest.fixture(scope="module")
def nominal() -> Model:
    return load_model(NOMINAL_PATH)


def link_poses(model: Model, rng: np.random.Generator, n: int = 40) -> np.ndarray:
    """A link session of m1: q2 and q3 within ±40° of home, in opposite directions mostly."""
    q = np.tile(np.array(model.home_vector()), (n, 1))
    t = rng.uniform(-40, 40, n)
    q[:, 1] += t
    q[:, 2] += -t + rng.uniform(-10, 10, n)
    return q


LAYOUT = {"N1": "L11", "N2": "L11", "N4": "L12", "N5": "L13", "N8": "L14"}
#: each nest's place on its link (mm, the link's frame)
PLACES = {"N1": (20.0, 5.0, 30.0), "N2": (90.0, -4.0, 25.0), "N4": (60.0, 8.0, -20.0), "N5": (40.0, 3.0, 35.0),
          "N8": (70.0, -6.0, 15.0)}  # fmt: skip


def shots(model: Model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Every nest of :data:`LAYOUT` at every pose, where ``model`` puts it: (p_0, q, nests)."""
    frames = link_frames(model, q, "m1")
    p, qs, names = [], [], []
    for nest, link in LAYOUT.items():
        o, R = frames[link]
        p.append(o + np.einsum("nij,j->ni", R, PLACES[nest]))
        qs.append(q)
        names += [nest] * len(q)
    return np.concatenate(p), np.concatenate(qs), names


def test_the_shots_the_circle_fits_left_out_are_left_out() -> None:
    table = pd.DataFrame({"line": [11, 12, 13, 14, 15], "x": [1.0, 2.0, 3.0, 4.0, 5.0]})
    left_out = pd.DataFrame({"session": ["links/m1"] * 2, "line": [12, 14]})
    assert without_left_out(table, left_out)["x"].tolist() == [1.0, 3.0, 5.0]
    assert without_left_out(table, left_out.iloc[:0]) is table
    assert without_left_out(table, None) is table
    assert without_left_out(table.drop(columns="line"), left_out)["x"].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_the_link_joints_are_the_five_bar_s() -> None:
    assert LINK_JOINTS == {"1": ("A", "B"), "2": ("B", "E"), "3": ("C", "D"), "4": ("D", "E")}


def test_a_link_frame_by_hand(nominal: Model) -> None:
    q = np.array([nominal.home_vector()])
    points = forward(nominal, q).points
    o, R = link_frames(nominal, q, "m1")["L11"]
    np.testing.assert_allclose(o[0], points["A1"][0])
    x = (points["B1"][0] - points["A1"][0]) / nominal["l_11"]
    np.testing.assert_allclose(R[0, :, 0], x, atol=1e-12)
    np.testing.assert_allclose(R[0, :, 2], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R[0]) == pytest.approx(1.0)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_nests_where_the_model_puts_them_leave_nothing(seed: int) -> None:
    model = load_model(NOMINAL_PATH)
    p_0, q, nests = shots(model, link_poses(model, np.random.default_rng(seed)))
    assert np.abs(link_residuals(model, p_0, q, nests, LAYOUT, "m1")).max() < 1e-9


def test_the_tracker_s_noise_alone_is_left(nominal: Model) -> None:
    rng = np.random.default_rng(11)
    p_0, q, nests = shots(nominal, link_poses(nominal, rng, 60))
    sigma = 0.007
    r = link_residuals(nominal, p_0 + rng.normal(0, sigma, p_0.shape), q, nests, LAYOUT, "m1")
    # 3 numbers per nest taken out of 60 poses: the RMS is σ √(59/60)
    assert float(np.sqrt(np.mean(r**2))) == pytest.approx(sigma * np.sqrt(59 / 60), rel=0.05)


def test_a_transmission_error_shows_without_its_map_and_not_with_it(nominal: Model) -> None:
    # the robot's q2 errs by 3 mdeg · sin 2q: its map is in the fitted model
    maps = ErrorMaps(joints={"q2": JointMap(nominal.home["q2"], (0.0, 0.003), (0.0, 0.0), (-60.0, 20.0))})
    robot = nominal.with_maps(maps)
    p_0, q, nests = shots(robot, link_poses(nominal, np.random.default_rng(5)))
    table = link_rows(robot, "links/m1", "m1", p_0, q, nests, LAYOUT).set_index(["map", "row"])
    summary = table.loc[("links/m1", "summary")]
    assert summary["residual"] < 1e-9  # with the map: nothing left
    # without it: B1 moves by l_11 · δ (δ up to 3 mdeg, 5 µm at 100 mm), more than a µm RMS
    assert 0.001 < summary["value"] < 0.006
    vs_q2 = table.loc[("links/m1 vs q2", "data")]
    assert len(vs_q2) == len(p_0) and set(table.index.get_level_values("map")) == {
        "links/m1 vs q2",
        "links/m1 vs q3",
        "links/m1",
    }
    np.testing.assert_allclose(np.sort(vs_q2["x"]), np.sort(q[:, 1]))
    assert (vs_q2["unit"] == "mm").all() and (vs_q2["x_unit"] == "deg").all()


# ---------------------------------------------------------------------------------------
# a link session's angles join the sweep's joint map
# ---------------------------------------------------------------------------------------

CENTRE = np.array([10.0, 50.0, 100.0])
NORMAL = np.array([1.0, 0.0, 0.0])
RADII = {"N1": 40.0, "N2": 110.0}
HOME = -20.0


def planted(q: np.ndarray) -> np.ndarray:
    """The joint's true transmission error (deg): 2 mdeg sin q + 3 mdeg cos 2q."""
    return harmonics(q, 2) @ np.array([0.002, 0.0, 0.0, 0.003])


def circle_table(q: np.ndarray, rng: np.random.Generator, session: str, sigma: float = 0.002) -> pd.DataFrame:
    """Both nests of the driven link at the joint angles ``q`` (their error included), Φ_L."""
    rows = []
    for nest, r in RADII.items():
        a = np.radians(q + planted(q) + (30.0 if nest == "N2" else 0.0))
        p = CENTRE + r * np.column_stack([np.zeros_like(a), np.cos(a), np.sin(a)])
        p = p + rng.normal(0, sigma, p.shape)
        for k, (x, y, z) in enumerate(p):
            rows.append((session, k + 1, nest, x, y, z, False, k + 2, 0.0, q[k]))  # log_line: after a header
    columns = ["session", "pose", "target", "x", "y", "z", "reference", "log_line", "q1", "q2"]
    return pd.DataFrame(rows, columns=columns)


def estimate(nest: str) -> AxisEstimate:
    return AxisEstimate(
        "A1", "joints/m1_q2", nest, "L", CENTRE, NORMAL, np.eye(6) * 1e-8, None, float("nan"), RADII[nest], 0.002,
        130.0, 66,
    )  # fmt: skip


def test_the_angles_are_measured_from_the_reference_point() -> None:
    e = estimate("N1")
    a = np.radians([10.0, 50.0])
    pts = CENTRE + 40.0 * np.column_stack([np.zeros(2), np.cos(a), np.sin(a)])
    phi, _, _ = nest_angles(pts, e, CENTRE + np.array([0.0, 40.0, 0.0]))
    np.testing.assert_allclose(phi, [10.0, 50.0], atol=1e-12)
    np.testing.assert_allclose(nest_angles(pts, e)[0], [0.0, 40.0], atol=1e-12)


def test_a_link_session_extends_the_joint_map_beyond_the_sweep() -> None:
    rng = np.random.default_rng(3)
    sweep = circle_table(HOME + np.arange(0.0, 131.0, 2.0), rng, "joints/m1_q2")
    link = circle_table(HOME + np.linspace(-55.0, 55.0, 51), rng, "links/m1")
    estimates = [estimate(n) for n in RADII]
    alone = joint_map(sweep, "joints/m1_q2", estimates, "m1", HOME)
    both = joint_map(sweep, "joints/m1_q2", estimates, "m1", HOME, [link])
    assert alone is not None and both is not None
    assert alone[0].span == pytest.approx((HOME, HOME + 130.0))
    assert both[0].span == pytest.approx((HOME - 55.0, HOME + 130.0))
    assert both[1].n == 66 + 51
    # the map against the truth (both zero at home) over the whole range the joint is used in
    grid = np.linspace(HOME - 55.0, HOME + 130.0, 93)
    true = planted(grid) - planted(np.array([HOME]))

    def error(jm: JointMap) -> float:
        q = np.zeros((len(grid), 6))
        q[:, 1] = grid
        from calib.error_maps import joint_errors

        return float(np.sqrt(np.mean((joint_errors(ErrorMaps(joints={"q2": jm}), q)[:, 1] - true) ** 2)))

    assert error(both[0]) < 0.0005  # half a mdeg: the noise's (2 µm at 40–110 mm)
    assert error(both[0]) < 0.5 * error(alone[0])


def test_a_link_session_at_another_q1_is_left_out() -> None:
    rng = np.random.default_rng(4)
    sweep = circle_table(HOME + np.arange(0.0, 131.0, 2.0), rng, "joints/m1_q2")
    link = circle_table(HOME + np.linspace(-55.0, 55.0, 51), rng, "links/m1").assign(q1=100.0)
    made = joint_map(sweep, "joints/m1_q2", [estimate(n) for n in RADII], "m1", HOME, [link])
    assert made is not None and made[1].n == 66 and made[0].span == pytest.approx((HOME, HOME + 130.0))


def test_a_sweep_s_left_out_shot_does_not_bend_the_map() -> None:
    """The end-effector stage gives the map its sweep less what the circle fits left out: one shot
    0.3 mm off, kept, would stop the run at its pose (calib.identify.sweep_angles: before that
    check, it took the whole map away, its scatter hiding the harmonics)."""
    rng = np.random.default_rng(6)
    q = HOME + np.arange(0.0, 131.0, 2.0)
    sweep = circle_table(q, rng, "joints/m1_q2").assign(line=lambda d: np.arange(len(d)) + 10)
    estimates = [estimate(n) for n in RADII]
    clean = joint_map(sweep, "joints/m1_q2", estimates, "m1", HOME)
    hit = sweep.index[(sweep["target"] == "N2") & (sweep["pose"] == 30)]
    bad = sweep.copy()
    bad.loc[hit, "z"] += 0.3
    left_out = pd.DataFrame({"session": ["joints/m1_q2"], "line": bad.loc[hit, "line"].to_numpy()})
    kept = joint_map(without_left_out(bad, left_out), "joints/m1_q2", estimates, "m1", HOME)
    assert clean is not None and kept is not None
    coef = lambda made: np.array([*made[0].sin, *made[0].cos])  # noqa: E731
    assert clean[1].order == kept[1].order == 2
    assert np.abs(coef(kept) - coef(clean)).max() < 0.0002
    with pytest.raises(SweepLogError, match=r"joints/m1_q2\.robot\.csv line 31 \(pose 30\): \+0\.059°"):
        joint_map(bad, "joints/m1_q2", estimates, "m1", HOME)
