"""The schema of every artifact kind, declared once (ARCHITECTURE.md, "Artifacts").

Every Parquet table the workflow writes under ``results/<c>/`` is of one *kind*: a
:class:`Kind` names it, versions it, says where its files live (path patterns below the
campaign's results folder) and declares its ``pyarrow.Schema``: the columns in order, their
arrow types, and the unit of each field in the field metadata.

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

Vectors, matrices and covariances are fixed-size list columns, ``pa.list_(pa.float64(), n)``:
a 4×4 transform is 16 values in row-major order, a covariance over a vector of n values is
the row (or the whole n×n matrix, row-major) of n (n²) values. A null cell means "none"
(a row that has no covariance, an axis fitted without home shots). :func:`list_to_array` and
:func:`array_to_list` (:mod:`calib.list_columns`) turn such a column into a ``(rows, n)`` array
and back, bit for bit.

Conversion and checks
---------------------
:func:`to_arrow` makes a DataFrame into a table of the kind's schema, :func:`conform` checks a
table read from a file against it, :func:`to_pandas` turns it back into a DataFrame (list
columns as object columns of 1-D float64 arrays, None for a null cell). Any mismatch
(missing or unexpected columns, a type that does not cast, a list of the wrong length) is an
:class:`calib.artifact.ArtifactError` naming the file, the column and what was expected.

The declarations are built on first use (:func:`kinds`): the vocabularies they use (the world
vector, the joint points, the end-effector parameters, the outlier columns) are owned by the
modules that compute them; those convert their list columns with :mod:`calib.list_columns`, a
leaf, and never import this module, so that the declarations may import them.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
from numpy.typing import NDArray

from calib.files import ArtifactError
from calib.list_columns import array_to_list, list_to_array
from calib.list_columns import cells as _cells
from calib.list_columns import is_null as _is_null

__all__ = [
    "KIND_NAMES",
    "ROW",
    "Kind",
    "array_to_list",
    "conform",
    "kind",
    "kind_for_path",
    "kinds",
    "list_to_array",
    "to_arrow",
    "to_pandas",
]

Array = NDArray[np.float64]
ArrayLike2D = Any  # (rows, n): anything numpy takes

#: the unit of a value that has the unit named by its row's ``unit`` column
ROW = "[unit]"
#: text columns: what pandas writes for ``str`` columns, so a table is written as it was built
TEXT = pa.large_string()
FLOAT = pa.float64()
INT = pa.int64()
BOOL = pa.bool_()

#: every kind, in the order of the workflow
KIND_NAMES = (
    "session",
    "iso_session",
    "validate_session",
    "station",
    "world",
    "outliers",
    "axes",
    "axes_residuals",
    "joints",
    "joint_estimates",
    "parameters",
    "endeffector_parameters",
    "endeffector_residuals",
    "endeffector_identifiability",
    "endeffector_combinations",
    "iso",
    "budget",
    "uncertainty_map",
    "verdict",
    "validation",
)


def _error(message: str) -> Exception:
    return ArtifactError(message)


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


# --------------------------------------------------------------------------------------
# Declarations
# --------------------------------------------------------------------------------------


def _field(name: str, type_: pa.DataType, unit: str | Sequence[str] = "", layout: str = "", role: str = "") -> pa.Field:
    meta = {"unit": unit if isinstance(unit, str) else json.dumps(list(unit), ensure_ascii=False)}
    if layout:
        meta["layout"] = layout
    if role:
        meta["role"] = role
    return pa.field(name, type_, nullable=True, metadata=meta)


def _list(name: str, n: int, unit: str | Sequence[str], layout: str) -> pa.Field:
    if not isinstance(unit, str) and len(unit) != n:
        raise RuntimeError(f"calib.schemas: {name}: {len(unit)} units for {n} values")
    return _field(name, pa.list_(FLOAT, n), unit, layout)


def _times(a: str, b: str) -> str:
    """The unit of a product: ``mm`` × ``mm`` = ``mm2``, ``mm`` × ``""`` = ``mm``; the factors in
    text order (``rad`` × ``mm`` = ``mm*rad``, ``[unit]`` first), so each product has one name."""
    if not a or not b:
        return a or b
    a, b = sorted((a, b))
    return f"{a}2" if a == b else f"{a}*{b}"


def _outer(units: Sequence[str]) -> list[str]:
    """Units of the n×n (row-major) covariance of a vector whose elements have ``units``."""
    return [_times(a, b) for a in units for b in units]


def _row_times(units: Sequence[str]) -> list[str]:
    """Units of a covariance row over a vector with ``units``, in a table with a row unit."""
    return [_times(ROW, u) for u in units]


def _text(*names: str) -> list[pa.Field]:
    return [_field(n, TEXT) for n in names]


def _row_unit() -> pa.Field:
    return _field("unit", TEXT, role="row unit")


_TYPES = {"text": TEXT, "int": INT, "bool": BOOL, "float": FLOAT}


def _session_fields(columns: Sequence[str], units: Mapping[str, str]) -> list[pa.Field]:
    kinds = {"session": "text", "kind": "text", "target": "text", "time": "text", "point": "text"}
    kinds |= dict.fromkeys(("pose", "line", "log_line", "cycle"), "int") | {"reference": "bool"}
    return [_field(c, _TYPES[kinds.get(c, "float")], units[c]) for c in columns]


def _parameter_fields() -> list[pa.Field]:
    return [
        _field("parameter", TEXT),
        _field("group", INT),
        _row_unit(),
        *(_field(c, FLOAT, ROW) for c in ("nominal", "identified", "std")),
        _field("method", TEXT),
    ]


def _declare() -> list[Kind]:
    from calib.campaign import COLUMNS, ISO_COLUMNS, UNITS, VALIDATE_COLUMNS
    from calib.fit.robust import OUTLIER_COLUMNS, OUTLIER_UNITS
    from calib.identify.endeffector import COV_NAMES
    from calib.identify.joints import POINTS
    from calib.identify.world import VECTOR, vector_unit
    from calib.iso.metrics import METRIC_COLUMNS
    from calib.iso.uncertainty import UNCERTAINTY_COLUMNS
    from calib.params import BY_NAME
    from calib.uncertainty.budget import MAP_TERMS

    world_units = [vector_unit(n) for n in VECTOR]
    per_world = ["" if u == "mm" else f"mm/{u}" for u in world_units]  # mm per mm is a plain number
    joint_labels = [f"{p}_{c}" for p in POINTS for c in "yz"]
    outlier_types = {"line": INT, "pose": INT, "residual": FLOAT, "threshold": FLOAT, "sigmas": FLOAT, "p": FLOAT}
    return [
        Kind(
            "session",
            1,
            pa.schema(_session_fields(COLUMNS, UNITS)),
            ("ingest/*/*.parquet",),
            "one session's shots, validated, in mm and deg, registered to the tracker frame of world/nests",
        ),
        Kind(
            "iso_session",
            1,
            pa.schema(_session_fields(ISO_COLUMNS, UNITS)),
            ("ingest/iso/*/*.parquet",),
            "one ISO session's shots, with the commanded point of each pose",
        ),
        Kind(
            "validate_session",
            1,
            pa.schema(_session_fields(VALIDATE_COLUMNS, UNITS)),
            ("ingest/validate/*.parquet",),
            "one hold-out validation session's shots, with the commanded point of each pose",
        ),
        Kind(
            "station",
            1,
            pa.schema(
                [
                    *_text("session", "status"),
                    *(_field(c, FLOAT, "mm") for c in ("sigma", "offset", "layout_rms")),
                    _field("n_reference", INT),
                    _field("drift", TEXT, "mm", layout="'<nest> <distance>' items joined by ', '"),
                    _field("rejected", TEXT, "mm", layout="'<line> <target> <distance>' items joined by '; '"),
                    _list(
                        "T_L0_Ls",
                        16,
                        ["mm" if c == 3 and r < 3 else "" for r in range(4) for c in range(4)],
                        "T_L0_Ls (4, 4), row-major: p_L0 = T_L0_Ls @ p_Ls",
                    ),
                    _list(
                        "cov",
                        36,
                        _outer(["mm"] * 3 + ["rad"] * 3),
                        "(6, 6) row-major over a left perturbation (dt_x, dt_y, dt_z mm, dr_x, dr_y, dr_z rad) "
                        "of T_L0_Ls",
                    ),
                ]
            ),
            ("ingest/*/*.station.parquet", "ingest/iso/*/*.station.parquet"),
            "how one session's tracker frame relates to that of world/nests",
        ),
        Kind(
            "world",
            1,
            pa.schema(
                [
                    _field("quantity", TEXT),
                    _row_unit(),
                    _field("value", FLOAT, ROW),
                    _field("std", FLOAT, ROW),
                    _list(
                        "cov",
                        len(VECTOR),
                        _row_times(world_units),
                        f"covariance row over the world vector ({', '.join(VECTOR)}); null on the "
                        "T_W_L_<r><c> and stat_<name> rows",
                    ),
                ]
            ),
            ("world.parquet",),
            "group 1: the world vector with its covariance, T_W_L (16 rows, row-major) and the fits' figures",
        ),
        Kind(
            "outliers",
            2,
            pa.schema([_field(c, outlier_types.get(c, TEXT), OUTLIER_UNITS[c]) for c in OUTLIER_COLUMNS]),
            ("world.outliers.parquet", "axes/*/*.outliers.parquet"),
            "the shots a stage's robust fits left out",
        ),
        Kind(
            "axes",
            1,
            pa.schema(
                [
                    *_text("session", "joint", "nest", "frame"),
                    _field("n_points", INT),
                    _field("rms", FLOAT, "mm"),
                    _field("arc_deg", FLOAT, "deg"),
                    _field("radius", FLOAT, "mm"),
                    _list("centre", 3, "mm", "circle centre (x, y, z) in the fit's frame"),
                    _list("normal", 3, "", "unit normal of the circle's plane (x, y, z) in the fit's frame"),
                    _field("home_sigma", FLOAT, "mm"),
                    _list(
                        "cov",
                        36,
                        _outer(["mm"] * 3 + [""] * 3),
                        "(6, 6) row-major over (centre x, y, z mm, normal x, y, z)",
                    ),
                    _list(
                        "home",
                        9,
                        "mm",
                        "the home frame's three shots (3, 3) row-major in the tracker frame; null for a "
                        "fit in the tracker frame",
                    ),
                ]
            ),
            ("axes/*/*.parquet",),
            "circle fits of one sweep or link session, one row per nest estimate",
        ),
        Kind(
            "axes_residuals",
            1,
            pa.schema(
                [
                    *_text("session", "joint", "nest", "frame"),
                    _field("pose", INT),
                    _field("radial", FLOAT, "mm"),
                    _field("axial", FLOAT, "mm"),
                ]
            ),
            ("axes/*/*.residuals.parquet",),
            "the residuals of the shots each circle was fitted to",
        ),
        Kind(
            "joints",
            1,
            pa.schema(
                [
                    *_text("mechanism", "quantity"),
                    *(_field(c, FLOAT, "mm") for c in ("value", "std", "x_plane")),
                    _list("cov", len(joint_labels), "mm2", f"covariance row over ({', '.join(joint_labels)})"),
                    _list("normal", 3, "", "mean axis direction of the row's joint in Φ_0 (x, y, z)"),
                    _list("dworld", len(VECTOR), per_world, f"∂value/∂(world vector: {', '.join(VECTOR)})"),
                ]
            ),
            ("joints/*.parquet",),
            "joint points A…E of one mechanism at home, (y, z) per row",
        ),
        Kind(
            "joint_estimates",
            1,
            pa.schema(
                [
                    *_text("mechanism", "joint", "session", "nest", "frame"),
                    *(_field(c, FLOAT, "mm") for c in ("y", "z", "std_y", "std_z")),
                    _field("weight", FLOAT),
                    _field("chi2", FLOAT),
                    _field("arc_deg", FLOAT, "deg"),
                    _field("rms", FLOAT, "mm"),
                    _field("n_points", INT),
                ]
            ),
            ("joints/*.estimates.parquet",),
            "one row per nest estimate of a joint point",
        ),
        Kind(
            "parameters",
            1,
            pa.schema(_parameter_fields()),
            ("offsets/*.parquet", "assembly/*.parquet", "lengths/*.parquet", "model/parameters.parquet"),
            "identified parameters (groups 2, 3, 4 of one mechanism, or every parameter)",
        ),
        Kind(
            "endeffector_parameters",
            1,
            pa.schema(
                [
                    *_parameter_fields(),
                    _field("direct", FLOAT, ROW),
                    _field("direct_std", FLOAT, ROW),
                    _list(
                        "cov",
                        len(COV_NAMES),
                        _row_times([BY_NAME[n].unit for n in COV_NAMES]),
                        f"covariance row over ({', '.join(COV_NAMES)}); NaN where a parameter was not "
                        "estimated, null on a row not estimated",
                    ),
                ]
            ),
            ("endeffector/parameters.parquet",),
            "the parameters the end-effector fit decides (groups 5, 6; 1–4 when refined)",
        ),
        Kind(
            "endeffector_residuals",
            2,
            pa.schema(
                [
                    _field("session", TEXT),
                    _field("pose", INT),
                    _field("line", INT),
                    *(_field(c, FLOAT, "mm") for c in ("x", "y", "z", "px", "py", "pz", "rx", "ry", "rz", "r")),
                    _field("s", FLOAT),
                    _field("gamma", FLOAT, "deg"),
                    _field("q1", FLOAT, "mm"),
                    _field("sigmas", FLOAT),
                    _field("outlier", BOOL),
                ]
            ),
            ("endeffector/residuals.parquet",),
            "per tool shot in the world frame: measured, predicted, residual",
        ),
        Kind(
            "endeffector_identifiability",
            1,
            pa.schema(
                [
                    _field("problem", TEXT),
                    _field("index", INT),
                    _field("singular_value", FLOAT),
                    _field("relative", FLOAT),
                    *_text("status", "direction", "note"),
                    _field("condition", FLOAT),
                ]
            ),
            ("endeffector/identifiability.parquet",),
            "one row per singular direction of the column-scaled Jacobian",
        ),
        Kind(
            "endeffector_combinations",
            1,
            pa.schema(
                [_field("combination", TEXT), _row_unit(), _field("value", FLOAT, ROW), _field("std", FLOAT, ROW)]
            ),
            ("endeffector/combinations.parquet",),
            "the combinations of groups 5 and 6 the tool shots observe",
        ),
        Kind(
            "iso",
            2,
            pa.schema(
                [
                    *_text("model", "point"),
                    _field("n", INT),
                    *(_field(c, FLOAT, "mm") for c in METRIC_COLUMNS[3:]),
                    *(_field(c, FLOAT, "mm") for c in UNCERTAINTY_COLUMNS),
                ]
            ),
            ("iso/*.parquet",),
            "ISO 9283 metrics per point of one model's ISO sessions, with their expanded uncertainty (k = 2)",
        ),
        Kind(
            "budget",
            1,
            pa.schema(
                [
                    _field("term", TEXT),
                    _row_unit(),
                    _field("value", FLOAT, ROW),
                    _list("cov", 9, "mm2", "(3, 3) row-major in Φ_W; null on the rows of one number"),
                    _field("source", TEXT),
                ]
            ),
            ("uncertainty/budget.parquet",),
            "the uncertainty budget of a calibrated position: each term, its covariance and where it comes from",
        ),
        Kind(
            "uncertainty_map",
            1,
            pa.schema(
                [
                    _field("region", TEXT),
                    *(_field(c, FLOAT, "mm") for c in ("x", "y", "z", "U")),
                    _field("extrapolated", BOOL),
                    *(_field(f"U_{t}", FLOAT, "mm") for t in MAP_TERMS),
                ]
            ),
            ("uncertainty/map.parquet",),
            "U (95 %) of the SMR over a grid of the ISO box and of twice its size, with each term's own",
        ),
        Kind(
            "verdict",
            1,
            pa.schema(
                [
                    _field("metric", TEXT),
                    *(_field(c, FLOAT, "mm") for c in ("value", "U", "limit")),
                    *_text("state", "point", "rule", "reason"),
                ]
            ),
            ("verdict.parquet",),
            "the verdict on the after-calibration ISO figures: each metric against its limit, the rule, the state",
        ),
        Kind(
            "validation",
            1,
            pa.schema(
                [
                    _field("session", TEXT),
                    _field("pose", INT),
                    _field("line", INT),
                    *(_field(c, FLOAT, "mm") for c in ("cmd_x", "cmd_y", "cmd_z", "x", "y", "z", "error", "U")),
                    _field("U_check", FLOAT, "mm"),
                    *(_field(c, BOOL) for c in ("within", "extrapolated", "current")),
                ]
            ),
            ("validation.parquet",),
            "the hold-out validation: per pose of the validate/ sessions, the measured error against the predicted U",
        ),
    ]


@functools.cache
def kinds() -> dict[str, Kind]:
    """Every :class:`Kind` by name, in :data:`KIND_NAMES` order."""
    out = {k.name: k for k in _declare()}
    if tuple(out) != KIND_NAMES:
        raise RuntimeError(f"calib.schemas: kinds {tuple(out)} != KIND_NAMES")
    if sorted(_MATCH_ORDER) != sorted(out):
        raise RuntimeError(f"calib.schemas: _MATCH_ORDER {_MATCH_ORDER} does not list every kind once")
    return out


def kind(name: str | Kind) -> Kind:
    """The kind named ``name`` (a :class:`Kind` is returned as it is)."""
    if isinstance(name, Kind):
        return name
    try:
        return kinds()[name]
    except KeyError:
        raise _error(f"no artifact kind {name!r} (kinds: {', '.join(KIND_NAMES)})") from None


# the more specific patterns first: an outlier table is also "axes/*/*.parquet"
_MATCH_ORDER = (
    "station",
    "outliers",
    "axes_residuals",
    "joint_estimates",
    "iso_session",
    "validate_session",
    "session",
    "world",
    "axes",
    "joints",
    "parameters",
    "endeffector_parameters",
    "endeffector_residuals",
    "endeffector_identifiability",
    "endeffector_combinations",
    "iso",
    "budget",
    "uncertainty_map",
    "verdict",
    "validation",
)


def kind_for_path(path: str | Any) -> Kind | None:
    """The kind whose path pattern matches ``path`` (None if none does)."""
    p = PurePosixPath(str(path).replace("\\", "/"))
    for name in _MATCH_ORDER:
        k = kinds()[name]
        if any(p.match(pattern) for pattern in k.patterns):
            return k
    return None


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
            raise _error(f"{where}: column {field.name!r}, row {i}: {cell!r} is not {n} numbers") from None
        if v.size != n:
            raise _error(f"{where}: column {field.name!r}, row {i}: {v.size} values, expected {n} ({_layout(field)})")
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
        raise _error(f"{where}: column names must be unique text, got {list(found)!r}")
    missing = [c for c in k.columns if c not in found]
    extra = [c for c in found if c not in k.columns]
    if missing or extra:
        raise _error(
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
            raise _error(f"{where}: column {field.name!r}: {expected}, found {t}")
        lengths = pc.list_value_length(column).to_numpy(zero_copy_only=False)
        bad = np.flatnonzero(~np.isnan(lengths.astype(float)) & (lengths != want.list_size))
        if bad.size:
            i = int(bad[0])
            raise _error(f"{where}: column {field.name!r}, row {i}: {int(lengths[i])} values, {expected}")
    try:
        return column.cast(want, safe=True)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
        raise _error(f"{where}: column {field.name!r}: {expected}, found {column.type} ({exc})") from None


def to_arrow(df: pd.DataFrame, name: str | Kind, where: str = "table") -> pa.Table:
    """``df`` as a table of the kind's schema (columns in its order, types cast, lists checked).

    Raises
    ------
    ArtifactError
        If the columns are not exactly the kind's, a column does not cast to its type
        without loss, or a list cell has the wrong number of values.
    """
    k = kind(name)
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
            raise _error(f"{where}: column {field.name!r}: expected {field.type} ({exc})") from None
        arrays.append(_cast(raw, field, where))
    return pa.Table.from_arrays(arrays, schema=k.schema)


def conform(table: pa.Table, name: str | Kind, where: str = "table") -> pa.Table:
    """A table read from a file, checked against the kind's schema and cast to it."""
    k = kind(name)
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
