"""The schema engine of the artifacts: a :class:`Kind`'s ``pyarrow.Schema`` with the unit of each
field in its metadata, and the conversion of a DataFrame to such a table and back, checked.

It imports nothing of the calibration: the kinds themselves are declared in :mod:`calib.schemas`.

Field metadata
--------------
``unit``
    The unit of the field's values: ``"mm"``, ``"deg"``, ``"rad"``, ``"mm2"``, ``"mm*rad"`` …,
    ``""`` for dimensionless numbers and text. ``"[unit]"`` (:data:`ROW`) stands for the
    unit named by the row's ``unit`` column, in tables whose rows carry values of different
    units (world frame, parameter tables, combinations); ``"[unit]*mm"`` is that unit times mm.
    A list column whose elements have different units holds a JSON array instead, one unit
    per element in the column's order (row-major for matrices), e.g. ``'["", "", "", "mm", …]'``.
``role``
    ``"row unit"`` on the ``unit`` column of such tables.
``layout``
    For a list column: what its elements are, in which order.

>>> times("mm", "mm"), times("rad", "mm"), times("mm", "")
('mm2', 'mm*rad', 'mm')
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

from calib.files import ArtifactError
from calib.list_columns import cells as _cells
from calib.list_columns import is_null as _is_null

__all__ = [
    "BOOL",
    "FLOAT",
    "INT",
    "ROW",
    "TEXT",
    "TYPES",
    "Kind",
    "conform",
    "field",
    "list_field",
    "outer",
    "row_times",
    "row_unit_field",
    "text_fields",
    "times",
    "to_arrow",
    "to_pandas",
]

#: the unit of a value that has the unit named by its row's ``unit`` column
ROW = "[unit]"
#: text columns: what pandas writes for ``str`` columns, so a table is written as it was built
TEXT = pa.large_string()
FLOAT = pa.float64()
INT = pa.int64()
BOOL = pa.bool_()


@dataclass(frozen=True)
class Kind:
    """One artifact kind.

    Attributes
    ----------
    name : one of :data:`KIND_NAMES`; stored in the provenance (``kind``).
    version : of the schema; stored in the provenance (``kind_version``); a file of another
        version is refused on reading.
    schema : the columns in order, with their types and field metadata.
    patterns : where its files are, below ``results/<c>/`` (``pathlib`` patterns, matched
        from the right; the first kind whose pattern matches a path is its kind).
    description : one line for messages and the documentation.
    """

    name: str
    version: int
    schema: pa.Schema
    patterns: tuple[str, ...]
    description: str

    @property
    def columns(self) -> list[str]:
        return list(self.schema.names)

    @property
    def units(self) -> dict[str, str]:
        """``{column: unit}`` from the field metadata (what the provenance records)."""
        return {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in self.schema}

    @property
    def label(self) -> str:
        return f"{self.name} v{self.version}"


def field(name: str, type_: pa.DataType, unit: str | Sequence[str] = "", layout: str = "", role: str = "") -> pa.Field:
    meta = {"unit": unit if isinstance(unit, str) else json.dumps(list(unit), ensure_ascii=False)}
    if layout:
        meta["layout"] = layout
    if role:
        meta["role"] = role
    return pa.field(name, type_, nullable=True, metadata=meta)


def list_field(name: str, n: int, unit: str | Sequence[str], layout: str) -> pa.Field:
    if not isinstance(unit, str) and len(unit) != n:
        raise RuntimeError(f"calib.table_schema: {name}: {len(unit)} units for {n} values")
    return field(name, pa.list_(FLOAT, n), unit, layout)


def times(a: str, b: str) -> str:
    """The unit of a product: ``mm`` × ``mm`` = ``mm2``, ``mm`` × ``""`` = ``mm``; the factors in
    text order (``rad`` × ``mm`` = ``mm*rad``, ``[unit]`` first), so each product has one name."""
    if not a or not b:
        return a or b
    a, b = sorted((a, b))
    return f"{a}2" if a == b else f"{a}*{b}"


def outer(units: Sequence[str]) -> list[str]:
    """Units of the n×n (row-major) covariance of a vector whose elements have ``units``."""
    return [times(a, b) for a in units for b in units]


def row_times(units: Sequence[str]) -> list[str]:
    """Units of a covariance row over a vector with ``units``, in a table with a row unit."""
    return [times(ROW, u) for u in units]


def text_fields(*names: str) -> list[pa.Field]:
    return [field(n, TEXT) for n in names]


def row_unit_field() -> pa.Field:
    return field("unit", TEXT, role="row unit")


TYPES = {"text": TEXT, "int": INT, "bool": BOOL, "float": FLOAT}


# --------------------------------------------------------------------------------------
# List columns
# --------------------------------------------------------------------------------------


def _fixed_list(cells: Sequence[Any], field: pa.Field, where: str) -> pa.Array:
    """A ``fixed_size_list<double>[n]`` array from the cells of a pandas list column."""
    n = field.type.list_size
    values = np.full((len(cells), n), np.nan)
    null = np.zeros(len(cells), dtype=bool)
    for i, cell in enumerate(cells):
        if _is_null(cell):
            null[i] = True
            continue
        try:
            v = np.asarray(cell, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            raise ArtifactError(f"{where}: column {field.name!r}, row {i}: {cell!r} is not {n} numbers") from None
        if v.size != n:
            raise ArtifactError(
                f"{where}: column {field.name!r}, row {i}: {v.size} values, expected {n} ({_layout(field)})"
            )
        values[i] = v
    flat = pa.array(values.ravel(), type=FLOAT)  # not from_pandas: a NaN stays a NaN, bit for bit
    return pa.FixedSizeListArray.from_arrays(flat, n, mask=pa.array(null) if null.any() else None)


def _layout(field: pa.Field) -> str:
    return (field.metadata or {}).get(b"layout", b"").decode()


# --------------------------------------------------------------------------------------
# Conversion and checks
# --------------------------------------------------------------------------------------


def _check_columns(found: Sequence[str], k: Kind, where: str) -> None:
    if len(set(found)) != len(found) or any(not isinstance(c, str) for c in found):
        raise ArtifactError(f"{where}: column names must be unique text, got {list(found)!r}")
    missing = [c for c in k.columns if c not in found]
    extra = [c for c in found if c not in k.columns]
    if missing or extra:
        raise ArtifactError(
            f"{where}: not a {k.name} table (schema {k.label}, columns {k.columns})"
            + (f"; missing column(s) {missing}" if missing else "")
            + (f"; unexpected column(s) {extra}" if extra else "")
        )


def _cast(column: pa.ChunkedArray | pa.Array, field: pa.Field, where: str) -> pa.ChunkedArray:
    """``column`` as ``field.type``: the same type, a lossless cast, or an ArtifactError."""
    column = column if isinstance(column, pa.ChunkedArray) else pa.chunked_array([column], type=column.type)
    want = field.type
    if column.type == want:
        return column
    if pa.types.is_null(column.type):  # an empty or all-missing column
        return pa.chunked_array([pa.nulls(len(column), want)], type=want)
    expected = f"expected {want}" + (f" ({_layout(field)})" if _layout(field) else "")
    if pa.types.is_fixed_size_list(want):
        t = column.type
        if not (pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t)):
            raise ArtifactError(f"{where}: column {field.name!r}: {expected}, found {t}")
        lengths = pc.list_value_length(column).to_numpy(zero_copy_only=False)
        bad = np.flatnonzero(~np.isnan(lengths.astype(float)) & (lengths != want.list_size))
        if bad.size:
            i = int(bad[0])
            raise ArtifactError(f"{where}: column {field.name!r}, row {i}: {int(lengths[i])} values, {expected}")
    try:
        return column.cast(want, safe=True)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
        raise ArtifactError(f"{where}: column {field.name!r}: {expected}, found {column.type} ({exc})") from None


def to_arrow(df: pd.DataFrame, k: Kind, where: str = "table") -> pa.Table:
    """``df`` as a table of the kind's schema (columns in its order, types cast, lists checked).

    Raises
    ------
    ArtifactError
        If the columns are not exactly the kind's, a column does not cast to its type
        without loss, or a list cell has the wrong number of values.
    """
    _check_columns([c for c in df.columns], k, where)
    arrays = []
    for field in k.schema:
        column = df[field.name]
        if pa.types.is_fixed_size_list(field.type):
            arrays.append(pa.chunked_array([_fixed_list(list(column), field, where)], type=field.type))
            continue
        try:
            raw = pa.array(column, from_pandas=True)
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise ArtifactError(f"{where}: column {field.name!r}: expected {field.type} ({exc})") from None
        arrays.append(_cast(raw, field, where))
    return pa.Table.from_arrays(arrays, schema=k.schema)


def conform(table: pa.Table, k: Kind, where: str = "table") -> pa.Table:
    """A table read from a file, checked against the kind's schema and cast to it."""
    _check_columns(table.column_names, k, where)
    arrays = [_cast(table.column(f.name), f, where) for f in k.schema]
    return pa.Table.from_arrays(arrays, schema=k.schema)


def to_pandas(table: pa.Table) -> pd.DataFrame:
    """A DataFrame: scalar columns by pyarrow, list columns as 1-D float64 arrays (None if null)."""
    lists = [f for f in table.schema if pa.types.is_fixed_size_list(f.type)]
    df = table.drop_columns([f.name for f in lists]).to_pandas()
    for field in lists:
        cells = _cells(table.column(field.name), field.type.list_size)
        df.insert(table.schema.get_field_index(field.name), field.name, pd.Series(cells, dtype=object))
    return df
