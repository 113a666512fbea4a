"""Linearised propagation (calib.identify.propagate): against the exact covariance of a linear
map, and the Jacobian of one term (``partial``) against the whole function's."""

from __future__ import annotations

import numpy as np
import pytest

from calib.identify.propagate import jacobian, propagate


def test_a_linear_map_gets_its_exact_covariance() -> None:
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(4, 3)), rng.normal(size=(4, 2))
    Ca, Cb = np.diag([1.0, 2.0, 3.0]), np.array([[1.0, 0.5], [0.5, 2.0]])
    value, cov = propagate(lambda b: A @ b[0] + B @ b[1], [np.ones(3), np.ones(2)], [Ca, Cb], [1e-3, 1e-3])
    np.testing.assert_allclose(value, A @ np.ones(3) + B @ np.ones(2), rtol=1e-14)
    np.testing.assert_allclose(cov, A @ Ca @ A.T + B @ Cb @ B.T, rtol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_one_terms_jacobian_is_the_whole_functions(seed: int) -> None:
    """f = Σ_k g_k(b_k) + h(b_0, b_1): the blocks 2.. each move one term, whose own function
    (``partial``) gives the same covariance as f's."""
    rng = np.random.default_rng(seed)
    M = [rng.normal(size=(3, 2)) for _ in range(4)]

    def g(k: int, v: np.ndarray) -> np.ndarray:
        return np.sin(M[k] @ v) + (M[k] @ v) ** 2

    def f(b):
        return np.cos(b[0] * b[1]).sum() + sum(g(k, b[2 + k]) for k in range(4))

    blocks = [rng.normal(size=2) for _ in range(6)]
    covs = [np.eye(2) * 0.01 for _ in range(6)]
    steps = [1e-6] * 6
    whole = propagate(f, blocks, covs, steps)
    split = propagate(f, blocks, covs, steps, {2 + k: (lambda v, k=k: g(k, v)) for k in range(4)})
    np.testing.assert_allclose(split[0], whole[0])
    np.testing.assert_allclose(split[1], whole[1], rtol=1e-7, atol=1e-12)
    for k in range(4):  # and each block's own Jacobian
        np.testing.assert_allclose(
            jacobian(lambda b, k=k: g(k, b[0]), [blocks[2 + k]], 0, 1e-6), jacobian(f, blocks, 2 + k, 1e-6), atol=1e-7
        )
