"""Linearised propagation of covariances through a function, by central differences."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def jacobian(f: Callable[[Sequence[Array]], Array], blocks: Sequence[Array], k: int, step: float) -> Array:
    """∂f/∂blocks[k] : (m, n_k) by central differences with absolute ``step``."""
    x = [np.asarray(b, dtype=float).copy() for b in blocks]
    base = x[k].copy()
    cols = []
    for j in range(base.size):
        hi = base.copy()
        lo = base.copy()
        hi.flat[j] += step
        lo.flat[j] -= step
        x[k] = hi
        f_hi = np.asarray(f(x), dtype=float)
        x[k] = lo
        f_lo = np.asarray(f(x), dtype=float)
        cols.append((f_hi - f_lo) / (2.0 * step))
    x[k] = base
    return np.stack(cols, axis=-1)


def _of_first(g: Callable[[Array], Array]) -> Callable[[Sequence[Array]], Array]:
    """``g`` of a block, as a function of a list of that one block (what :func:`jacobian` takes)."""
    return lambda b: g(b[0])


def propagate(
    f: Callable[[Sequence[Array]], Array],
    blocks: Sequence[Array],
    covs: Sequence[NDArray[np.floating]],
    steps: Sequence[float],
    partial: Mapping[int, Callable[[Array], Array]] | None = None,
) -> tuple[Array, Array]:
    """Value and covariance of ``f(blocks)`` for mutually independent input blocks.

    Parameters
    ----------
    f : maps the list of blocks to a vector ``(m,)``.
    blocks : input vectors ``(n_k,)``.
    covs : their covariances ``(n_k, n_k)``.
    steps : finite-difference step per block, in the block's units (small against its
        standard deviation is not needed; small against the curvature of ``f`` is).
    partial : for some blocks ``k``, a cheaper function of ``blocks[k]`` alone whose change is
        that of ``f`` (the part of ``f`` that block moves, the others at their values): its
        Jacobian is used for that block. A sum of terms each moved by one block saves all the
        other terms' evaluations.

    Returns
    -------
    value : (m,)
    cov : (m, m) = Σ_k J_k C_k J_kᵀ
    """
    value = np.asarray(f(list(blocks)), dtype=float)
    cov = np.zeros((value.size, value.size))
    for k, (C, step) in enumerate(zip(covs, steps)):
        if partial and k in partial:
            J = jacobian(_of_first(partial[k]), [blocks[k]], 0, step)
        else:
            J = jacobian(f, blocks, k, step)
        cov += J @ np.asarray(C, dtype=float) @ J.T
    return value, cov
