"""The Rerun recording (issue #3 point 5): it verifies, and holds the campaign in Φ_W."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

import calib.report.recording as recording_module
from calib.campaign import pose_rows
from calib.kinematics import forward, to_world
from calib.report.recording import entity, read_entities, write_recording
from calib.rotations import apply
from tests.support.results import EVIL, evil_campaign, write_results


def rerun_cli() -> str | None:
    """The ``rerun`` binary of this environment (beside the interpreter), or on PATH."""
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.is_file() else shutil.which("rerun")


@pytest.fixture(scope="module")
def recording(tmp_path_factory, fixture_result) -> Path:
    root = tmp_path_factory.mktemp("results") / "fixture"
    inputs = write_results(fixture_result, root)
    out = tmp_path_factory.mktemp("reports") / "fixture" / "campaign.rrd"
    inputs["model"].append(root / "model" / "iso_program_calibrated.csv")  # as the workflow lists it
    write_recording(out, fixture_result.campaign.root / "campaign.yaml", inputs)  # the file, or its folder
    return out


@pytest.fixture(scope="module")
def entities(recording):
    return read_entities(recording)


def rows(path: Path, entity_path: str, column: str) -> list[np.ndarray]:
    """Each row of one column of one entity, as ``(k, 3)`` float arrays (points, or strip vertices)."""
    out = []
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path != entity_path:
            continue
        col = chunk.to_record_batch().column(column)
        for cell in col.to_pylist():
            flat = np.asarray(cell, dtype=float).reshape(-1, 3) if cell else np.zeros((0, 3))
            out.append(flat)
    return out


def strips(path: Path, entity_path: str) -> list[np.ndarray]:
    out = []
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path == entity_path:
            for cell in chunk.to_record_batch().column("LineStrips3D:strips").to_pylist():
                out.extend(np.asarray(s, dtype=float) for s in cell)
    return out


def distance_to_polyline(p: np.ndarray, line: np.ndarray) -> float:
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def test_rerun_rrd_verify_accepts_it(recording):
    cli = rerun_cli()
    if cli is None:
        pytest.skip("the rerun CLI is not installed")
    done = subprocess.run(
        [cli, "rrd", "verify", str(recording)],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "verified without error" in done.stdout + done.stderr
    assert [p.name for p in recording.parent.iterdir()] == ["campaign.rrd"]  # no temporary file left


def test_entities_and_counts(entities, fixture_result):
    c, ident = fixture_result.campaign, fixture_result.ident
    for frame in ("W", "L", "0", "0_nominal"):
        e = entities[f"/world/frames/{frame}"]
        assert e["static"] and {"Transform3D:translation", "TransformAxes3D:axis_length"} <= e["columns"]
    assert "ViewCoordinates:xyz" in entities["/world"]["columns"]
    assert "TextDocument:text" in entities["/campaign"]["columns"]
    for key, df in c.sessions.items():
        assert entities[f"/world/tracker/{key}"]["positions"] == len(df)
    circles = [k for k in entities if k.startswith("/world/fits/") and k.endswith("/circle")]
    axes = [k for k in entities if k.startswith("/world/fits/") and k.endswith("/axis")]
    n_estimates = sum(len(a.estimates) for a in ident.axes.values())
    assert len(circles) == len(axes) == n_estimates == 30
    assert "/world/fits/links/m2/E2_N4/circle" in circles
    for m in ("m1", "m2"):
        assert entities[f"/world/joints/{m}"]["positions"] == 5
        assert "Arrows3D:vectors" in entities[f"/world/joints/{m}/axes"]["columns"]
    for model in ("nominal", "calibrated"):
        assert "LineStrips3D:strips" in entities[f"/world/robot/{model}/links"]["columns"]
        assert entities[f"/world/robot/{model}/joints"]["positions"] == 12  # A1 … F2
        shot = entities[f"/world/iso/{model}/shot"]
        assert not shot["static"] and shot["timelines"] == {"pose"} and shot["rows"] == shot["positions"] == 480
        p1 = entities[f"/world/iso/{model}/clusters/P1"]
        assert p1["rows"] == 240 and p1["positions"] == 240 * 241 // 2  # the cluster grows pose by pose
        assert entities[f"/world/iso/{model}/clusters/P9"]["rows"] == 30
        assert entities[f"/world/iso/{model}/barycentres"]["positions"] == 9
        assert entities[f"/iso_error/{model}"]["rows"] == 480
    assert entities["/world/iso/commanded"]["positions"] == 9


def test_one_recording_with_its_default_blueprint(recording):
    reader = RrdReader(recording)
    assert [r.application_id for r in reader.recordings()] == ["medrue_calibration"]
    assert len(reader.blueprints()) == 1  # the default layout: the 3D view of Φ_W, the facts, the ISO errors


def test_shots_are_in_the_world_frame(recording, fixture_result):
    c, ident = fixture_result.campaign, fixture_result.ident
    df = c.sessions["iso/calibrated/s01"]
    (logged,) = rows(recording, "/world/tracker/iso/calibrated/s01", "Points3D:positions")
    expected = apply(ident.world.T_W_L, df[["x", "y", "z"]].to_numpy(float))
    np.testing.assert_allclose(logged, expected, atol=1e-3)  # float32 in the file, reference shots too
    # in Φ_W the calibrated robot lands within a millimetre of the commanded points
    at_pose = ~df["reference"].to_numpy(bool)
    df = pose_rows(df)
    logged, expected = logged[at_pose], expected[at_pose]
    assert np.max(np.linalg.norm(logged - df[["cmd_x", "cmd_y", "cmd_z"]].to_numpy(float), axis=1)) < 1.5
    shots = np.concatenate(rows(recording, "/world/iso/calibrated/shot", "Points3D:positions"))
    np.testing.assert_allclose(shots, expected[np.argsort(df["pose"].to_numpy(), kind="stable")], atol=1e-3)


def test_circles_pass_through_the_shots(recording, fixture_result):
    c, ident = fixture_result.campaign, fixture_result.ident
    T = ident.world.T_W_L
    # a sweep's circle, fitted in Φ_L: every shot of the nest lies on it
    (circle,) = strips(recording, "/world/fits/joints/m2_q4/A2_N1/circle")
    sweep = c.sessions["joints/m2_q4"]
    shots = apply(T, sweep.loc[sweep["target"] == "N1", ["x", "y", "z"]].to_numpy(float))
    assert max(distance_to_polyline(p, circle) for p in shots) < 0.1
    # a link session's circle, fitted in L24's frame and carried by the home pose: N4's home shot lies on it
    (circle,) = strips(recording, "/world/fits/links/m2/E2_N4/circle")
    link = c.sessions["links/m2"]
    home = link[
        np.all(
            np.abs(link[["q1", "q2", "q3", "q4", "q5", "q6"]].to_numpy(float) - c.nominal.home_vector()) < 1e-6, axis=1
        )
    ]
    n4 = apply(T, home.loc[home["target"] == "N4", ["x", "y", "z"]].to_numpy(float))[0]
    assert distance_to_polyline(n4, circle) < 0.2


def test_robot_at_home_under_both_models(recording, fixture_result):
    ident, nominal = fixture_result.ident, fixture_result.campaign.nominal
    for name, model in (("nominal", nominal), ("calibrated", ident.calibrated)):
        (pts,) = rows(recording, f"/world/robot/{name}/joints", "Points3D:positions")
        kin = forward(model, model.home_vector())
        names = sorted(kin.points)
        np.testing.assert_allclose(pts, np.stack([to_world(model, kin.points[n][0]) for n in names]), atol=1e-3)
        (smr,) = rows(recording, f"/world/robot/{name}/smr", "Points3D:positions")
        np.testing.assert_allclose(smr[0], to_world(model, kin.p_S[0]), atol=1e-3)
        five_bar = strips(recording, f"/world/robot/{name}/links")[0]
        np.testing.assert_allclose(five_bar[[0, -1]], pts[[names.index("A1")] * 2], atol=1e-3)  # closed at A1
    # the calibrated model's A and C sit on the combined joint points (identified world frame)
    (joints,) = rows(recording, "/world/joints/m1", "Points3D:positions")
    (robot,) = rows(recording, "/world/robot/calibrated/joints", "Points3D:positions")
    names = sorted(forward(nominal, nominal.home_vector()).points)
    for k, p in ((0, "A1"), (2, "C1")):
        assert np.linalg.norm(joints[k] - robot[names.index(p)]) < 0.05


def test_entity_names_are_escaped_and_the_write_is_atomic(tmp_path, fixture_result, monkeypatch):
    assert entity("world", "tracker", "iso/nominal/s 01") == "world/tracker/iso/nominal/s\\ 01"
    campaign = evil_campaign(fixture_result.campaign.root, tmp_path / "evil")
    inputs = write_results(fixture_result, tmp_path / "results", models=("nominal",))
    out = tmp_path / "out" / "campaign.rrd"
    write_recording(out, campaign, inputs)
    props = read_entities(out)["/__properties"]
    assert "RecordingInfo:name" in props["columns"]
    text = next(c for c in RrdReader(out).store().stream().to_chunks() if c.entity_path == "/campaign")
    assert EVIL in text.to_record_batch().column("TextDocument:text").to_pylist()[0][0]  # plain text, not HTML
    before = out.read_bytes()

    def boom(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(recording_module, "log_iso", boom)  # fail half-way through the logging
    with pytest.raises(RuntimeError, match="boom"):
        write_recording(out, campaign, inputs)
    assert out.read_bytes() == before and [p.name for p in out.parent.iterdir()] == ["campaign.rrd"]


def test_positions_column_type(recording):
    """read_entities counts positions from a list column; guard the layout it relies on."""
    chunk = next(
        c for c in RrdReader(recording).store().stream().to_chunks() if c.entity_path == "/world/iso/commanded"
    )
    col = chunk.to_record_batch().column("Points3D:positions")
    assert isinstance(col.type, (pa.ListType, pa.LargeListType))


def test_tool_shots_and_their_scaled_residuals(recording, entities, fixture_result):
    resid = fixture_result.ident.end_effector.residuals
    assert len(resid) == 80 and not resid["outlier"].any()
    assert entities["/world/tool/shots"]["static"] and entities["/world/tool/shots"]["positions"] == 80
    assert "/world/tool/outliers" not in entities  # none in the fixture
    (shots,) = rows(recording, "/world/tool/shots", "Points3D:positions")
    np.testing.assert_allclose(shots, resid[["x", "y", "z"]].to_numpy(float), atol=1e-3)
    path = f"/world/tool/residuals_x{recording_module.RESIDUAL_SCALE}"
    assert recording_module.RESIDUAL_SCALE == 1000 and path in entities
    (origins,) = rows(recording, path, "Arrows3D:origins")
    (vectors,) = rows(recording, path, "Arrows3D:vectors")
    assert len(origins) == len(vectors) == 80
    np.testing.assert_allclose(origins, resid[["px", "py", "pz"]].to_numpy(float), atol=1e-3)
    np.testing.assert_allclose(vectors, 1000 * resid[["rx", "ry", "rz"]].to_numpy(float), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(origins + vectors / 1000, shots, atol=1e-3)  # from predicted to measured
    text = next(c for c in RrdReader(recording).store().stream().to_chunks() if c.entity_path == "/campaign")
    facts = text.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert "End-effector fit: 80 tool shots of tool/ee1, 0 outlier(s) left out" in facts
    assert "world/tool/residuals_x1000: residual arrows, predicted -> measured, drawn x1000" in facts
    assert "tool/ee1: 92 shots, 80 poses, 12 reference shots" in facts


def test_tool_outliers_in_their_own_colour(tmp_path, fixture_result):
    inputs = write_results(fixture_result, tmp_path / "results", models=("nominal",))
    path = next(p for p in inputs["endeffector"] if p.stem == "residuals")
    resid = pd.read_parquet(path)
    bad = [3, 40, 77]
    resid.loc[bad, "outlier"] = True
    resid.to_parquet(path)
    out = tmp_path / "out" / "campaign.rrd"
    write_recording(out, fixture_result.campaign.root, inputs)
    e = read_entities(out)
    assert e["/world/tool/shots"]["positions"] == 77 and e["/world/tool/outliers"]["positions"] == 3
    (outliers,) = rows(out, "/world/tool/outliers", "Points3D:positions")
    np.testing.assert_allclose(outliers, resid.loc[bad, ["x", "y", "z"]].to_numpy(float), atol=1e-3)
    (vectors,) = rows(out, f"/world/tool/residuals_x{recording_module.RESIDUAL_SCALE}", "Arrows3D:vectors")
    assert len(vectors) == 77  # an outlier's residual is not drawn (it may be metres long once scaled)
    chunk = next(c for c in RrdReader(out).store().stream().to_chunks() if c.entity_path == "/world/tool/outliers")
    colours = chunk.to_record_batch().column("Points3D:colors").to_pylist()[0]
    shots = next(c for c in RrdReader(out).store().stream().to_chunks() if c.entity_path == "/world/tool/shots")
    assert colours != shots.to_record_batch().column("Points3D:colors").to_pylist()[0]
    cli = rerun_cli()
    if cli is not None:
        done = subprocess.run(
            [cli, "rrd", "verify", str(out)],
            check=False,
            capture_output=True,
            text=True,
            timeout=120,
            stdin=subprocess.DEVNULL,
        )
        assert done.returncode == 0, done.stdout + done.stderr
