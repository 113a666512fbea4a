"""The error maps outside the 37 parameters: their model-file section, their kinematics, their table.

Reference values are worked by hand from calib.error_maps' formulas; the round trips and the
inverse kinematics hold to rounding on random robots (seeded).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.error_maps import ErrorMaps, GuideMap, JointMap, carriage_shift, joint_errors
from calib.identify.carriage_map import GuideRows
from calib.identify.error_maps import MapFit, maps_from_table, maps_table
from calib.identify.lack_of_fit import GRID, guide_lack_rows, joint_rows, tool_rows
from calib.kinematics import forward, inverse, smr_positions, to_world
from calib.model import Model, ModelError, dump_model, load_model
from tests.support.paths import NOMINAL_PATH


@pytest.fixture(scope="module")
def nominal() -> Model:
    return load_model(NOMINAL_PATH)


def random_maps(rng: np.random.Generator, home: dict[str, float]) -> ErrorMaps:
    """Maps of realistic size: 30 µm and 40 µrad over the travel, 3 mdeg per harmonic."""
    guide = GuideMap(
        float(rng.uniform(-20, 20)),
        float(rng.uniform(200, 300)),
        0.0,
        *((0.0, *rng.normal(0, 0.015, 4)) for _ in range(3)),
        *((0.0, *rng.normal(0, 0.002, 4)) for _ in range(3)),
    )
    joints = {
        q: JointMap(home[q], tuple(rng.normal(0, 0.003, 2)), tuple(rng.normal(0, 0.003, 2)), (home[q], home[q] + 130))
        for q in ("q2", "q3", "q4", "q5")
    }
    return ErrorMaps(guide, joints)


def random_poses(model: Model, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    q = np.array(model.home_vector()) + rng.uniform(-1, 1, (n, 6)) * [250, 15, 15, 15, 15, 25]
    return q


def test_a_joint_map_by_hand() -> None:
    # e(q) = 0.002 sin q + 0.001 cos 2q, less its value at home (q = 30°)
    maps = ErrorMaps(joints={"q3": JointMap(home=30.0, sin=(0.002, 0.0), cos=(0.0, 0.001))})
    q = np.zeros((2, 6))
    q[:, 2] = [30.0, 90.0]
    e = joint_errors(maps, q)
    at_home = 0.002 * 0.5 + 0.001 * 0.5  # sin 30° = cos 60° = 1/2
    assert e[0, 2] == pytest.approx(0.0, abs=1e-15)
    assert e[1, 2] == pytest.approx(0.002 * 1.0 + 0.001 * (-1.0) - at_home, abs=1e-15)
    assert np.all(e[:, [0, 1, 3, 4, 5]] == 0.0)


def test_the_carriage_moves_rigidly_by_hand() -> None:
    # t_y = 0.01 P2(u), yaw = 0.001° P1(u), u = q1 / 100; at q1 = 100: P2 = 1, P1 = 1
    maps = ErrorMaps(GuideMap(0.0, 100.0, 0.0, y=(0.0, 0.0, 0.01), yaw=(0.0, 0.001)))
    p = np.array([[100.0, 0.0, 0.0], [300.0, 50.0, 0.0]])
    shift = carriage_shift(maps, np.array([100.0, 100.0]), p)
    at_home_p2 = -0.5 * 0.01  # P2(0) = −1/2: the map is zero at home
    w = np.radians(0.001)
    assert shift[0] == pytest.approx([0.0, 0.01 - at_home_p2, 0.0], abs=1e-15)
    # the point 200 mm ahead of the pivot and 50 mm aside: ω × r = (−w·50, w·200, 0)
    assert shift[1] == pytest.approx([-w * 50.0, 0.01 - at_home_p2 + w * 200.0, 0.0], abs=1e-15)
    # beyond the span the map is held at its end: at q1 = 250, 200 mm ahead of the pivot
    far = carriage_shift(maps, np.array([250.0]), np.array([[450.0, 0.0, 0.0]]))
    assert far[0] == pytest.approx([0.0, 0.01 - at_home_p2 + w * 200.0, 0.0], abs=1e-15)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_kinematics_with_maps_round_trip(nominal: Model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    model = nominal.with_maps(random_maps(rng, dict(nominal.home)))
    q = random_poses(model, rng)
    p_S = to_world(model, forward(model, q).p_S)
    assert np.abs(smr_positions(model, q, world=True) - p_S).max() < 1e-10
    moved = np.abs(p_S - smr_positions(nominal, q, world=True)).max()
    assert 0.005 < moved < 0.2  # the maps do move the SMR, by tens of µm
    q_back = inverse(model, p_S, 180.0)
    assert np.abs(smr_positions(model, q_back, world=True) - p_S).max() < 1e-9
    home = np.array([model.home_vector()])
    assert np.abs(smr_positions(model, home) - smr_positions(nominal, home)).max() < 1e-12


def test_no_maps_is_the_geometric_model(nominal: Model) -> None:
    q = random_poses(nominal, np.random.default_rng(7), 20)
    empty = nominal.with_maps(ErrorMaps(GuideMap(0.0, 300.0, 0.0, x=(0.0,)), {"q2": JointMap(-20.0)}))
    assert empty.maps.empty
    assert np.array_equal(smr_positions(empty, q), smr_positions(nominal, q))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_model_file_carries_the_maps(seed: int) -> None:
    nominal = load_model(NOMINAL_PATH)
    model = nominal.with_maps(random_maps(np.random.default_rng(seed), dict(nominal.home)))
    again = Model.from_dict(yaml.safe_load(dump_model(model)))
    assert again == model
    assert again.maps == model.maps


def test_a_model_file_without_maps_has_none(nominal: Model) -> None:
    assert nominal.maps.empty
    assert "error_maps" not in dump_model(nominal)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda m: m.update(version=2), "m.yaml: error_maps.version 2: this version reads layout 1 only"),
        (lambda m: m["guide"].pop("yaw"), "m.yaml: missing key 'error_maps.guide.yaw'"),
        (lambda m: m["joints"].update(q6={}), "m.yaml: error_maps.joints.q6: not one of q2, q3, q4, q5"),
        (lambda m: m["guide"].update(half=0.0), "m.yaml: error_maps.guide.half must be positive, got 0.0"),
        (
            lambda m: m["joints"]["q2"].update(span=[5.0, 1.0]),
            "m.yaml: error_maps.joints.q2.span must be [low, high] with low < high, got [5.0, 1.0]",
        ),
    ],
)
def test_a_bad_maps_section_is_named(nominal: Model, change, message: str) -> None:
    data = yaml.safe_load(dump_model(nominal.with_maps(random_maps(np.random.default_rng(0), dict(nominal.home)))))
    change(data["error_maps"])
    with pytest.raises(ModelError) as err:
        Model.from_dict(data, "m.yaml")
    assert str(err.value) == message


def test_the_maps_table_round_trips(nominal: Model) -> None:
    maps = random_maps(np.random.default_rng(4), dict(nominal.home))
    table = maps_table(maps)
    assert list(table.columns) == ["map", "term", "value", "std", "unit", "order"]
    assert maps_from_table(table) == maps
    assert maps_from_table(maps_table(ErrorMaps())).empty


def test_a_refined_joint_map_says_how_much_the_data_determine_and_still_round_trips() -> None:
    maps = ErrorMaps(joints={"q3": JointMap(5.0, (0.002, 0.001), (0.0, -0.001), (-60.0, 70.0))})
    terms = ("sin1", "cos1", "sin2", "cos2")
    refined = MapFit("q3", 2, terms, (0.002, 0.0, 0.001, -0.001), (0.004, 0.004, 0.002, 0.002), 0.003, 0.001,
                     25, "deg", determined=2)  # fmt: skip
    table = maps_table(maps, joint_fits=[refined]).set_index(["map", "term"])
    assert table.loc[("q3", "determined"), ["value", "unit", "order"]].tolist() == [2.0, "", 2]
    assert table.loc[("q3", "cos2"), "std"] == pytest.approx(0.002)
    assert maps_from_table(table.reset_index()) == maps
    # a sweep's own map has no such row
    sweep = dataclasses.replace(refined, determined=None)
    assert "determined" not in set(maps_table(maps, joint_fits=[sweep])["term"])


def test_each_carriage_series_takes_its_own_sigmas() -> None:
    # t_x of degree 2 and t_z of degree 1: their coefficients' covariance in that order
    maps = ErrorMaps(GuideMap(0.0, 100.0, 0.0, x=(0.0, 0.003, 0.001), z=(0.0, 0.002)))
    table = maps_table(maps, np.diag([1.0, 4.0, 9.0]) * 1e-6).set_index(["map", "term"])
    assert table.loc[("carriage x", "P1"), "std"] == pytest.approx(0.001)
    assert table.loc[("carriage x", "P2"), "std"] == pytest.approx(0.002)
    assert table.loc[("carriage z", "P1"), "std"] == pytest.approx(0.003)
    assert table.loc[("carriage x", "P2"), "order"] == 2
    assert table.loc[("carriage z", "P1"), "order"] == 1


def test_a_joint_map_s_lack_of_fit_by_hand() -> None:
    # a once-per-turn error of 2 mdeg (sin), its data exactly on it plus a 0.5 mdeg wobble
    q = np.linspace(-30.0, 90.0, 25)
    wobble = 0.0005 * np.cos(np.radians(7 * q))
    deviation = 0.002 * np.sin(np.radians(q)) + wobble
    cov = np.diag([1e-8, 4e-8])  # σ 0.1 and 0.2 mdeg
    fit = MapFit("q3", 1, ("sin1", "cos1"), (0.002, 0.0), (1e-4, 2e-4), 0.0015, 0.0004, 25, "deg",
                 q, deviation, wobble, cov)  # fmt: skip
    rows = joint_rows(fit, home=30.0)
    data, curve, summary = (rows[rows["row"] == k] for k in ("data", "map", "summary"))
    at_home = 0.002 * np.sin(np.radians(30.0))
    np.testing.assert_allclose(data["value"], deviation - at_home, atol=1e-15)
    np.testing.assert_allclose(data["residual"], wobble, atol=1e-15)
    # the curve, zero at home; its U (k = 2) from the sin and cos terms' variances
    g = curve["x"].to_numpy()
    np.testing.assert_allclose(curve["value"], 0.002 * (np.sin(np.radians(g)) - np.sin(np.radians(30.0))), atol=1e-15)
    ds, dc = np.sin(np.radians(g)) - np.sin(np.radians(30.0)), np.cos(np.radians(g)) - np.cos(np.radians(30.0))
    np.testing.assert_allclose(curve["U"], 2.0 * np.sqrt(1e-8 * ds**2 + 4e-8 * dc**2), rtol=1e-12)
    assert (g.min(), g.max(), len(g)) == (-30.0, 90.0, GRID)
    assert summary["value"].iloc[0] == pytest.approx(np.sqrt(np.mean(deviation**2)))
    assert summary["residual"].iloc[0] == pytest.approx(np.sqrt(np.mean(wobble**2)))


def test_the_tool_rows_put_the_maps_shift_back() -> None:
    residuals = pd.DataFrame({"q1": [10.0, 20.0, 30.0], "rx": [0.001, 0.0, -0.001], "ry": 0.0, "rz": 0.0,
                              "outlier": [False, True, False]})  # fmt: skip
    shift = np.array([[0.010, 0.0, 0.0], [9.0, 9.0, 9.0], [0.020, 0.0, 0.001]])
    rows = tool_rows(residuals, shift).set_index(["map", "row"])
    x = rows.loc[("tool x", "data")]
    assert list(x["x"]) == [10.0, 30.0]  # the outlier is not in the fit
    np.testing.assert_allclose(x["value"], [0.011, 0.019])
    np.testing.assert_allclose(x["residual"], [0.001, -0.001])
    assert rows.loc[("tool z", "summary"), "value"] == pytest.approx(np.sqrt(0.5e-6))
    assert not any(m.startswith("tool vs") for m in rows.index.get_level_values("map"))  # no joint columns


def test_the_tool_rows_against_each_joint_are_the_residuals_length() -> None:
    residuals = pd.DataFrame({"q1": [10.0, 20.0, 30.0], "q3": [-40.0, 5.0, 60.0], "q6": [180.0, 190.0, 200.0],
                              "rx": [0.003, 0.0, 0.0], "ry": [0.004, 0.0, 0.0], "rz": [0.0, 0.0, 0.002],
                              "outlier": [False, True, False]})  # fmt: skip
    shift = np.array([[0.0, 0.0, 0.012], [9.0, 9.0, 9.0], [0.0, 0.0, 0.0]])
    rows = tool_rows(residuals, shift)
    # q3 is mapped, q6 is not, q2 has no column
    assert sorted(m for m in set(rows["map"]) if m.startswith("tool vs")) == ["tool vs q3"]
    q3 = rows[rows["map"] == "tool vs q3"]
    assert list(q3["row"]) == ["data", "data"] and list(q3["x"]) == [-40.0, 60.0]
    assert set(q3["unit"]) == {"mm"} and set(q3["x_unit"]) == {"deg"}
    np.testing.assert_allclose(q3["residual"], [0.005, 0.002])  # |(3, 4, 0)| µm·1e-3, |(0, 0, 2)|
    np.testing.assert_allclose(q3["value"], [0.013, 0.002])  # |(3, 4, 12)|


def test_the_guide_rows_are_the_guide_smr_without_and_with_the_carriage_map() -> None:
    q1 = np.array([-100.0, 0.0, 100.0])
    bare = np.array([[0.001, 0.010, -0.002], [0.0, -0.020, 0.0], [-0.001, 0.010, 0.002]])
    mapped = np.array([[0.001, 0.001, -0.002], [0.0, -0.002, 0.0], [-0.001, 0.001, 0.002]])
    rows = guide_lack_rows(np.column_stack([q1, bare, mapped])).set_index(["map", "row"])
    y = rows.loc[("guide y", "data")]
    assert list(y["x"]) == [-100.0, 0.0, 100.0] and set(y["unit"]) == {"mm"} and set(y["x_unit"]) == {"mm"}
    np.testing.assert_array_equal(y["value"], [0.010, -0.020, 0.010])
    np.testing.assert_array_equal(y["residual"], [0.001, -0.002, 0.001])
    assert rows.loc[("guide y", "summary"), "value"] == pytest.approx(np.sqrt(0.0006 / 3))
    assert rows.loc[("guide y", "summary"), "residual"] == pytest.approx(np.sqrt(0.000006 / 3))
    assert guide_lack_rows(np.zeros((0, 7))).empty  # no guide session: no rows


class _IdentityWorld:
    """A world frame whose Φ_0 is the tracker's frame (all GuideRows.from_session asks of one)."""

    def T_0_L(self) -> np.ndarray:
        return np.eye(4)


def test_the_guide_rows_carry_the_backlash_of_each_poses_last_move() -> None:
    # the reference guide session: from home (q1 = 0) down to −300, then up in steps of 150;
    # the carriage lags by b/2 against each last move, so the first pose sits b from the rest
    b, c_g = 0.12, np.array([5.0, -40.0, 80.0])
    q1 = np.array([-300.0, -150.0, 0.0, 150.0, 300.0])
    s = np.array([-1.0, 1.0, 1.0, 1.0, 1.0])
    carriage = q1 - s * b / 2
    p = c_g + np.column_stack([carriage, np.zeros(5), np.zeros(5)])
    session = pd.DataFrame({"session": "world/guide", "pose": np.arange(1, 6), "q1": q1, "x": p[:, 0],
                            "y": p[:, 1], "z": p[:, 2], "reference": False})  # fmt: skip
    outliers = pd.DataFrame({"session": ["world/guide"], "pose": [4]})
    rows = GuideRows.from_session(_IdentityWorld(), session, outliers, home_q1=0.0)  # type: ignore[arg-type]
    np.testing.assert_array_equal(rows.q1, [-300.0, -150.0, 0.0, 300.0])  # pose 4 left out
    np.testing.assert_array_equal(rows.s, [-1.0, 1.0, 1.0, 1.0])  # its direction from the whole order
    np.testing.assert_allclose(rows.residuals(ErrorMaps(), c_g, b), 0.0, atol=1e-12)
    # without the backlash the first pose is b off along the guide, the others b/2 the other way
    np.testing.assert_allclose(rows.residuals(ErrorMaps(), c_g, 0.0)[:, 0], [0.06, -0.06, -0.06, -0.06], atol=1e-12)


def test_the_best_37_carry_what_the_maps_correct(nominal: Model) -> None:
    from calib.campaign import iso_settings, load_config
    from calib.identify.geometric import best_geometric
    from calib.params import BY_NAME
    from tests.support.paths import FIXTURE

    iso = iso_settings(load_config(FIXTURE))
    # a 30 µm bow of the guide across y and a 3 mdeg once-per-turn error of q3
    maps = ErrorMaps(
        GuideMap(0.0, 150.0, 0.0, y=(0.0, 0.0, 0.03)), {"q3": JointMap(nominal.home["q3"], (0.003,), (0.0,))}
    )
    mapped = nominal.with_maps(maps)
    table = pd.DataFrame({"parameter": list(BY_NAME), "std": 0.01})
    best, stats = best_geometric(mapped, table, iso)
    assert best.maps.empty and stats["poses"] == 375
    # dropping the maps leaves 29 µm RMS over the ISO box; the refitted 37 carry a third of it (19 µm)
    assert 0.010 < stats["rms_dropped"] and stats["rms_best"] < 0.7 * stats["rms_dropped"]
    assert best["b_q1"] == mapped["b_q1"]  # a static target's position does not see the backlash
    # a model without maps is its own best 37
    assert best_geometric(nominal, table, iso)[0] is nominal
