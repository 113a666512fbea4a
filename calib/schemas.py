"""The schema of every artifact kind, declared once (ARCHITECTURE.md, "Artifacts").

Every Parquet table the workflow writes under ``results/<c>/`` is of one *kind*: a
:class:`Kind` names it, versions it, says where its files live (path patterns below the
campaign's results folder) and declares its ``pyarrow.Schema``: the columns in order, their
arrow types, and the unit of each field in the field metadata.

The field metadata (the unit of each field, the layout of a list column) and the conversion
are :mod:`calib.table_schema`'s, which imports nothing of the calibration; the declarations
of every kind are :mod:`calib.schema_declarations`'s.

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
from pathlib import PurePosixPath
from typing import Any

import pandas as pd
import pyarrow as pa

from calib import table_schema
from calib.files import ArtifactError
from calib.list_columns import array_to_list, list_to_array
from calib.table_schema import (
    ROW,
    Kind,
    to_pandas,
)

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
    "fit_quality",
    "parameters",
    "endeffector_parameters",
    "endeffector_residuals",
    "endeffector_identifiability",
    "endeffector_combinations",
    "endeffector_maps",
    "endeffector_lack_of_fit",
    "iso",
    "iso_shots",
    "iso_directions",
    "budget",
    "uncertainty_map",
    "verdict",
    "validation",
)


def _error(message: str) -> Exception:
    return ArtifactError(message)


@functools.cache
def kinds() -> dict[str, Kind]:
    """Every :class:`Kind` by name, in :data:`KIND_NAMES` order."""
    from calib.schema_declarations import declare

    out = {k.name: k for k in declare()}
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
    "fit_quality",
    "parameters",
    "endeffector_parameters",
    "endeffector_residuals",
    "endeffector_identifiability",
    "endeffector_combinations",
    "endeffector_maps",
    "endeffector_lack_of_fit",
    "iso_shots",
    "iso_directions",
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


def to_arrow(df: pd.DataFrame, name: str | Kind, where: str = "table") -> pa.Table:
    """``df`` as a table of the kind's schema (columns in its order, types cast, lists checked).

    Raises
    ------
    ArtifactError
        If the columns are not exactly the kind's, a column does not cast to its type
        without loss, or a list cell has the wrong number of values.
    """
    return table_schema.to_arrow(df, kind(name), where)


def conform(table: pa.Table, name: str | Kind, where: str = "table") -> pa.Table:
    """A table read from a file, checked against the kind's schema and cast to it."""
    return table_schema.conform(table, kind(name), where)
