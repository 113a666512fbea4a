"""Parquet artifacts with their schema and provenance (ARCHITECTURE.md, "Artifacts").

Every table the workflow writes under ``results/`` is a Parquet file of one declared kind
(:mod:`calib.schemas`: columns, arrow types, the unit of each field in its field metadata)
whose schema metadata holds exactly one key, :data:`KEY` (``medrue.provenance``), a JSON
object::

    {"schema": 1,                      # version of this layout
     "kind": "world",                  # the artifact kind (calib.schemas) ...
     "kind_version": 1,                # ... and the version of its schema
     "stage": "world",                 # the stage that wrote it
     "code_version": "0.1.0+bbb51fa",  # calib.__version__ + git describe (or +unknown)
     "created": "2026-05-04T09:12:33Z",
     "inputs": {"results/fixture/ingest/world/nests.parquet": "<sha256>", ...},
     "params": {...},                  # what the stage was told besides its inputs
     "units": {"value": "[unit]", "quantity": "", ...}}   # one entry per column, from the schema

Writes are atomic (:func:`atomic_path`, the one helper for every file the workflow writes):
the file is written to a hidden temporary file next to the target, synced, then renamed over
it (``os.replace``), so a failed or interrupted stage never leaves a half-written file behind.

Unit strings are those of :mod:`calib.schemas`: ``"mm"``, ``"deg"``, ``"rad"``, ``"mm2"`` …,
``""`` for dimensionless columns and text, ``"[unit]"`` for the row's ``unit`` column, a JSON
array for a list column whose elements have different units.
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import math
import subprocess
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from calib import schemas
from calib.files import ArtifactError, StrPath, atomic_path, atomic_write, file_sha256, input_name, write_text
from calib.schemas import array_to_list, list_to_array

__all__ = [
    "KEY",
    "SCHEMA_VERSION",
    "ArtifactError",
    "array_to_list",
    "atomic_path",
    "atomic_write",
    "code_version",
    "file_sha256",
    "input_name",
    "list_to_array",
    "read_provenance",
    "read_table",
    "write_table",
    "write_text",
]

KEY = "medrue.provenance"
SCHEMA_VERSION = 1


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


def provenance(
    *,
    stage: str,
    inputs: Iterable[StrPath],
    params: Mapping[str, Any],
    units: Mapping[str, str],
    kind: schemas.Kind | None = None,
) -> dict[str, Any]:
    """The provenance record of an artifact (the inputs are hashed now)."""
    record: dict[str, Any] = {"schema": SCHEMA_VERSION}
    if kind is not None:
        record |= {"kind": kind.name, "kind_version": kind.version}
    return record | {
        "stage": str(stage),
        "code_version": code_version(),
        "created": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
        "inputs": {input_name(p): file_sha256(p) for p in sorted(set(map(str, inputs)))},
        "params": _jsonable(dict(params)),
        "units": {str(k): str(v) for k, v in units.items()},
    }


def _untyped(df: pd.DataFrame, path: Path, units: Mapping[str, str]) -> pa.Table:
    """A table of no declared kind (a test's or a tool's), with its units given column by column."""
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
    return pa.Table.from_pandas(df, preserve_index=False)


def write_table(
    df: pd.DataFrame,
    path: StrPath,
    *,
    kind: str | schemas.Kind | None = None,
    stage: str,
    inputs: Iterable[StrPath],
    params: Mapping[str, Any],
    units: Mapping[str, str] | None = None,
) -> Path:
    """Write ``df`` as a Parquet artifact of its kind, with its provenance, atomically.

    Parameters
    ----------
    df : DataFrame
        The table: exactly the kind's columns (in any order; written in the schema's), list
        columns as cells of n numbers (None for a null cell). Its index is not written.
    path : str or Path
        Target file; its folder is created if needed.
    kind : str or Kind, optional
        The artifact kind (:data:`calib.schemas.KIND_NAMES`); by default the one whose path
        pattern matches ``path``.
    stage : str
        Name of the stage writing it.
    inputs : iterable of path
        Every file the stage read; each is hashed (SHA-256) into the metadata.
    params : mapping
        The stage's parameters (JSON-serialisable: numbers, text, lists, mappings).
    units : mapping, optional
        Only for a table of no declared kind (then ``kind`` must be None): the unit of every
        column, exactly the columns. A declared kind's units come from its schema.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ArtifactError
        If the table does not match the kind's schema (the message names the column and
        what was expected), no kind is given or known for ``path`` and no ``units`` either,
        ``units`` do not name the columns exactly, or a parameter cannot be written as JSON.
    """
    path = Path(path)
    if kind is None and units is None:
        kind = schemas.kind_for_path(path)
        if kind is None:
            raise ArtifactError(f"{path}: no artifact kind has this path; name the kind")
    if kind is not None:
        if units is not None:
            raise ArtifactError(f"{path}: units come from the {schemas.kind(kind).name} schema, not from the caller")
        k = schemas.kind(kind)
        table = schemas.to_arrow(df, k, where=str(path))
        record = provenance(stage=stage, inputs=inputs, params=params, units=k.units, kind=k)
    else:
        assert units is not None
        table = _untyped(df, path, units)
        record = provenance(stage=stage, inputs=inputs, params=params, units={str(c): units[c] for c in df.columns})
    table = table.replace_schema_metadata({KEY: json.dumps(record, ensure_ascii=False, sort_keys=True)})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def read_table(path: StrPath, kind: str | schemas.Kind | None = None) -> pd.DataFrame:
    """An artifact as a DataFrame, checked against its kind's schema.

    The kind is ``kind``, else the one the file's provenance names, else the one whose path
    pattern matches ``path``; a file of none of them is read as it is. List columns are 1-D
    float64 arrays per cell (None for a null cell): :func:`list_to_array` stacks them.

    Raises
    ------
    ArtifactError
        If the file's provenance names another kind or another version of its schema, or its
        columns or types do not match the schema (a file written before the schema changed,
        or not by this workflow).
    """
    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(KEY.encode())
    record = json.loads(raw) if raw is not None else {}
    written = record.get("kind")
    k = schemas.kind(kind) if kind is not None else None
    if k is None and written is not None:
        k = schemas.kind(written)
    if k is None:
        k = schemas.kind_for_path(path)
    if k is None:
        return table.to_pandas()
    if written is not None and written != k.name:
        raise ArtifactError(f"{path}: a {written} artifact, expected {k.name}")
    if written is not None and record.get("kind_version") != k.version:
        raise ArtifactError(
            f"{path}: written with schema {written} v{record.get('kind_version')}, this code reads {k.label}; "
            "run the workflow again to rewrite it"
        )
    return schemas.to_pandas(schemas.conform(table, k, where=str(path)))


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
