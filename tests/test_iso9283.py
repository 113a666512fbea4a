"""Tests of calib.iso.metrics: ISO points and path, APA/RP/RPA, the pairing rule, vAP."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.iso.metrics import (
    CYCLE,
    METRIC_COLUMNS,
    POINTS,
    iso_metrics,
    iso_path,
    iso_points,
    iso_targets,
    p1_approach_clusters,
    rpa_pairs,
    vap_p1,
)

CENTRE = (10.0, 20.0, 30.0)
HALF = (5.0, 10.0, 20.0)  # 0.8 × half = (4, 8, 16)
CFG = {"centre": list(CENTRE), "half_size": list(HALF), "cycles": 4, "gamma": 180.0}

Offset = Callable[[str, int], tuple[float, float, float]]


def session(cycles: int, name: str = "s01", offset: Offset | None = None) -> pd.DataFrame:
    """An ISO session on the test box: measured = commanded + ``offset(point, cycle)``."""
    t = iso_targets({**CFG, "cycles": cycles})
    off = np.zeros((len(t), 3))
    if offset is not None:
        off = np.array([offset(p, c) for p, c in zip(t["point"], t["cycle"])], dtype=float)
    return t.assign(session=name, x=t["cmd_x"] + off[:, 0], y=t["cmd_y"] + off[:, 1], z=t["cmd_z"] + off[:, 2])


def row(metrics: pd.DataFrame, point: str) -> pd.Series:
    return metrics.set_index("point").loc[point]


# --------------------------------------------------------------------------- ISO points


# Centre (10, 20, 30), 0.8 × half-size = (4, 8, 16): P_{j+1} = centre + sign(C_j) · (4, 8, 16).
@pytest.mark.parametrize(
    ("point", "signs", "expected"),
    [
        ("P1", None, (10.0, 20.0, 30.0)),
        ("P2", "---", (6.0, 12.0, 14.0)),  # C1
        ("P3", "+--", (14.0, 12.0, 14.0)),  # C2
        ("P4", "++-", (14.0, 28.0, 14.0)),  # C3
        ("P5", "-+-", (6.0, 28.0, 14.0)),  # C4
        ("P6", "--+", (6.0, 12.0, 46.0)),  # C5 above C1
        ("P7", "+-+", (14.0, 12.0, 46.0)),  # C6 above C2
        ("P8", "+++", (14.0, 28.0, 46.0)),  # C7 above C3
        ("P9", "-++", (6.0, 28.0, 46.0)),  # C8 above C4
    ],
)
def test_iso_point_numbering(point: str, signs: str | None, expected: tuple[float, ...]) -> None:
    pts = iso_points(CENTRE, HALF)
    assert pts.shape == (9, 3)
    k = POINTS.index(point)
    np.testing.assert_allclose(pts[k], expected, atol=1e-12)
    if signs is not None:
        s = np.array([1.0 if c == "+" else -1.0 for c in signs])
        np.testing.assert_allclose(np.sign(pts[k] - CENTRE), s)


def test_iso_points_lower_face_first() -> None:
    pts = iso_points(CENTRE, HALF)
    assert (pts[1:5, 2] < CENTRE[2]).all() and (pts[5:, 2] > CENTRE[2]).all()
    # C5..C8 directly above C1..C4
    np.testing.assert_allclose(pts[5:, :2], pts[1:5, :2])


@pytest.mark.parametrize(
    ("centre", "half", "match"),
    [
        ((0, 0), (1, 1, 1), "centre must be 3"),
        ((0, 0, 0), (1, 0, 1), "half_size must be > 0"),
        ((0, 0, np.nan), (1, 1, 1), "centre must be 3 finite"),
        ((0, 0, 0), "abc", "half_size must be 3"),
    ],
)
def test_iso_points_rejects_bad_box(centre, half, match) -> None:
    with pytest.raises(ValueError, match=match):
        iso_points(centre, half)


# --------------------------------------------------------------------------- path / targets


@pytest.mark.parametrize("cycles", [1, 2, 30])
def test_iso_path_length_and_numbering(cycles: int) -> None:
    path = iso_path(cycles)
    assert list(path.columns) == ["pose", "cycle", "point"]
    assert len(path) == 16 * cycles
    np.testing.assert_array_equal(path["pose"], np.arange(1, 16 * cycles + 1))
    np.testing.assert_array_equal(path["cycle"], np.repeat(np.arange(1, cycles + 1), 16))
    assert path["pose"].dtype == np.int64 and path["cycle"].dtype == np.int64
    counts = path["point"].value_counts()
    assert counts["P1"] == 8 * cycles
    assert all(counts[p] == cycles for p in POINTS[1:])


def test_iso_path_order() -> None:
    path = iso_path(2)
    order = "P9 P1 P8 P1 P7 P1 P6 P1 P5 P1 P4 P1 P3 P1 P2 P1".split()
    assert tuple(order) == CYCLE
    assert path["point"].tolist() == order + order


@pytest.mark.parametrize("cycles", [0, -3, 2.5, True, "30"])
def test_iso_path_rejects_bad_cycles(cycles) -> None:
    with pytest.raises(ValueError, match="cycles must be an integer >= 1"):
        iso_path(cycles)


def test_iso_targets_commands_the_iso_points() -> None:
    t = iso_targets(CFG)
    assert list(t.columns) == ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z"]
    assert len(t) == 16 * 4
    pts = iso_points(CENTRE, HALF)
    for k, p in enumerate(POINTS):
        cmd = t.loc[t["point"] == p, ["cmd_x", "cmd_y", "cmd_z"]].to_numpy()
        np.testing.assert_allclose(cmd, np.broadcast_to(pts[k], cmd.shape))
    # pose 1 is P9 = C8 direction (−, +, +)
    np.testing.assert_allclose(t.loc[0, ["cmd_x", "cmd_y", "cmd_z"]].to_numpy(float), (6, 28, 46))


def test_iso_targets_missing_key() -> None:
    with pytest.raises(ValueError, match="missing key\\(s\\): half_size, cycles"):
        iso_targets({"centre": [0, 0, 0]})


# --------------------------------------------------------------------------- metrics by hand


def hand_offsets(point: str, cycle: int) -> tuple[float, float, float]:
    """4-cycle session; offsets from the commanded point, chosen so the metrics are easy."""
    if point == "P1":
        return (0.0, 0.0, 0.5)  # constant: RP 0, APA 0.5 along z, every δ shifted by −0.5 z
    if point == "P5":
        return (4.0 if cycle == 4 else 0.0, 3.0, 0.0)
    if point == "P9":
        return (6.0 if cycle == 1 else 0.0, 0.0, 0.0)  # the first P9 has no RPA pair
    if point == "P3":
        return [(1, 1, 0), (-1, -1, 0), (1, -1, 0), (-1, 1, 0)][cycle - 1]
    if point == "P6":
        return (0.0, 0.0, 2.0 * (cycle % 2 == 0))  # z: 0, 2, 0, 2
    return (0.0, 0.0, 0.0)


SQ = np.sqrt


@pytest.mark.parametrize(
    ("point", "column", "expected"),
    [
        # P1: 32 shots all at cmd + (0, 0, 0.5): barycentre cmd + (0,0,0.5), every l = 0.
        ("P1", "n", 32),
        ("P1", "APA", 0.5),
        ("P1", "APAx", 0.0),
        ("P1", "APAz", 0.5),
        ("P1", "RP", 0.0),
        # P5: x = 0, 0, 0, 4 (x̄ = 1), y = 3 always.
        #   APA = |(1, 3, 0)| = √10; APAx = 1, APAy = 3.
        #   l = |x − x̄| = 1, 1, 1, 3: mean 1.5; deviations −.5, −.5, −.5, 1.5,
        #   Σ² = 3·0.25 + 2.25 = 3, S = √(3/3) = 1  →  RP = RPx = 1.5 + 3·1 = 4.5; RPy = RPz = 0.
        #   RPA: every P5 follows a P1: mean δ − δ̂ = (1, 3, 0) − (0, 0, 0.5) → √10.25.
        ("P5", "n", 4),
        ("P5", "APA", SQ(10.0)),
        ("P5", "APAx", 1.0),
        ("P5", "APAy", 3.0),
        ("P5", "APAz", 0.0),
        ("P5", "RP", 4.5),
        ("P5", "RPx", 4.5),
        ("P5", "RPy", 0.0),
        ("P5", "RPz", 0.0),
        ("P5", "RPA", SQ(10.25)),
        ("P5", "RPAx", 1.0),
        ("P5", "RPAy", 3.0),
        ("P5", "RPAz", 0.5),
        # P9: x = 6, 0, 0, 0 (x̄ = 1.5): APA = 1.5;
        #   l = 4.5, 1.5, 1.5, 1.5: mean 2.25; deviations 2.25, −.75 ×3,
        #   Σ² = 5.0625 + 3·0.5625 = 6.75, S = √(6.75/3) = 1.5  →  RP = 2.25 + 4.5 = 6.75.
        #   RPA: pairs only in cycles 2–4 (x offset 0): mean δ − δ̂ = (0, 0, −0.5) → 0.5, RPAx 0
        #   (pairing the first P9 would give RPAx = 2).
        ("P9", "APA", 1.5),
        ("P9", "RP", 6.75),
        ("P9", "RPx", 6.75),
        ("P9", "RPA", 0.5),
        ("P9", "RPAx", 0.0),
        ("P9", "RPAz", 0.5),
        # P3: (±1, ±1, 0) at the four corners of a square: barycentre on cmd, l = √2 each,
        #   S = 0 → RP = √2; per axis l = 1 each → RPx = RPy = 1, RPz = 0. APA = 0.
        ("P3", "APA", 0.0),
        ("P3", "RP", SQ(2.0)),
        ("P3", "RPx", 1.0),
        ("P3", "RPy", 1.0),
        ("P3", "RPz", 0.0),
        ("P3", "RPA", 0.5),
        # P6: z = 0, 2, 0, 2 (z̄ = 1): APA = APAz = 1; l = 1 each, S = 0 → RP = RPz = 1.
        #   RPA: mean δ_z − δ̂_z = 1 − 0.5 = 0.5.
        ("P6", "APAz", 1.0),
        ("P6", "RP", 1.0),
        ("P6", "RPz", 1.0),
        ("P6", "RPx", 0.0),
        ("P6", "RPAz", 0.5),
        # P2: exactly on command; RPA only sees P1's +0.5 z.
        ("P2", "APA", 0.0),
        ("P2", "RP", 0.0),
        ("P2", "RPA", 0.5),
    ],
)
def test_metrics_by_hand(point: str, column: str, expected: float) -> None:
    m = iso_metrics(session(4, offset=hand_offsets), "nominal")
    assert row(m, point)[column] == pytest.approx(expected, abs=1e-12)


def test_metrics_table_layout() -> None:
    m = iso_metrics(session(4, offset=hand_offsets), "calibrated")
    assert tuple(m.columns) == METRIC_COLUMNS
    assert list(m.columns) == ("model point n APA APAx APAy APAz RP RPx RPy RPz RPA RPAx RPAy RPAz".split())
    assert m["point"].tolist() == list(POINTS)
    assert (m["model"] == "calibrated").all()
    assert m["n"].dtype == np.int64 and m["n"].tolist() == [32] + [4] * 8
    p1 = row(m, "P1")
    assert p1[["RPA", "RPAx", "RPAy", "RPAz"]].isna().all()
    assert m.loc[m["point"] != "P1", "RPA"].notna().all()


def test_metrics_ignore_row_order_and_extra_columns() -> None:
    df = session(4, offset=hand_offsets).assign(note="x")
    shuffled = df.sample(frac=1.0, random_state=3)
    pd.testing.assert_frame_equal(iso_metrics(df, "m"), iso_metrics(shuffled, "m"))


# --------------------------------------------------------------------------- pairing rule


@pytest.mark.parametrize(("point", "pairs"), [("P9", 29)] + [(p, 30) for p in POINTS[1:8]])
def test_pairs_in_a_30_cycle_session(point: str, pairs: int) -> None:
    counts = rpa_pairs(session(30))["point"].value_counts()
    assert "P1" not in counts
    assert counts[point] == pairs


def test_pairs_are_the_preceding_p1() -> None:
    pairs = rpa_pairs(session(2))
    # poses 1 P9 (unpaired), 2 P1, 3 P8, …: each P_i at pose k pairs with the P1 at k − 1;
    # the P9 of cycle 2 (pose 17) pairs with the last P1 of cycle 1 (pose 16).
    assert (pairs["p1_pose"] == pairs["pose"] - 1).all()
    assert pairs.loc[pairs["point"] == "P9", "pose"].tolist() == [17]


def split(df: pd.DataFrame, first_pose_of_b: int) -> pd.DataFrame:
    """Cut one session in two at a pose; session b is renumbered from pose 1."""
    a = df[df["pose"] < first_pose_of_b].assign(session="a")
    b = df[df["pose"] >= first_pose_of_b].assign(session="b")
    b = b.assign(pose=b["pose"] - first_pose_of_b + 1)
    return pd.concat([a, b], ignore_index=True)


def test_split_session_pairs_only_within_each_session() -> None:
    # 30 cycles cut after cycle 15: each half loses its first P9 → 14 + 14 P9 pairs.
    df = split(session(30), first_pose_of_b=15 * 16 + 1)
    pairs = rpa_pairs(df)
    counts = pairs["point"].value_counts()
    assert counts["P9"] == 28
    assert all(counts[p] == 30 for p in POINTS[1:8])
    # 15 cycles × 8 steps, minus the unpaired first P9, in each half
    assert pairs.groupby("session").size().to_dict() == {"a": 15 * 8 - 1, "b": 15 * 8 - 1}


def test_split_mid_cycle() -> None:
    # 2 cycles cut at pose 9 (the P5 of cycle 1): a = P9 P1 P8 P1 P7 P1 P6 P1 → pairs P8 P7 P6;
    # b starts with P5, which has no P1 before it in b → P5: 1 pair (cycle 2), P9: 1 (cycle 2).
    pairs = rpa_pairs(split(session(2), first_pose_of_b=9))
    counts = pairs["point"].value_counts().to_dict()
    assert counts == {"P9": 1, "P5": 1, "P8": 2, "P7": 2, "P6": 2, "P4": 2, "P3": 2, "P2": 2}
    assert pairs.loc[pairs["session"] == "a", "point"].tolist() == ["P8", "P7", "P6"]


def test_missing_p1_shot_drops_that_pair() -> None:
    # Without the P1 at pose 8, the P5 at pose 9 follows the P6 at pose 7: no pair.
    df = session(2)
    pairs = rpa_pairs(df[df["pose"] != 8])
    assert (pairs["point"] == "P5").sum() == 1


def test_sessions_offset_from_each_other() -> None:
    # Session b sits 10 mm higher everywhere (e.g. a tracker re-setup). Within-session steps are
    # unchanged → RPA = 0 everywhere; pairing b's first P9 with a's last P1 would give RPAz = 10/29.
    # Each cluster is half at z offset 0, half at 10: barycentre +5 → APA = APAz = 5;
    # l = 5 for every shot, S = 0 → RP = RPz = 5.
    a = session(2, "a")
    b = session(2, "b", offset=lambda p, c: (0.0, 0.0, 10.0))
    m = iso_metrics(pd.concat([a, b], ignore_index=True), "nominal")
    assert m["n"].tolist() == [32] + [4] * 8
    np.testing.assert_allclose(m["APA"], 5.0, atol=1e-12)
    np.testing.assert_allclose(m["APAz"], 5.0, atol=1e-12)
    np.testing.assert_allclose(m["RP"], 5.0, atol=1e-12)
    np.testing.assert_allclose(m["RPz"], 5.0, atol=1e-12)
    np.testing.assert_allclose(m["RPA"].iloc[1:], 0.0, atol=1e-12)


# --------------------------------------------------------------------------- vAP


def with_p1_by_approach(df: pd.DataFrame, offsets: dict[str, tuple[float, float, float]]) -> pd.DataFrame:
    """Move every P1 shot by ``offsets[approach point]`` (0 for approaches not listed)."""
    out = df.copy()
    prev = out.groupby("session")["point"].shift(1)
    for approach, off in offsets.items():
        sel = (out["point"] == "P1") & (prev == approach)
        out.loc[sel, ["x", "y", "z"]] += np.array(off)
    return out


def test_vap_by_hand() -> None:
    # 2 cycles. From P9: (4, 0, +1) in cycle 1 and (4, 0, −1) in cycle 2 → sub-barycentre (4, 0, 0).
    # From P5: (0, 3, 0). From the six others: (0, 0, 0).
    # Distances: (4,0,0)–(0,3,0) = 5, (4,0,0)–0 = 4, (0,3,0)–0 = 3 → vAP = 5.
    df = session(2)
    df = with_p1_by_approach(df, {"P5": (0.0, 3.0, 0.0)})
    from_p9 = (df["point"] == "P1") & (df.groupby("session")["point"].shift(1) == "P9")
    df.loc[from_p9, ["x", "z"]] += np.array([[4.0, 1.0], [4.0, -1.0]])
    assert vap_p1(df) == pytest.approx(5.0, abs=1e-12)


def test_vap_leaves_out_p1_without_predecessor() -> None:
    # Session b = pose 16 onwards of a 2-cycle run: its first shot is a P1 with no predecessor;
    # it is 100 mm off and must not count. Remaining approaches: from P8 (1, 0, 0), others 0.
    run = with_p1_by_approach(session(2), {"P8": (1.0, 0.0, 0.0)})
    df = split(run, first_pose_of_b=16)
    first_b = (df["session"] == "b") & (df["pose"] == 1)
    df.loc[first_b, "x"] += 100.0
    clusters = p1_approach_clusters(df)
    assert clusters["approach"].isna().sum() == 1
    assert vap_p1(df) == pytest.approx(1.0, abs=1e-12)


def test_p1_approach_clusters_of_a_full_session() -> None:
    clusters = p1_approach_clusters(session(30))
    assert len(clusters) == 240
    assert (clusters["point"] == "P1").all()
    assert clusters["approach"].value_counts().to_dict() == {p: 30 for p in POINTS[1:]}


def test_vap_single_direction_is_zero() -> None:
    df = session(1)
    df = df[df["pose"] <= 2]  # P9 then P1: one approach direction
    assert vap_p1(df) == 0.0


def test_vap_needs_a_p1_with_predecessor() -> None:
    df = session(1)
    with pytest.raises(ValueError, match="vAP needs P1 shots"):
        vap_p1(df[df["pose"] == 2])


# --------------------------------------------------------------------------- errors


def test_error_missing_columns_named() -> None:
    df = session(2).drop(columns=["x", "cmd_z"])
    with pytest.raises(ValueError, match=r"missing column\(s\): x, cmd_z"):
        iso_metrics(df, "nominal")


def test_error_bad_point_label() -> None:
    df = session(2)
    df["point"] = df["point"].where(df["pose"] != 5, "P10")
    with pytest.raises(ValueError, match=r"outside P1\.\.P9: P10"):
        iso_metrics(df, "nominal")


@pytest.mark.parametrize(("column", "value"), [("x", np.nan), ("z", np.inf), ("cmd_y", -np.inf)])
def test_error_non_finite_names_session_and_pose(column: str, value: float) -> None:
    df = session(2, "s07")
    df.loc[df["pose"] == 17, column] = value
    with pytest.raises(ValueError, match="non-finite coordinates in session 's07' pose 17"):
        iso_metrics(df, "nominal")


@pytest.mark.parametrize(("keep", "match"), [(1, r"P3 \(1 shot\)"), (0, r"P3 \(0 shots\)")])
def test_error_too_few_shots(keep: int, match: str) -> None:
    df = session(2)
    p3 = df.index[df["point"] == "P3"]
    df = df.drop(p3[keep:])
    with pytest.raises(ValueError, match=match):
        iso_metrics(df, "nominal")


def test_error_commanded_positions_disagree() -> None:
    a, b = session(2, "s01"), session(2, "s02")
    b.loc[b["point"] == "P4", "cmd_x"] += 1e-3
    with pytest.raises(ValueError, match="commanded position of P4 in session 's02'"):
        iso_metrics(pd.concat([a, b], ignore_index=True), "nominal")


def test_commanded_positions_within_tolerance_pass() -> None:
    a, b = session(2, "s01"), session(2, "s02")
    b.loc[b["point"] == "P4", "cmd_x"] += 1e-7
    assert len(iso_metrics(pd.concat([a, b], ignore_index=True), "nominal")) == 9


def test_error_repeated_pose() -> None:
    df = session(2)
    df = pd.concat([df, df[df["pose"] == 3]], ignore_index=True)
    with pytest.raises(ValueError, match="session 's01' has pose 3 more than once"):
        iso_metrics(df, "nominal")


# --------------------------------------------------------------------------- statistics


def test_rp_matches_gaussian_theory() -> None:
    # Isotropic Gaussian noise σ per axis: l = |e| is Maxwell: E l = 2σ√(2/π),
    # sd l = σ√(3 − 8/π), so RP → σ (2√(2/π) + 3√(3 − 8/π)) ≈ 3.616 σ; per axis |e_x| is
    # half-normal: E = σ√(2/π), sd = σ√(1 − 2/π), RPx → ≈ 2.606 σ.
    # 2000 cycles: 2000 shots per point (16000 at P1); RP's relative error ≈ 1 %, tolerance 5 %.
    sigma = 0.05
    rng = np.random.default_rng(20240917)
    df = session(2000)
    df[["x", "y", "z"]] += rng.normal(0.0, sigma, size=(len(df), 3))
    m = iso_metrics(df, "sim")
    rp_theory = sigma * (2 * np.sqrt(2 / np.pi) + 3 * np.sqrt(3 - 8 / np.pi))
    rpx_theory = sigma * (np.sqrt(2 / np.pi) + 3 * np.sqrt(1 - 2 / np.pi))
    np.testing.assert_allclose(m["RP"], rp_theory, rtol=0.05)
    for axis in ("RPx", "RPy", "RPz"):
        np.testing.assert_allclose(m[axis], rpx_theory, rtol=0.05)
    # unbiased robot: APA is just the barycentre's noise, ~σ√3/√n
    assert (m["APA"] < 5 * sigma * np.sqrt(3 / 2000)).all()


@settings(max_examples=25, deadline=None)
@given(
    shift=st.tuples(*[st.floats(-500, 500, allow_nan=False) for _ in range(3)]),
    seed=st.integers(0, 2**32 - 1),
)
def test_metrics_invariant_to_common_translation(shift, seed) -> None:
    # Moving the commanded and measured points together changes no metric.
    rng = np.random.default_rng(seed)
    df = session(3)
    df[["x", "y", "z"]] += rng.normal(0.0, 0.1, size=(len(df), 3))
    moved = df.copy()
    moved[["x", "y", "z"]] += np.array(shift)
    moved[["cmd_x", "cmd_y", "cmd_z"]] += np.array(shift)
    m0, m1 = iso_metrics(df, "m"), iso_metrics(moved, "m")
    cols = [c for c in METRIC_COLUMNS if c not in ("model", "point", "n")]
    np.testing.assert_allclose(m1[cols], m0[cols], atol=1e-9)
