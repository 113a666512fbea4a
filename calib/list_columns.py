"""Fixed-size list columns ↔ float arrays: how vectors, matrices and covariances sit in tables.

A vector of n values is one cell of a ``pa.list_(pa.float64(), n)`` column (a 4×4 transform:
16 values, row-major); in pandas, a cell is a 1-D float64 array, None for "none" (a row
without a covariance). These helpers turn such a column into a ``(rows, n)`` array and back,
bit for bit. A leaf module: the identification's tables and the artifact schemas
(:mod:`calib.schemas`) both use it, and it imports nothing of either.

Examples
--------
>>> cells = array_to_list(np.eye(2), null=[False, True])
>>> cells[0], cells[1]
(array([1., 0.]), None)
>>> list_to_array(cells, 2)
array([[ 1.,  0.],
       [nan, nan]])
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from calib.files import ArtifactError

__all__ = ["array_to_list", "cells", "is_null", "list_to_array"]

Array = NDArray[np.float64]


def is_null(cell: Any) -> bool:
    """Whether a list column's cell stands for "none" (None, or a NaN left by pandas)."""
    return cell is None or (isinstance(cell, float) and np.isnan(cell))


def cells(column: pa.ChunkedArray, n: int) -> list[Array | None]:
    """The cells of a ``fixed_size_list<double>[n]`` column: 1-D float64 arrays, None for null."""
    out: list[Array | None] = []
    for chunk in column.chunks:
        values = chunk.values.slice(chunk.offset * n, len(chunk) * n)
        rows = values.to_numpy(zero_copy_only=False).astype(np.float64, copy=False).reshape(len(chunk), n)
        null = chunk.is_null().to_numpy(zero_copy_only=False)
        out += [None if null[i] else rows[i].copy() for i in range(len(chunk))]
    return out


def list_to_array(column: Iterable[Any] | pa.Array | pa.ChunkedArray, n: int) -> Array:
    """``(rows, n)`` float64 from a list column (a pandas column of 1-D sequences, or arrow).

    A null cell (None) becomes a row of NaN. The values are not rounded or copied through
    text: ``array_to_list`` then ``list_to_array`` gives the same bits back.
    """
    if isinstance(column, (pa.Array, pa.ChunkedArray)):
        column = cells(column if isinstance(column, pa.ChunkedArray) else pa.chunked_array([column]), n)
    rows = list(column)
    out = np.full((len(rows), n), np.nan)
    for i, cell in enumerate(rows):
        if not is_null(cell):
            v = np.asarray(cell, dtype=np.float64).ravel()
            if v.size != n:
                raise ArtifactError(f"row {i}: {v.size} values, expected {n}")
            out[i] = v
    return out


def array_to_list(a: Any, null: Sequence[bool] | None = None) -> list[Array | None]:
    """The cells of a list column from ``a : (rows, n)``: row ``i`` as a 1-D array (None where
    ``null[i]``)."""
    rows = np.asarray(a, dtype=np.float64)
    rows = rows.reshape(len(rows), -1)
    return [None if null is not None and null[i] else rows[i].copy() for i in range(len(rows))]
