"""calib.artifact: Parquet artifacts with provenance, written atomically."""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import hypothesis.extra.numpy as hnp
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import calib
from calib import artifact, list_columns, schemas
from calib.campaign import COLUMNS as SESSION_COLUMNS
from calib.campaign import ISO_COLUMNS, iso_settings
from calib.campaign import UNITS as SESSION_UNITS
from calib.error_maps import ErrorMaps, GuideMap, JointMap
from calib.fit.robust import OUTLIER_UNITS, outlier_table
from calib.identify.axes import SessionAxes
from calib.identify.error_maps import maps_table
from calib.identify.fit_quality import fit_quality, to_table
from calib.identify.joints import JointPoints
from calib.identify.lack_of_fit import lack_of_fit, tool_rows
from calib.identify.parameters import COLUMNS as PARAMETER_COLUMNS
from calib.identify.stations import Station
from calib.identify.tool_names import COV_NAMES
from calib.identify.world import VECTOR, WorldFrame
from calib.iso.acceptance import verdict
from calib.iso.assess import assess
from calib.iso.metrics import METRIC_COLUMNS
from calib.iso.shots import directions, iso_shots
from calib.iso.uncertainty import UNCERTAINTY_COLUMNS
from calib.iso.validation import validate_runs
from calib.uncertainty.map import uncertainty_map
from tests.support.campaigns import budget_of


@pytest.fixture
def table() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "session": ["joints/m2_q4", "joints/m2_q4", "joints/m2_q4"],
            "pose": np.array([1, 2, 3], dtype=np.int64),
            "x": [1.5, -2.25, 1e-9],
            "sigma": [0.01, np.nan, 0.02],
        }
    )


UNITS = {"session": "", "pose": "", "x": "mm", "sigma": "mm"}


@pytest.fixture
def inputs(tmp_path: Path) -> list[Path]:
    a = tmp_path / "in" / "a.tracker.csv"
    b = tmp_path / "in" / "b.yaml"
    a.parent.mkdir()
    a.write_bytes(b"pose,target,x,y,z\n1,N1,1,2,3\n")
    b.write_text("robot: MedRUE\n", encoding="utf-8")
    return [a, b]


def test_round_trip_pandas_and_pyarrow(tmp_path, table, inputs, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "c" / "t.parquet"
    params = {
        "min_arc_deg": np.float64(20.0),
        "nests": {"m2": {"L21": ["N1", "N2"]}},
        "keys": ("a", "b"),
        "missing": float("nan"),
    }
    artifact.write_table(table, out, stage="test", inputs=inputs, params=params, units=UNITS)

    back = artifact.read_table(out)
    pd.testing.assert_frame_equal(back, table, check_dtype=False)
    assert back["pose"].dtype == np.int64 and back["x"].dtype == np.float64
    assert np.isnan(back["sigma"].iloc[1])
    via_pandas = pd.read_parquet(out)
    pd.testing.assert_frame_equal(via_pandas, table, check_dtype=False)
    via_arrow = pq.read_table(out)
    assert via_arrow.column_names == list(table.columns)
    assert via_arrow.column("x").to_pylist() == [1.5, -2.25, 1e-9]

    # exactly one namespaced metadata key, JSON, versioned
    metadata = pq.read_schema(out).metadata
    assert set(metadata) == {b"medrue.provenance"}
    record = json.loads(metadata[b"medrue.provenance"])
    assert record == artifact.read_provenance(out)
    assert record["schema"] == 1
    assert record["stage"] == "test"
    assert record["code_version"].startswith(calib.__version__ + "+")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", record["created"])
    assert record["params"] == {
        "min_arc_deg": 20.0,
        "nests": {"m2": {"L21": ["N1", "N2"]}},
        "keys": ["a", "b"],
        "missing": None,
    }
    assert record["units"] == UNITS

    # the inputs, named relative to the working directory, with their SHA-256
    assert set(record["inputs"]) == {"in/a.tracker.csv", "in/b.yaml"}
    for name, digest in record["inputs"].items():
        assert digest == hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()
    # nothing left next to the artifact
    assert sorted(p.name for p in out.parent.iterdir()) == ["t.parquet"]


def test_input_outside_working_directory_is_absolute(tmp_path, table, inputs, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    out = artifact.write_table(table, "t.parquet", stage="s", inputs=inputs, params={}, units=UNITS)
    names = set(artifact.read_provenance(out)["inputs"])
    assert names == {Path(os.path.abspath(p)).as_posix() for p in inputs}


@pytest.mark.parametrize(
    "units, message",
    [
        ({"session": "", "pose": "", "x": "mm"}, r"no unit for \['sigma'\]"),
        ({**UNITS, "y": "mm"}, r"unit for unknown column\(s\) \['y'\]"),
    ],
)
def test_units_must_name_every_column(tmp_path, table, units, message):
    out = tmp_path / "t.parquet"
    with pytest.raises(artifact.ArtifactError, match=message):
        artifact.write_table(table, out, stage="s", inputs=[], params={}, units=units)
    assert not out.exists()


def test_failed_write_leaves_previous_artifact_and_no_temporary(tmp_path, table, monkeypatch):
    out = tmp_path / "t.parquet"
    artifact.write_table(table, out, stage="first", inputs=[], params={}, units=UNITS)
    before = out.read_bytes()

    def broken(tbl, where, **kwargs):
        Path(where).write_bytes(b"PAR1 half a file")
        raise OSError("disk full")

    monkeypatch.setattr(artifact.pq, "write_table", broken)
    with pytest.raises(OSError, match="disk full"):
        artifact.write_table(table.head(1), out, stage="second", inputs=[], params={}, units=UNITS)
    assert out.read_bytes() == before
    assert artifact.read_provenance(out)["stage"] == "first"
    assert sorted(os.listdir(tmp_path)) == ["t.parquet"]


def test_failed_write_of_new_artifact_leaves_nothing(tmp_path, table):
    out = tmp_path / "sub" / "t.parquet"
    with pytest.raises(artifact.ArtifactError, match="not JSON-serialisable"):
        artifact.write_table(table, out, stage="s", inputs=[], params={"model": object()}, units=UNITS)
    assert not out.exists()
    assert not out.parent.exists() or not any(out.parent.iterdir())


def test_read_provenance_of_a_foreign_parquet_file(tmp_path, table):
    out = tmp_path / "plain.parquet"
    table.to_parquet(out)
    with pytest.raises(artifact.ArtifactError, match=r"no medrue\.provenance metadata"):
        artifact.read_provenance(out)


def test_write_text_is_atomic_and_exact(tmp_path):
    out = tmp_path / "m" / "calibrated.yaml"
    artifact.write_text("robot: MedRUE\nµ: 1\n", out)
    assert out.read_text(encoding="utf-8") == "robot: MedRUE\nµ: 1\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["calibrated.yaml"]


def test_code_version_without_git(monkeypatch):
    artifact.code_version.cache_clear()

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(artifact.subprocess, "run", no_git)
    try:
        assert artifact.code_version() == f"{calib.__version__}+unknown"
    finally:
        artifact.code_version.cache_clear()


# --------------------------------------------------------------------------------------
# Declared schemas (calib.schemas): every kind, from a real fixture result
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fixture_tables(fixture_result) -> dict[str, pd.DataFrame]:
    """One table of every kind, as the stages build them from the fixture campaign."""
    c, ident = fixture_result.campaign, fixture_result.ident
    fit = ident.end_effector
    station = max(ident.stations.values(), key=lambda s: s.n_reference)  # the fixture registers none
    axes = ident.axes["joints/m1_q2"]
    # the fixture's shots are all clean: one planted row, as the rule writes them
    outliers = outlier_table(
        [
            {
                "session": "joints/m1_q2",
                "line": 73,
                "pose": 11,
                "target": "M1N2",
                "fit": "circle of M1N2",
                "residual": 0.52,
                "threshold": 0.033,
                "sigmas": 84.1,
                "p": 0.0,
            }
        ]
    )
    iso = {k: df for k, df in c.sessions.items() if k.startswith("iso/nominal/")}
    calibrated = {k: df for k, df in c.sessions.items() if k.startswith("iso/calibrated/")}
    budget, noise = budget_of(fixture_result)
    return {
        "session": c.sessions["joints/m1_q2"],
        "iso_session": c.sessions["iso/nominal/s01"],
        "station": station.to_table(),
        "world": ident.world.to_table(),
        "outliers": outliers.reset_index(drop=True),
        "axes": axes.to_table(),
        "axes_residuals": axes.residuals.reset_index(drop=True),
        "joints": ident.joints["m1"].to_table(),
        "joint_estimates": ident.joints["m1"].estimates,
        "parameters": ident.parameters,
        "endeffector_parameters": fit.parameter_rows(c.nominal),
        "endeffector_residuals": fit.residuals.reset_index(drop=True),
        "endeffector_identifiability": fit.identifiability_table(),
        "endeffector_combinations": fit.combinations(),
        # the fixture's robot is its model (no map): a planted one, as the stage writes it
        "endeffector_maps": maps_table(
            ErrorMaps(
                GuideMap(0.0, 210.0, 0.0, x=(0.0, 0.002), y=(0.0, 0.01, -0.004), z=(0.0, 0.0, 0.006)),
                {"q2": JointMap(-20.0, (0.002,), (-0.001,), (-20.0, 110.0))},
            ),
            np.diag(np.full(6, 1e-6)),
        ),
        "fit_quality": to_table(
            fit_quality({k: a.to_table() for k, a in ident.axes.items()}, [j.estimates for j in ident.joints.values()])
        ),
        "endeffector_lack_of_fit": lack_of_fit(
            fit.maps, fit.map_cov, ident.maps, dict(c.nominal.home), tool_rows(fit.residuals, fit.map_shift)
        ),
        "iso": assess(ident.world, iso, "nominal"),
        "iso_shots": iso_shots(ident.world, iso, "nominal"),
        "iso_directions": directions(iso_shots(ident.world, iso, "nominal"), "nominal"),
        "budget": budget.to_table({"unmodelled": "test"}, [("sigma_r", "mm", noise.sigma_r, "test")]),
        "uncertainty_map": uncertainty_map(ident.calibrated, budget, iso_settings(c.config), counts=(3, 2, 2)),
        "verdict": verdict(assess(ident.world, calibrated, "calibrated")).to_table(),
        "validate_session": c.sessions["validate/v01"],
        "validation": validate_runs(
            ident.world, {"validate/v01": c.sessions["validate/v01"]}, ident.stations, ident.calibrated, budget
        ),
    }


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("name", schemas.KIND_NAMES)
def test_every_kind_round_trips_with_units_and_list_lengths(tmp_path, fixture_tables, name):
    k = schemas.kind(name)
    df = fixture_tables[name]
    assert len(df) > 0
    out = artifact.write_table(df, tmp_path / f"{name}.parquet", kind=name, stage="test", inputs=[], params={})
    back = artifact.read_table(out, name)

    assert list(back.columns) == k.columns
    lists = [f for f in k.schema if pa.types.is_fixed_size_list(f.type)]
    scalars = [c for c in k.columns if c not in {f.name for f in lists}]
    pd.testing.assert_frame_equal(back[scalars], df[scalars].reset_index(drop=True), check_dtype=False)
    for f in lists:  # bit for bit, NaN and null (-> NaN row) included
        n = f.type.list_size
        np.testing.assert_array_equal(
            _bits(artifact.list_to_array(back[f.name], n)), _bits(artifact.list_to_array(df[f.name], n))
        )
        assert [c is None for c in back[f.name]] == [list_columns.is_null(c) for c in df[f.name]]

    arrow = pq.read_table(out)
    assert arrow.schema.equals(k.schema, check_metadata=False)
    record = artifact.read_provenance(out)
    assert (record["kind"], record["kind_version"]) == (name, k.version)
    for f in arrow.schema:
        assert f.metadata[b"unit"].decode() == record["units"][f.name] == k.units[f.name]
        if f in lists or pa.types.is_fixed_size_list(f.type):
            lengths = pa.compute.list_value_length(arrow.column(f.name)).to_pylist()
            assert set(lengths) <= {f.type.list_size, None}
            units = f.metadata[b"unit"].decode()
            assert not units.startswith('["') or len(json.loads(units)) == f.type.list_size


def test_known_units_of_the_list_columns():
    units = {name: k.units for name, k in schemas.kinds().items()}
    T = json.loads(units["station"]["T_L0_Ls"])
    assert T[3] == T[7] == T[11] == "mm" and T[0] == T[15] == "" and len(T) == 16
    cov = json.loads(units["station"]["cov"])
    assert (cov[0], cov[3], cov[18], cov[21], cov[35]) == ("mm2", "mm*rad", "mm*rad", "rad2", "rad2")
    assert units["axes"]["centre"] == "mm" and units["axes"]["normal"] == "" and units["joints"]["cov"] == "mm2"
    world = json.loads(units["world"]["cov"])
    assert world == ["[unit]*mm"] * 3 + ["[unit]*deg"] * 3 + ["[unit]*mm"] * 3 + ["[unit]*rad"] * 3
    assert json.loads(units["joints"]["dworld"]) == [""] * 3 + ["mm/deg"] * 3 + [""] * 3 + ["mm/rad"] * 3
    ee = json.loads(units["endeffector_parameters"]["cov"])
    assert ee[COV_NAMES.index("b_q1")] == "[unit]*mm" and ee[COV_NAMES.index("dq6")] == "[unit]*deg"
    assert units["world"]["value"] == units["parameters"]["identified"] == schemas.ROW
    unit_field = schemas.kind("world").schema.field("unit")
    assert unit_field.metadata[b"role"] == b"row unit"


def test_vocabularies_agree_with_the_schemas():
    assert schemas.kind("parameters").columns == list(PARAMETER_COLUMNS)
    assert schemas.kind("iso").columns == [*METRIC_COLUMNS, *UNCERTAINTY_COLUMNS]
    assert schemas.kind("outliers").units == dict(OUTLIER_UNITS)
    assert schemas.kind("session").columns == list(SESSION_COLUMNS)
    assert schemas.kind("iso_session").units == {c: SESSION_UNITS[c] for c in ISO_COLUMNS}


@pytest.mark.parametrize(
    "path, name",
    [
        ("results/c/ingest/world/nests.parquet", "session"),
        ("results/c/ingest/iso/nominal/s01.parquet", "iso_session"),
        ("results/c/ingest/iso/nominal/s01.station.parquet", "station"),
        ("results/c/ingest/joints/m2_q4.station.parquet", "station"),
        ("results/c/world.parquet", "world"),
        ("results/c/world.outliers.parquet", "outliers"),
        ("results/c/axes/links/m1.outliers.parquet", "outliers"),
        ("results/c/axes/links/m1.residuals.parquet", "axes_residuals"),
        ("results/c/axes/joints/m1_q2.parquet", "axes"),
        ("results/c/joints/m1.estimates.parquet", "joint_estimates"),
        ("results/c/joints/m1.parquet", "joints"),
        ("results/c/lengths/m2.parquet", "parameters"),
        ("results/c/model/parameters.parquet", "parameters"),
        ("results/c/endeffector/parameters.parquet", "endeffector_parameters"),
        ("results/c/endeffector/combinations.parquet", "endeffector_combinations"),
        ("results/c/iso/calibrated.parquet", "iso"),
        ("results/c/model/calibrated.parquet", None),
    ],
)
def test_kind_for_path(path, name):
    found = schemas.kind_for_path(path)
    assert (found.name if found else None) == name


def test_wrong_list_length_is_named_exactly(tmp_path, fixture_tables):
    df = fixture_tables["station"].copy()
    df.at[0, "T_L0_Ls"] = np.arange(15.0)
    out = tmp_path / "s.station.parquet"
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.write_table(df, out, kind="station", stage="test", inputs=[], params={})
    assert str(err.value) == (
        f"{out}: column 'T_L0_Ls', row 0: 15 values, expected 16 (T_L0_Ls (4, 4), row-major: p_L0 = T_L0_Ls @ p_Ls)"
    )
    assert not out.exists()


def test_wrong_columns_and_types_are_named_exactly(tmp_path, fixture_tables):
    df = fixture_tables["endeffector_combinations"]
    out = tmp_path / "combinations.parquet"
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.write_table(
            df.rename(columns={"std": "sigma"}), out, kind="endeffector_combinations", stage="t", inputs=[], params={}
        )
    assert str(err.value) == (
        f"{out}: not a endeffector_combinations table (schema endeffector_combinations v1, columns "
        "['combination', 'unit', 'value', 'std']); missing column(s) ['std']; unexpected column(s) ['sigma']"
    )
    with pytest.raises(artifact.ArtifactError, match=r"column 'value': expected double, found large_string"):
        artifact.write_table(
            df.assign(value="one"), out, kind="endeffector_combinations", stage="t", inputs=[], params={}
        )
    with pytest.raises(artifact.ArtifactError, match=r"units come from the endeffector_combinations schema"):
        artifact.write_table(df, out, kind="endeffector_combinations", stage="t", inputs=[], params={}, units={})
    assert not out.exists()


def test_an_older_artifact_is_refused(tmp_path, fixture_result):
    """world.parquet as it was before the schemas: 12 scalar covariance columns."""
    frame = fixture_result.ident.world
    old = frame.to_table().drop(columns=["cov"])
    for j, name in enumerate(VECTOR):
        old[f"cov_{name}"] = np.r_[frame.cov[:, j], np.full(len(old) - len(VECTOR), np.nan)]
    out = tmp_path / "results" / "c" / "world.parquet"
    artifact.write_table(old, out, stage="world", inputs=[], params={}, units=dict.fromkeys(old.columns, ""))
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.read_table(out, "world")
    assert str(err.value).startswith(f"{out}: not a world table (schema world v1, columns ")
    assert str(err.value).endswith(
        "; missing column(s) ['cov']; unexpected column(s) " + str([f"cov_{n}" for n in VECTOR])
    )
    # the same through the path's kind, without naming it
    with pytest.raises(artifact.ArtifactError, match="not a world table"):
        artifact.read_table(out)


def test_another_schema_version_or_kind_is_refused(tmp_path, fixture_tables):
    out = artifact.write_table(
        fixture_tables["iso"], tmp_path / "nominal.parquet", kind="iso", stage="t", inputs=[], params={}
    )
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.read_table(out, "world")
    assert str(err.value) == f"{out}: a iso artifact, expected world"
    table = pq.read_table(out)
    record = json.loads(table.schema.metadata[artifact.KEY.encode()]) | {"kind_version": 0}
    pq.write_table(table.replace_schema_metadata({artifact.KEY: json.dumps(record)}), out)
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.read_table(out)
    assert str(err.value) == (
        f"{out}: written with schema iso v0, this code reads iso v2; run the workflow again to rewrite it"
    )


def test_plain_parquet_of_a_kind_is_checked_and_cast(tmp_path, fixture_result):
    """What pandas writes (variable-length lists, no provenance) reads as the declared schema."""
    table = fixture_result.ident.joints["m2"].to_table()
    out = tmp_path / "joints" / "m2.parquet"
    out.parent.mkdir()
    table.to_parquet(out)
    assert pa.types.is_list(pq.read_schema(out).field("cov").type)
    back = artifact.read_table(out, "joints")
    np.testing.assert_array_equal(artifact.list_to_array(back["cov"], 10), fixture_result.ident.joints["m2"].cov)
    short = table.assign(normal=[np.zeros(2)] * len(table))
    short.to_parquet(out)
    with pytest.raises(artifact.ArtifactError) as err:
        artifact.read_table(out, "joints")
    assert str(err.value) == (
        f"{out}: column 'normal', row 0: 2 values, expected fixed_size_list<item: double>[3] "
        "(mean axis direction of the row's joint in Φ_0 (x, y, z))"
    )


def test_result_objects_round_trip_through_their_artifacts(tmp_path, fixture_result):
    ident = fixture_result.ident
    out = artifact.write_table(ident.world.to_table(), tmp_path / "world.parquet", stage="t", inputs=[], params={})
    world = WorldFrame.from_table(artifact.read_table(out))
    assert _bits(world.cov).tolist() == _bits(ident.world.cov).tolist()
    assert _bits(world.T_W_L).tolist() == _bits(ident.world.T_W_L).tolist()
    assert world.params == dict(ident.world.params) and world.stats == dict(ident.world.stats)
    for key, axes in ident.axes.items():
        p = artifact.write_table(axes.to_table(), tmp_path / "axes" / f"{key}.parquet", stage="t", inputs=[], params={})
        back = SessionAxes.from_tables(artifact.read_table(p), axes.residuals)
        for a, b in zip(back.estimates, axes.estimates, strict=True):
            assert (a.session, a.joint, a.nest, a.frame, a.n_points) == (
                b.session,
                b.joint,
                b.nest,
                b.frame,
                b.n_points,
            )
            for x, y in ((a.centre, b.centre), (a.normal, b.normal), (a.cov, b.cov)):
                np.testing.assert_array_equal(x, y)
            assert (a.home is None) == (b.home is None)
            if a.home is not None:
                np.testing.assert_array_equal(a.home, b.home)
    for m, jp in ident.joints.items():
        p = artifact.write_table(jp.to_table(), tmp_path / "joints" / f"{m}.parquet", stage="t", inputs=[], params={})
        back_jp = JointPoints.from_tables(artifact.read_table(p), jp.estimates)
        for name in ("yz", "cov", "normals", "d_world"):
            np.testing.assert_array_equal(getattr(back_jp, name), getattr(jp, name))
    for key, station in ident.stations.items():
        p = artifact.write_table(
            station.to_table(), tmp_path / "ingest" / f"{key}.station.parquet", stage="t", inputs=[], params={}
        )
        back_st = Station.from_table(artifact.read_table(p))
        np.testing.assert_array_equal(back_st.T_L0_Ls, station.T_L0_Ls)
        np.testing.assert_array_equal(back_st.cov, station.cov)
        drift = {k: round(v, 4) for k, v in station.drift.items()}  # written as text to 0.1 µm
        assert (back_st.session, back_st.status, back_st.drift) == (station.session, station.status, drift)


_FLOATS = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)


@settings(max_examples=40, deadline=None)
@given(
    rows=st.integers(1, 4).flatmap(
        lambda n: st.tuples(
            hnp.arrays(np.float64, (n, 3), elements=_FLOATS),
            hnp.arrays(np.float64, (n, 36), elements=_FLOATS),
            hnp.arrays(np.float64, (n, 9), elements=_FLOATS),
            st.lists(st.booleans(), min_size=n, max_size=n),
        )
    )
)
def test_list_columns_round_trip_bit_exactly(tmp_path_factory, rows):
    centre, cov, home, no_home = rows
    n = len(centre)
    table = pd.DataFrame(
        {
            "session": ["joints/m1_q2"] * n,
            "joint": "A1",
            "nest": "N1",
            "frame": "home",
            "n_points": np.arange(n, dtype=np.int64),
            "rms": 0.001,
            "arc_deg": 90.0,
            "radius": 100.0,
            "centre": artifact.array_to_list(centre),
            "normal": artifact.array_to_list(-centre),
            "home_sigma": 0.002,
            "cov": artifact.array_to_list(cov),
            "home": artifact.array_to_list(home, null=no_home),
        }
    )
    out = tmp_path_factory.mktemp("bits") / "m1_q2.parquet"
    artifact.write_table(table, out, kind="axes", stage="t", inputs=[], params={})
    back = artifact.read_table(out, "axes")
    assert _bits(artifact.list_to_array(back["centre"], 3)).tolist() == _bits(centre).tolist()
    assert _bits(artifact.list_to_array(back["normal"], 3)).tolist() == _bits(-centre).tolist()
    assert _bits(artifact.list_to_array(back["cov"], 36)).tolist() == _bits(cov).tolist()
    assert [c is None for c in back["home"]] == no_home
    kept = ~np.array(no_home)
    assert _bits(artifact.list_to_array(back["home"], 9)[kept]).tolist() == _bits(home[kept]).tolist()


@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=2, max_dims=2, max_side=6), elements=_FLOATS))
def test_array_to_list_and_back_is_exact(a):
    assert _bits(artifact.list_to_array(artifact.array_to_list(a), a.shape[1])).tolist() == _bits(a).tolist()


# --------------------------------------------------------------------------------------
# The one atomic writer
# --------------------------------------------------------------------------------------


def test_atomic_path_is_hidden_beside_the_target_and_removed_on_failure(tmp_path):
    out = tmp_path / "reports" / "campaign.rrd"
    seen = []
    with pytest.raises(RuntimeError, match="broken writer"):
        with artifact.atomic_path(out) as tmp:
            seen.append(tmp)
            tmp.write_bytes(b"half")
            raise RuntimeError("broken writer")
    (tmp,) = seen
    assert tmp.parent == out.parent and tmp.name.startswith(".campaign.tmp") and tmp.suffix == ".rrd"
    assert not out.exists() and not any(out.parent.iterdir())
    with pytest.raises(artifact.ArtifactError, match="the writer produced no file"):
        artifact.atomic_write(out, lambda tmp: None)
    assert artifact.atomic_write(out, lambda tmp: tmp.write_bytes(b"rrd")) == out
    assert out.read_bytes() == b"rrd" and sorted(p.name for p in out.parent.iterdir()) == ["campaign.rrd"]


def test_the_other_writers_are_the_atomic_one(tmp_path, monkeypatch, nominal):
    """save_model and the report's atomic_output write through calib.files.atomic_path."""
    from calib import files
    from calib.model import load_model, save_model
    from calib.report import atomic_output

    used = []
    real = files.atomic_path

    def spy(path, suffix=None):
        used.append(Path(path).name)
        return real(path, suffix)

    monkeypatch.setattr(files, "atomic_path", spy)
    save_model(nominal, tmp_path / "m.yaml", header="h")
    with atomic_output(tmp_path / "r.html") as tmp:
        tmp.write_text("<html>", encoding="utf-8")
    assert used == ["m.yaml", "r.html"]
    assert load_model(tmp_path / "m.yaml") == nominal
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.yaml", "r.html"]
