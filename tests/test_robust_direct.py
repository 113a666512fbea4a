"""Robust estimation in the direct method (issue "robustness", item 1).

Gross errors (a beam break: one shot 0.5–5 mm off, in any direction) in the world sessions,
the sweeps and the link sessions are left out at the tracker's noise and named (file, line,
target, pose, residual, the fit that rejected them); too many in one fit stop the run with the
worst lines. Campaigns are simulated (or the fixture copied) and chosen lines of their tracker
CSV files edited; only shots at poses are touched (reference shots have an empty pose).
"""

from __future__ import annotations

import logging
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib import artifact, stages
from calib.campaign import pose_rows, read_campaign
from calib.fit import fit_plane, robust
from calib.identify import AxisError, identify, session_axes
from calib.identify.axes import home_pose, link_axes
from calib.identify.world import identify_world
from calib.identify.world_shots import WorldError, world_shots
from calib.model import load_model
from calib.simulate.scenario import DEFAULT_NESTS
from tests.support.campaigns import simulated_seed
from tests.support.paths import FIXTURE, FIXTURE_TRUTH, SEEDS

DIRECT = ("world/", "joints/", "links/")
DISTAL = {"l_12", "l_14", "l_22", "l_24"}


# --------------------------------------------------------------------------------------
# Editing tracker files
# --------------------------------------------------------------------------------------


def _header(lines: list[str]) -> list[str]:
    return next(line for line in lines if line.strip() and not line.startswith("#")).split(",")


def shift_lines(path: Path, shifts: dict[int, np.ndarray]) -> None:
    """Add ``shifts[line]`` (mm, x y z) to the shots on those 1-based lines of a tracker file."""
    lines = path.read_text().splitlines()
    header = _header(lines)
    cols = [header.index(a) for a in "xyz"]
    for number, d in shifts.items():
        fields = lines[number - 1].split(",")
        assert fields[header.index("pose")].strip(), f"line {number} of {path} is a reference shot"
        for k, dk in zip(cols, d):
            fields[k] = f"{float(fields[k]) + float(dk):.4f}"
        lines[number - 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


def line_of(campaign, key: str, pose: int, target: str) -> int:
    df = pose_rows(campaign.sessions[key])
    row = df[(df["pose"] == pose) & (df["target"] == target)]
    assert len(row) == 1, (key, pose, target)
    return int(row["line"].iloc[0])


def contaminate(
    folder: Path, rng: np.random.Generator, share: float = 0.02, low: float = 0.5, high: float = 5.0
) -> pd.DataFrame:
    """``ceil(share · n)`` of the pose shots of every direct-method session moved by ``low``–``high`` mm
    in a random direction; returns what was planted (session, line, pose, target, magnitude)."""
    planted = []
    for path in sorted(folder.rglob("*.tracker.csv")):
        key = path.relative_to(folder).as_posix().removesuffix(".tracker.csv")
        if not key.startswith(DIRECT):
            continue
        lines = path.read_text().splitlines()
        header = _header(lines)
        start = lines.index(",".join(header)) + 1
        shots = [(n + 1, line.split(",")) for n, line in enumerate(lines) if n >= start and line.strip()]
        shots = [(n, f) for n, f in shots if f[header.index("pose")].strip()]
        shifts = {}
        for j in rng.choice(len(shots), math.ceil(share * len(shots)), replace=False):
            n, fields = shots[int(j)]
            d = rng.normal(size=3)
            magnitude = rng.uniform(low, high)
            shifts[n] = magnitude * d / np.linalg.norm(d)
            planted.append(
                {
                    "session": key,
                    "line": n,
                    "pose": int(fields[header.index("pose")]),
                    "target": fields[header.index("target")],
                    "magnitude": magnitude,
                }
            )
        shift_lines(path, shifts)
    return pd.DataFrame(planted)


def all_outliers(ident) -> pd.DataFrame:
    return pd.concat([ident.world.outliers, *(a.outliers for a in ident.axes.values())], ignore_index=True)


def direct_errors(ident, truth) -> pd.DataFrame:
    t = ident.parameters[ident.parameters["group"] < 5].copy()
    t["error"] = [r.identified - truth[r.parameter] for r in t.itertuples()]
    t["tol"] = [0.006 if u == "deg" else (0.08 if p in DISTAL else 0.03) for p, u in zip(t["parameter"], t["unit"])]
    return t


@pytest.fixture
def fixture_copy(tmp_path: Path) -> Path:
    dest = tmp_path / "fixture"
    shutil.copytree(FIXTURE, dest, ignore=shutil.ignore_patterns("iso"))
    return dest


# --------------------------------------------------------------------------------------
# The shared rule
# --------------------------------------------------------------------------------------


def test_one_owner_of_the_thresholds() -> None:
    from scipy import stats

    from calib.identify import endeffector

    assert endeffector.OUTLIER_CHI2 is robust.OUTLIER_CHI2
    assert endeffector.MAX_OUTLIER_SHARE is robust.MAX_OUTLIER_SHARE
    assert endeffector.MIN_SCALE is robust.MIN_SCALE
    for dof, q in robust.CHI2_QUANTILES.items():
        assert q == pytest.approx(stats.chi2.isf(robust.OUTLIER_P, dof), abs=1e-5)
    assert robust.chi2_threshold(9) == pytest.approx(stats.chi2.isf(robust.OUTLIER_P, 9))
    assert [robust.max_rejections(n) for n in (5, 15, 25, 66, 153)] == [1, 1, 2, 6, 15]


def test_reject_leaves_out_the_gross_errors_only() -> None:
    """Mean of 40 shots with two beam breaks: both out, nothing else, named worst first."""
    rng = np.random.default_rng(3)
    pts = rng.normal(0.0, 0.008, (40, 3))
    pts[7] += [0.0, 0.6, 0.0]
    pts[30] += [2.0, 0.0, 1.0]
    problem = robust.Problem(
        n=40, dof=3, n_params=3, fit=lambda keep: pts[keep].mean(axis=0), residuals=lambda m: pts - m
    )
    rej = robust.reject(problem, floor=0.008, min_keep=2)
    assert rej.complete and list(rej.rejected) == [30, 7]
    assert rej.norm[30] == pytest.approx(np.sqrt(5.0), abs=0.01)
    assert np.all(rej.threshold < 0.06) and np.all(rej.threshold > 0.02)
    assert np.abs(rej.model).max() < 0.005


# --------------------------------------------------------------------------------------
# Acceptance: a campaign with 2 % of its shots off by 0.5–5 mm
# --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_two_percent_gross_errors_leave_the_direct_values_within_tolerance(campaigns_dir: str, tmp_path: Path) -> None:
    seed = SEEDS[4]
    sim = simulated_seed(seed, campaigns_dir)
    folder = tmp_path / "dirty"
    shutil.copytree(sim.campaign.root, folder)
    planted = contaminate(folder, np.random.default_rng(seed))
    assert len(planted) == 54 and set(planted["session"]) >= {
        "world/nests",
        "world/plate",
        "world/origin",
        "world/guide",
        "joints/m2_q4",
        "links/m1",
    }
    c = read_campaign(folder)
    ident = identify(c.sessions, c.config, c.nominal, c.smr_radius, refine=False)

    t = direct_errors(ident, sim.truth)
    bad = t[t["error"].abs() > t["tol"]]
    assert bad.empty, f"outside tolerance:\n{bad.to_string()}"

    out = all_outliers(ident)
    assert list(out.columns) == list(robust.OUTLIER_COLUMNS)
    assert (out["residual"] > out["threshold"]).all()
    listed = set(zip(out["session"], out["line"]))
    big = planted[planted["magnitude"] > 1.0]
    found = [(s, n) in listed for s, n in zip(big["session"], big["line"])]
    assert np.mean(found) >= 0.9, big[~np.array(found)]
    others = listed - set(zip(planted["session"], planted["line"]))
    assert len(others) <= 3, out[[k in others for k in zip(out["session"], out["line"])]]
    # every planted shot that was named is named with its own pose and target
    named = out.merge(planted, on=["session", "line"], suffixes=("", "_planted"))
    assert (named["pose"] == named["pose_planted"]).all() and (named["target"] == named["target_planted"]).all()


def test_clean_campaigns_reject_almost_nothing(campaigns_dir: str) -> None:
    """At most one false rejection per clean campaign on average (60 seeds: about 0.3)."""
    counts = [len(all_outliers(simulated_seed(s, campaigns_dir).ident)) for s in SEEDS[:5]]
    assert sum(counts) <= len(counts), counts


# --------------------------------------------------------------------------------------
# The world
# --------------------------------------------------------------------------------------


def test_a_plate_spot_2_mm_high_is_rejected_and_named(fixture_copy: Path, caplog) -> None:
    clean = read_campaign(fixture_copy)
    before = identify_world(world_shots(clean.sessions, clean.config["targets"]), clean.smr_radius)
    line = line_of(clean, "world/plate", 3, "PLATE03")
    shift_lines(fixture_copy / "world" / "plate.tracker.csv", {line: np.array([0.0, 0.0, 2.0])})
    c = read_campaign(fixture_copy)
    with caplog.at_level(logging.WARNING, logger="calib.identify.world"):
        after = identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    out = after.outliers
    assert out[["session", "line", "pose", "target", "fit"]].values.tolist() == [
        ["world/plate", line, 3, "PLATE03", "plate plane"]
    ]
    assert out["residual"].iloc[0] == pytest.approx(2.0, abs=0.01) and out["threshold"].iloc[0] < 0.05
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any(
        re.search(
            rf"world/plate\.tracker\.csv line {line} \(pose 3, PLATE03\): plate plane, residual "
            r"(1\.99|2\.00)\d mm",
            w,
        )
        for w in warned
    ), warned
    # the frame is the one without that spot, not the one tilted by it
    std = np.sqrt(np.diag(after.cov))
    for k, name in enumerate(after.params):
        assert abs(after.params[name] - before.params[name]) < 0.5 * std[k], name


def test_nest_and_origin_beam_breaks_are_left_out(fixture_copy: Path) -> None:
    """0.6 mm on one of five PW2 shots, 3 mm on one origin shot: a plain mean moves by 0.12 / 0.6 mm."""
    clean = read_campaign(fixture_copy)
    before = identify_world(world_shots(clean.sessions, clean.config["targets"]), clean.smr_radius)
    nests = pose_rows(clean.sessions["world/nests"])
    pw2 = nests[nests["target"] == "PW2"].iloc[2]
    origin = line_of(clean, "world/origin", 4, "ORIGIN")
    shift_lines(fixture_copy / "world" / "nests.tracker.csv", {int(pw2["line"]): np.array([0.36, -0.48, 0.0])})
    shift_lines(fixture_copy / "world" / "origin.tracker.csv", {origin: np.array([0.0, 3.0, 0.0])})
    c = read_campaign(fixture_copy)
    after = identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    out = after.outliers.set_index("fit")
    assert sorted(out.index) == ["mean of PW2", "mean of the origin SMR"]
    assert out.loc["mean of PW2", ["session", "line", "pose", "target"]].tolist() == [
        "world/nests",
        int(pw2["line"]),
        int(pw2["pose"]),
        "PW2",
    ]
    assert out.loc["mean of PW2", "residual"] == pytest.approx(0.6, abs=0.02)
    assert out.loc["mean of the origin SMR", ["session", "line", "target"]].tolist() == [
        "world/origin",
        origin,
        "ORIGIN",
    ]
    std = np.sqrt(np.diag(after.cov))
    for k, name in enumerate(after.params):
        assert abs(after.params[name] - before.params[name]) < std[k], name


def test_world_nest_means_leave_a_sub_millimetre_beam_break_out(fixture_copy: Path) -> None:
    """calib.identify.world_shots.nest_means: the world frame's robust nest means, for any other user of
    world/nests (a 0.6 mm shot is within 1 mm of the median, yet moves a plain mean by 0.12 mm)."""
    from calib.identify.world_shots import nest_means

    clean = read_campaign(fixture_copy)
    nests = pose_rows(clean.sessions["world/nests"])
    pw1 = nests[nests["target"] == "PW1"]
    shift_lines(fixture_copy / "world" / "nests.tracker.csv", {int(pw1["line"].iloc[1]): np.array([0.0, 0.6, 0.0])})
    means = nest_means(read_campaign(fixture_copy).sessions["world/nests"], ["PW1", "PW2", "PW3"])
    others = pw1.drop(pw1.index[1])[["x", "y", "z"]].to_numpy(dtype=float).mean(axis=0)
    np.testing.assert_allclose(means["PW1"], others, atol=1e-9)
    assert sorted(means) == ["PW1", "PW2", "PW3"]


def test_a_guide_that_is_off_everywhere_stops_naming_the_worst_lines(fixture_copy: Path) -> None:
    clean = read_campaign(fixture_copy)
    guide = pose_rows(clean.sessions["world/guide"])
    lines = guide["line"].to_numpy()[[3, 8, 14, 20]]
    shift_lines(
        fixture_copy / "world" / "guide.tracker.csv",
        {int(n): np.array([0.0, 0.0, 1.0 + 0.5 * k]) for k, n in enumerate(lines)},
    )
    c = read_campaign(fixture_copy)
    from calib.identify import WorldError

    with pytest.raises(
        WorldError,
        match=r"^world/guide\.tracker\.csv: 4 of 25 shots of the guide SMR are far off the carriage's path along "
        r"the guide \(a straight line; robust σ 0\.0\d\d\d mm; at most 2 may be left out\).*"
        rf"Worst: line {lines[3]} \(pose \d+\) 2\.\d{{3}} mm, line {lines[2]} ",
    ):
        identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)


# --------------------------------------------------------------------------------------
# Sweeps and link sessions
# --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_beam_break_in_a_sweep_is_rejected_and_named(fixture_copy: Path, fixture_result) -> None:
    clean = fixture_result.campaign
    line = line_of(clean, "joints/m2_q4", 17, "N2")
    shift_lines(fixture_copy / "joints" / "m2_q4.tracker.csv", {line: np.array([1.2, -1.0, 1.3])})
    c = read_campaign(fixture_copy)
    ident = identify(c.sessions, c.config, c.nominal, c.smr_radius, refine=False)
    out = all_outliers(ident)
    before = all_outliers(fixture_result.ident)  # the clean fixture's own (a 4σ shot in joints/m1_q2)
    assert len(before) <= 1
    out = out[~out["line"].isin(before["line"]) | ~out["session"].isin(before["session"])]
    assert out[["session", "line", "pose", "target", "fit"]].values.tolist() == [
        ["joints/m2_q4", line, 17, "N2", "circle of N2 about A2 (tracker frame)"]
    ]
    assert 0.5 < out["residual"].iloc[0] <= np.linalg.norm([1.2, -1.0, 1.3]) + 0.01
    assert out["threshold"].iloc[0] < 0.05
    res = ident.axes["joints/m2_q4"].residuals
    assert 17 not in set(res.loc[res["nest"] == "N2", "pose"]) and len(res[res["nest"] == "N2"]) == 65
    truth = load_model(FIXTURE_TRUTH)
    t = direct_errors(ident, truth)
    assert t[t["error"].abs() > t["tol"]].empty, t.to_string()
    # and as good as without it
    ref = identify(clean.sessions, clean.config, clean.nominal, clean.smr_radius, refine=False).parameters
    both = t.merge(ref[["parameter", "identified"]], on="parameter", suffixes=("", "_clean"))
    assert ((both["identified"] - both["identified_clean"]).abs() < 0.3 * both["std"]).all()


def test_too_many_bad_shots_in_one_circle_stop_with_the_worst_lines(fixture_copy: Path) -> None:
    clean = read_campaign(fixture_copy)
    poses = [5, 12, 19, 26, 33, 40, 47, 54, 61]
    sizes = np.linspace(1.0, 2.0, len(poses))
    lines = [line_of(clean, "joints/m2_q4", p, "N2") for p in poses]
    shift_lines(
        fixture_copy / "joints" / "m2_q4.tracker.csv", {n: s * np.array([0.6, 0.0, 0.8]) for n, s in zip(lines, sizes)}
    )
    c = read_campaign(fixture_copy)
    with pytest.raises(AxisError) as err:
        session_axes(c.sessions["joints/m2_q4"], "joints/m2_q4", c.config["nests"], c.nominal)
    message = str(err.value)
    assert re.match(
        r"joints/m2_q4\.tracker\.csv: 9 of 66 shots of nest N2 are far off their circle about A2 "
        r"\(robust σ 0\.0\d\d mm; at most 6 may be left out\): a loose nest, or a nest listed under the "
        rf"wrong link\? Worst: line {lines[-1]} \(pose 61\) [12]\.\d{{3}} mm, "
        rf"line {lines[-2]} \(pose 54\) ",
        message,
    ), message


def test_a_bad_frame_shot_leaves_its_pose_out_of_the_frame_s_views(fixture_copy: Path, fixture_result) -> None:
    """N1 (frame L21) 1.5 mm off at pose 20 of links/m2: named by L21's rigid shape, pose 20 out of B2's circle."""
    clean = fixture_result.campaign
    line = line_of(clean, "links/m2", 20, "N1")
    shift_lines(fixture_copy / "links" / "m2.tracker.csv", {line: np.array([1.2, 0.9, 0.0])})
    c = read_campaign(fixture_copy)
    got = session_axes(c.sessions["links/m2"], "links/m2", c.config["nests"], c.nominal)
    assert got.outliers[["session", "line", "pose", "target", "fit"]].values.tolist() == [
        ["links/m2", line, 20, "N1", "rigid shape of L21 (N1, N2, N3)"]
    ]
    res = got.residuals
    assert 20 not in set(res.loc[res["joint"] == "B2", "pose"])
    assert 20 in set(res.loc[res["joint"] == "D2", "pose"])  # another frame's view keeps it
    ref = {(e.joint, e.nest): e for e in fixture_result.ident.axes["links/m2"].estimates}
    for e in got.estimates:
        r = ref[(e.joint, e.nest)]
        assert np.linalg.norm(e.centre - r.centre) < 3 * np.sqrt(np.trace(r.cov[:3, :3])), (e.joint, e.nest)


def test_a_bad_home_shot_of_a_frame_nest_is_rebuilt(fixture_copy: Path, fixture_result) -> None:
    """N2 1.5 mm off at the home pose: its frame at home (which carries B2 to the tracker frame)
    is rebuilt from N1, N3 and L21's motion; the joint points stay where they were."""
    clean = fixture_result.campaign
    df = pose_rows(clean.sessions["links/m2"])
    h = home_pose(df, clean.nominal.home_vector(), "links/m2")
    line = line_of(clean, "links/m2", h, "N2")
    shift_lines(fixture_copy / "links" / "m2.tracker.csv", {line: np.array([0.0, 1.1, -1.0])})
    c = read_campaign(fixture_copy)
    got = session_axes(c.sessions["links/m2"], "links/m2", c.config["nests"], c.nominal)
    assert got.outliers[["line", "pose", "target"]].values.tolist() == [[line, h, "N2"]]
    ref = {(e.joint, e.nest): e for e in fixture_result.ident.axes["links/m2"].estimates}
    for e in got.estimates:
        r = ref[(e.joint, e.nest)]
        assert np.abs(e.home - r.home).max() < 0.05  # the rebuilt shot within a few noise σ of the clean one
        assert np.abs(e.axis_in_tracker() - r.axis_in_tracker())[:3].max() < 0.05, (e.joint, e.nest)


def test_a_nest_on_the_wrong_link_still_stops_with_the_rms_message(fixture_result) -> None:
    """Robust rejection does not make a nest that traces no circle pass: N3 (L21) listed under L24."""
    c = fixture_result.campaign
    wrong = {**DEFAULT_NESTS["m2"], "L21": ["N1", "N2"], "L24": ["N8", "N9", "N10", "N3"]}
    with pytest.raises(
        AxisError,
        match=r"links/m2: circle of nest N3 about D2 \(frame of L23\): RMS .* mm exceeds "
        r"0.25 mm \(max_fit_rms\)",
    ):
        link_axes(c.sessions["links/m2"], "links/m2", "m2", wrong, c.nominal.home_vector())


# --------------------------------------------------------------------------------------
# The stages write the tables
# --------------------------------------------------------------------------------------


def _write_sessions(campaign, keys, folder: Path) -> list[Path]:
    paths = []
    for key in keys:
        path = folder / "ingest" / f"{key}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        artifact.write_table(
            campaign.sessions[key],
            path,
            stage="ingest",
            inputs=[],
            params={},
            units={str(col): "" for col in campaign.sessions[key].columns},
        )
        paths.append(path)
    return paths


def test_stages_write_the_outlier_tables(fixture_copy: Path, tmp_path: Path) -> None:
    line = line_of(read_campaign(fixture_copy), "links/m2", 20, "N4")
    shift_lines(fixture_copy / "links" / "m2.tracker.csv", {line: np.array([0.0, 2.0, 0.0])})
    c = read_campaign(fixture_copy)
    results = tmp_path / "results"
    world_in = _write_sessions(c, ["world/nests", "world/origin", "world/plate", "world/guide"], results)
    stages.world(
        world_in,
        results / "world.parquet",
        results / "world.outliers.parquet",
        targets=c.config["targets"],
        smr_radius=c.smr_radius,
    )
    empty = artifact.read_table(results / "world.outliers.parquet")
    assert list(empty.columns) == list(robust.OUTLIER_COLUMNS) and empty.empty
    record = artifact.read_provenance(results / "world.outliers.parquet")
    assert record["stage"] == "world" and record["units"] == dict(robust.OUTLIER_UNITS)

    (links,) = _write_sessions(c, ["links/m2"], results)
    axes_dir = results / "axes" / "links"
    out = stages.axes(
        links,
        axes_dir / "m2.parquet",
        axes_dir / "m2.residuals.parquet",
        axes_dir / "m2.outliers.parquet",
        key="links/m2",
        nests=c.config["nests"],
        nominal=fixture_copy / "nominal.yaml",
        min_arc_deg=20.0,
        max_fit_rms=0.25,
    )
    assert out[2] == axes_dir / "m2.outliers.parquet"
    table = artifact.read_table(out[2])
    # N4 is traced in two frames (L21 about B2, L24 about E2): both circles leave it out
    assert table[["line", "pose", "target"]].drop_duplicates().values.tolist() == [[line, 20, "N4"]]
    assert sorted(table["fit"]) == ["circle of N4 about B2 (frame of L21)", "circle of N4 about E2 (frame of L24)"]
    assert artifact.read_provenance(out[2])["units"] == dict(robust.OUTLIER_UNITS)


# --------------------------------------------------------------------------------------
# The plate judged against the noise (calib.fit.gate)
# --------------------------------------------------------------------------------------


def _plate_normal_shifts(folder: Path, offsets: np.ndarray) -> dict[int, np.ndarray]:
    """Per plate spot's line: ``offsets[k]`` mm along the clean plate's normal."""
    c = read_campaign(folder)
    plate = pose_rows(c.sessions["world/plate"])
    normal = fit_plane(plate[["x", "y", "z"]].to_numpy(dtype=float)).normal
    return {int(line): float(d) * normal for line, d in zip(plate["line"], offsets, strict=True)}


def _spots(folder: Path) -> int:
    return len(pose_rows(read_campaign(folder).sessions["world/plate"]))


WARPS = {
    # every spot up or down by up to 0.5 mm: a warped plate, or debris (issue 16)
    "warped by up to 0.5 mm": lambda n, rng: rng.uniform(-0.5, 0.5, n),
    "warped by up to 2 mm": lambda n, rng: rng.uniform(-2.0, 2.0, n),
    # the plate scan of other points: the spots spread over a 2.4 mm RMS band
    "shots of the wrong points": lambda n, rng: rng.normal(0.0, 2.4, n),
    # a bow of 0.1 mm across the plate: far beyond a plate's flatness
    "bowed by 0.1 mm": lambda n, rng: 0.1 * np.cos(np.linspace(0.0, np.pi, n)),
}


@pytest.mark.parametrize("warp", WARPS.values(), ids=WARPS.keys())
def test_a_plate_far_beyond_the_noise_stops_the_world_fit(fixture_copy: Path, warp) -> None:
    offsets = warp(_spots(fixture_copy), np.random.default_rng(16))
    shift_lines(fixture_copy / "world" / "plate.tracker.csv", _plate_normal_shifts(fixture_copy, offsets))
    c = read_campaign(fixture_copy)
    with pytest.raises(
        WorldError, match=r"^world/plate: the \d+ spots lie \d\.\d{4} mm RMS from their plane, "
    ) as info:
        identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    assert "a warped plate, debris under the SMR, or shots of other points" in str(info.value)


def test_a_plate_flat_to_its_grade_passes(fixture_copy: Path) -> None:
    clean = read_campaign(fixture_copy)
    before = identify_world(world_shots(clean.sessions, clean.config["targets"]), clean.smr_radius)
    n = _spots(fixture_copy)
    bow = 0.008 * np.cos(np.linspace(0.0, np.pi, n))  # 8 µm: within a grade-1 plate's flatness
    shift_lines(fixture_copy / "world" / "plate.tracker.csv", _plate_normal_shifts(fixture_copy, bow))
    c = read_campaign(fixture_copy)
    after = identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    assert after.stats["plate_rms"] > before.stats["plate_rms"]
    std = np.sqrt(np.diag(after.cov))
    for k, name in enumerate(after.params):  # the bow is symmetric: the frame stays within its σ
        assert abs(after.params[name] - before.params[name]) < 3 * std[k], name


# --------------------------------------------------------------------------------------
# A mirrored export (issue 16: "estimates of the same joint point disagree")
# --------------------------------------------------------------------------------------


def _swap_x_and_y(path: Path) -> None:
    lines = path.read_text().splitlines()
    header = next(i for i, x in enumerate(lines) if x and not x.startswith("#"))
    cols = lines[header].split(",")
    ix, iy = cols.index("x"), cols.index("y")
    for i in range(header + 1, len(lines)):
        fields = lines[i].split(",")
        fields[ix], fields[iy] = fields[iy], fields[ix]
        lines[i] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("key", ["joints/m2_q4", "links/m1"])
def test_a_mirrored_file_is_named_as_mirrored(fixture_copy: Path, key: str) -> None:
    from calib.identify.joints import JointError

    _swap_x_and_y(fixture_copy / f"{key}.tracker.csv")
    c = read_campaign(fixture_copy)
    with pytest.raises(JointError) as info:
        identify(c.sessions, c.config, c.nominal, c.smr_radius)
    assert re.fullmatch(
        rf"{key}\.tracker\.csv: its joint axes lie \d+ mm below the plate \(z in Φ_0, the median\), where the robot "
        r"never is: the file's coordinates look mirrored \(two axes swapped, or a left-handed export\)\. Check the "
        r"tracker software's export of this session",
        str(info.value),
    ), str(info.value)


#: a loose nest's scatter (mm per coordinate) that the gross-error rejection leaves alone: its
#: shots' robust scale, pooled over every world nest, calls none of them far (from about 25 µm
#: on it does, and names the shots), yet it is three times the tracker's noise
SCATTER = 0.020


@pytest.mark.parametrize(
    ("target", "where"), [("PW2", "world/nests: nest PW2's"), ("origin", "world/origin: the origin SMR's")]
)
def test_a_loose_world_nest_stops_the_world_fit(fixture_copy: Path, target: str, where: str) -> None:
    """Every shot of one nest 20 µm (per coordinate) about its place, the others at the tracker's
    6.5 µm: a loose nest, whose scatter would have become the noise every fit is judged by."""
    key = "world/origin" if target == "origin" else "world/nests"
    df = pose_rows(read_campaign(fixture_copy).sessions[key])
    lines = (
        df.loc[df["target"] == target, "line"].astype(int).tolist()
        if target != "origin"
        else df["line"].astype(int).tolist()
    )
    rng = np.random.default_rng(61)
    shift_lines(fixture_copy / f"{key}.tracker.csv", {line: rng.normal(0.0, SCATTER, 3) for line in lines})
    c = read_campaign(fixture_copy)
    with pytest.raises(WorldError) as info:
        identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    text = str(info.value)
    assert text.startswith(f"{where} "), text
    assert "a loose nest, an SMR not seated, or shots of two different points under one name?" in text


#: smooth straightness errors of the carriage along the guide (mm, of x in [-1, 1] over the
#: travel): a 50 µm bow (the size a hidden robot had, issue 18), an S and a long wave
PROFILES = {
    "bowed by 50 µm": lambda x: 0.050 * (1.0 - x**2),
    "an S of 40 µm": lambda x: 0.040 * (x**3 - x) * 2.6,
    "a wave of 30 µm, 1.5 periods": lambda x: 0.030 * np.sin(1.5 * np.pi * x + 0.4),
    "a wave of 120 µm, 1.5 periods": lambda x: 0.120 * np.sin(1.5 * np.pi * x + 0.4),
}


def _bend_guide(folder: Path, profile, beam_break: float = 0.0) -> list[int]:
    """Move the guide SMR's shots across the guide's line by ``profile`` (along u and, half as
    much, v); with ``beam_break``, the 8th shot also that far (mm) along v. Its lines."""
    from calib.fit import fit_line

    guide = pose_rows(read_campaign(folder).sessions["world/guide"])
    pts = guide[["x", "y", "z"]].to_numpy(float)
    line = fit_line(pts)
    t = (pts - line.point) @ line.direction
    x = 2.0 * (t - t.min()) / (t.max() - t.min()) - 1.0
    shifts = {int(n): profile(xi) * (line.u + 0.5 * line.v) for n, xi in zip(guide["line"], x, strict=True)}
    lines = guide["line"].astype(int).tolist()
    shifts[lines[7]] = shifts[lines[7]] + beam_break * line.v
    shift_lines(folder / "world" / "guide.tracker.csv", shifts)
    return lines


@pytest.mark.parametrize("profile", PROFILES.values(), ids=PROFILES.keys())
def test_a_guide_that_is_not_straight_is_not_refused(fixture_copy: Path, profile) -> None:
    _bend_guide(fixture_copy, profile)
    c = read_campaign(fixture_copy)
    world = identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    assert world.outliers.empty or not (world.outliers["fit"] == "guide path").any()


@pytest.mark.parametrize("profile", PROFILES.values(), ids=PROFILES.keys())
def test_a_beam_break_on_a_bent_guide_is_still_left_out_and_named(fixture_copy: Path, profile) -> None:
    lines = _bend_guide(fixture_copy, profile, beam_break=0.2)
    c = read_campaign(fixture_copy)
    world = identify_world(world_shots(c.sessions, c.config["targets"]), c.smr_radius)
    guide = world.outliers[world.outliers["fit"] == "guide path"]
    assert guide["line"].tolist() == [lines[7]]
