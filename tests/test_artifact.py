"""calib.artifact: Parquet artifacts with provenance, written atomically."""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import calib
from calib import artifact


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
