"""Parquet artifacts with their provenance (ARCHITECTURE.md, "Artifacts").

Every table the workflow writes under ``results/`` is a Parquet file whose schema metadata
holds exactly one key, :data:`KEY` (``medrue.provenance``), a JSON object::

    {"schema": 1,                      # version of this layout
     "stage": "world",                 # the stage that wrote it
     "code_version": "0.1.0+bbb51fa",  # calib.__version__ + git describe (or +unknown)
     "created": "2026-05-04T09:12:33Z",
     "inputs": {"results/fixture/ingest/world/nests.parquet": "<sha256>", ...},
     "params": {...},                  # what the stage was told besides its inputs
     "units": {"x": "mm", "pose": "", ...}}   # one entry for every column

Writes are atomic: the table is written to a temporary file next to the target, then
renamed over it (``os.replace``), so a failed or interrupted stage never leaves a
half-written artifact behind.

Unit strings: ``"mm"``, ``"deg"``, ``"rad"``, ``"mm2"`` …, ``""`` for dimensionless
columns and text. Tables whose rows carry values of different units (the parameter
table, the world frame) have a ``unit`` column; their value columns are marked
``"[unit]"`` (the row's unit) and covariance columns ``"[unit]*mm"`` and so on.
"""

from __future__ import annotations

import datetime as dt
import functools
import hashlib
import json
import math
import os
import subprocess
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

#: anything open() takes as a file name
StrPath = str | os.PathLike[str]

__all__ = [
    "KEY",
    "SCHEMA_VERSION",
    "ArtifactError",
    "code_version",
    "file_sha256",
    "input_name",
    "read_provenance",
    "read_table",
    "write_table",
    "write_text",
]

KEY = "medrue.provenance"
SCHEMA_VERSION = 1
_CHUNK = 1 << 20


class ArtifactError(ValueError):
    """An artifact that cannot be written or read as specified."""


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``calib.__version__`` plus ``git describe --always --dirty`` of the source tree, if any."""
    from calib import __version__

    here = Path(__file__).resolve().parent
    try:
        done = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
        describe = done.stdout.strip() if done.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        describe = ""
    return f"{__version__}+{describe or 'unknown'}"


def file_sha256(path: StrPath) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def input_name(path: StrPath) -> str:
    """How a file is named in ``inputs``: relative to the working directory (the project
    root when the workflow runs) if it is below it, else its absolute path; always ``/``."""
    absolute = Path(os.path.abspath(path))
    cwd = Path.cwd()
    return absolute.relative_to(cwd).as_posix() if absolute.is_relative_to(cwd) else absolute.as_posix()


def _jsonable(value: Any) -> Any:
    """Plain JSON values (numpy scalars and arrays, paths, tuples included); NaN becomes null."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        items = sorted(value) if isinstance(value, (set, frozenset)) else value
        return [_jsonable(v) for v in items]
    if isinstance(value, Path):
        return value.as_posix()
    if hasattr(value, "tolist"):  # numpy scalar or array
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    raise ArtifactError(f"params: {value!r} ({type(value).__name__}) is not JSON-serialisable")


def _temporary(path: Path) -> Path:
    # Same folder (so os.replace is a rename on one file system), hidden, unique per process,
    # keeping the suffix last so that tools which look at it still recognise the file.
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


def _replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def provenance(
    *, stage: str, inputs: Iterable[StrPath], params: Mapping[str, Any], units: Mapping[str, str]
) -> dict[str, Any]:
    """The provenance record of an artifact (the inputs are hashed now)."""
    return {
        "schema": SCHEMA_VERSION,
        "stage": str(stage),
        "code_version": code_version(),
        "created": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
        "inputs": {input_name(p): file_sha256(p) for p in sorted(set(map(str, inputs)))},
        "params": _jsonable(dict(params)),
        "units": {str(k): str(v) for k, v in units.items()},
    }


def write_table(
    df: pd.DataFrame,
    path: StrPath,
    *,
    stage: str,
    inputs: Iterable[StrPath],
    params: Mapping[str, Any],
    units: Mapping[str, str],
) -> Path:
    """Write ``df`` as a Parquet artifact with its provenance, atomically.

    Parameters
    ----------
    df : DataFrame
        The table; its index is not written (reset it first if it means something).
    path : str or Path
        Target file; its folder is created if needed.
    stage : str
        Name of the stage writing it.
    inputs : iterable of path
        Every file the stage read; each is hashed (SHA-256) into the metadata.
    params : mapping
        The stage's parameters (JSON-serialisable: numbers, text, lists, mappings).
    units : mapping
        Unit of every column of ``df`` (``""`` when dimensionless); exactly the columns.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ArtifactError
        If ``units`` misses a column or names one that is not there, or if a column name is
        not text, or a parameter cannot be written as JSON.
    """
    path = Path(path)
    columns = [str(c) for c in df.columns]
    if len(set(columns)) != len(columns) or any(not isinstance(c, str) for c in df.columns):
        raise ArtifactError(f"{path}: column names must be unique text, got {list(df.columns)!r}")
    missing = [c for c in columns if c not in units]
    extra = [c for c in units if c not in columns]
    if missing or extra:
        raise ArtifactError(
            f"{path}: units must name every column exactly"
            + (f"; no unit for {missing}" if missing else "")
            + (f"; unit for unknown column(s) {extra}" if extra else "")
        )
    record = provenance(stage=stage, inputs=inputs, params=params, units={c: units[c] for c in columns})
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({KEY: json.dumps(record, ensure_ascii=False, sort_keys=True)})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    try:
        pq.write_table(table, tmp)
        _replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text(text: str, path: StrPath) -> Path:
    """Write a text file (model YAML, controller program CSV) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        _replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_table(path: StrPath) -> pd.DataFrame:
    """An artifact as a DataFrame (pyarrow reader, default index)."""
    return pq.read_table(path).to_pandas()


def read_provenance(path: StrPath) -> dict[str, Any]:
    """The ``medrue.provenance`` record of an artifact.

    Raises
    ------
    ArtifactError
        If the file has no such record (not written by :func:`write_table`) or a newer
        schema version than this code reads.
    """
    metadata = pq.read_schema(path).metadata or {}
    raw = metadata.get(KEY.encode())
    if raw is None:
        raise ArtifactError(f"{path}: no {KEY} metadata (not a calib artifact)")
    record = json.loads(raw)
    if record.get("schema") != SCHEMA_VERSION:
        raise ArtifactError(f"{path}: provenance schema {record.get('schema')!r}, this code reads {SCHEMA_VERSION}")
    return record
