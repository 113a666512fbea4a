"""Which parameters a least-squares problem can determine: the column-scaled Jacobian's SVD.

Columns are scaled to unit norm first (FIGAROH, pybotics), so that the singular values
compare directions, not units. A direction whose singular value is a negligible fraction of
the largest changes no residual: the data cannot tell it, and it must be fixed by a stated
convention instead of returning an arbitrary value along it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: a singular value below this fraction of the largest is a null direction: exact
#: degeneracies come out at 1e-12 or so, a design that merely lacks variety far above
NULL_TOL = 1e-7
#: a column whose norm is below this fraction of the largest column's is a parameter that
#: enters no residual: what is left of it is finite-difference noise, which scaling to unit
#: norm would blow up into a column that looks informative
ZERO_COLUMN = 1e-8


@dataclass(frozen=True)
class SVDReport:
    """Singular value decomposition of a column-scaled Jacobian.

    Attributes
    ----------
    names : (p,) parameter names, one per Jacobian column.
    scale : (p,) column norms of the Jacobian (0 for a parameter that enters no residual).
    singular_values : (p,) of the scaled Jacobian, descending.
    directions : (p, p) row k is the k-th right singular vector in *physical* units
        (the scaled vector divided by ``scale``), normalised to a largest entry of +1.
    condition : largest over smallest singular value (inf when one is 0).
    """

    names: tuple[str, ...]
    scale: Array
    singular_values: Array
    directions: Array
    condition: float

    @property
    def relative(self) -> Array:
        """(p,) singular values over the largest."""
        top = self.singular_values[0] if self.singular_values.size and self.singular_values[0] > 0 else 1.0
        return self.singular_values / top

    def null_mask(self, tol: float = NULL_TOL) -> NDArray[np.bool_]:
        """(p,) which singular directions carry no information."""
        return self.relative < tol


def scaled_svd(J: ArrayLike, names: Sequence[str]) -> SVDReport:
    """SVD of ``J : (m, p)`` after scaling every column to unit norm.

    Examples
    --------
    Two columns that always move together leave one direction unobservable:

    >>> J = np.array([[1.0, 2.0, 0.0], [2.0, 4.0, 1.0], [0.0, 0.0, 3.0]])
    >>> r = scaled_svd(J, ["a", "b", "c"])
    >>> bool(r.null_mask()[-1]), describe(r.directions[-1], r.names)
    (True, '+1 a −0.5 b')
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[1] != len(names):
        raise ValueError(f"J must be (m, {len(names)}) for {len(names)} names, got shape {J.shape}")
    scale = np.linalg.norm(J, axis=0)
    scale[scale <= ZERO_COLUMN * (scale.max() if scale.size else 0.0)] = 0.0
    safe = np.where(scale > 0, scale, 1.0)
    J = np.where(scale > 0, J, 0.0)
    _, sv, Vt = np.linalg.svd(J / safe, full_matrices=False)
    if sv.size < len(names):  # fewer residuals than parameters
        sv = np.concatenate([sv, np.zeros(len(names) - sv.size)])
        Vt = np.linalg.svd(np.vstack([J / safe, np.zeros((len(names) - J.shape[0], len(names)))]))[2]
    physical = Vt / safe
    # largest entry +1, so that a direction reads the same whatever sign the SVD gave it
    lead = physical[np.arange(len(physical)), np.abs(physical).argmax(axis=1)]
    physical /= lead[:, None]
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    return SVDReport(tuple(names), scale, sv, physical, condition)


def null_basis(report: SVDReport, fixed: Sequence[str], tol: float = NULL_TOL) -> Array:
    """The null directions rotated so that direction j moves exactly one ``fixed`` parameter.

    Returns ``(k, p)``: row j has +1 at ``fixed[j]``, 0 at the other fixed parameters, and the
    amounts by which the free parameters must move with it to leave every residual unchanged
    (so its free entries say which combination the data do see). ``k = len(fixed)``.

    Raises
    ------
    ValueError
        If the null space and ``fixed`` do not match: a fixed parameter the data do
        determine, or a null direction that fixing them does not remove.
    """
    N = report.directions[report.null_mask(tol)]
    idx = [report.names.index(n) for n in fixed]
    if N.shape[0] != len(fixed):
        raise ValueError(f"{N.shape[0]} null direction(s) but {len(fixed)} fixed parameter(s) {list(fixed)}")
    block = N[:, idx]
    if np.linalg.matrix_rank(block, tol=1e-6) < len(fixed):
        raise ValueError(f"fixing {list(fixed)} does not remove every null direction")
    basis = np.asarray(np.linalg.solve(block, N), dtype=np.float64)
    basis[np.abs(basis) < 1e-9] = 0.0
    return basis


def describe(direction: ArrayLike, names: Sequence[str], min_share: float = 0.02, normalise: bool = True) -> str:
    """A direction as ``'+1 d_fw −1 smr_x'``: the entries above ``min_share`` of the largest.

    ``normalise`` scales the largest entry to 1; without it the entries are shown as given
    (a :func:`null_basis` row, whose fixed parameter is already 1).
    """
    v = np.asarray(direction, dtype=float)
    top = np.abs(v).max() if v.size else 0.0
    if top == 0:
        return "0"
    shown = v / top if normalise else v
    terms = [(c, n) for c, n, share in zip(shown, names, np.abs(v) / top) if share >= min_share]
    return " ".join(f"{'+' if c > 0 else '−'}{abs(c):.3g} {n}" for c, n in terms)
