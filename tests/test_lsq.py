"""The end-effector fits' least-squares steps: Gauss–Newton to the minimum itself, the trust
region when a start is too far for plain steps, and the Jacobian at the solution."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from calib.identify import lsq


def exponential_fit(seed: int):
    """Residuals of ``a exp(b t) + c`` to 40 noisy samples, and the true ``(a, b, c)``."""
    rng = np.random.default_rng(seed)
    truth = np.array([2.0, -1.3, 0.5])
    t = np.linspace(0.0, 3.0, 40)
    y = truth[0] * np.exp(truth[1] * t) + truth[2] + rng.normal(scale=0.01, size=t.size)

    def r(x: np.ndarray) -> np.ndarray:
        return x[0] * np.exp(x[1] * t) + x[2] - y

    def jac(x: np.ndarray) -> np.ndarray:
        e = np.exp(x[1] * t)
        return np.column_stack([e, x[0] * t * e, np.ones_like(t)])

    return r, jac, truth


def reference_minimum(r, jac, x0: np.ndarray) -> np.ndarray:
    """The minimum by scipy's own solver with the exact Jacobian, at its tightest tolerances."""
    sol = optimize.least_squares(r, x0, jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return np.asarray(sol.x)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("start", [(2.1, -1.2, 0.45), (1.0, -0.5, 0.0)])
def test_gauss_newton_reaches_the_minimum_itself_with_its_jacobian(seed: int, start: tuple[float, ...]) -> None:
    r, jac, truth = exponential_fit(seed)
    x, J = lsq.fit_gauss_newton(r, np.array(start))
    want = reference_minimum(r, jac, np.array(start))
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(x, truth, atol=0.05)  # and the minimum is the truth, to the noise
    # the Jacobian returned is the one at the solution (to the central difference's accuracy)
    np.testing.assert_allclose(J, jac(x), rtol=0, atol=1e-6)


@pytest.mark.parametrize("start", [(5.0, -4.0, 0.0), (0.5, -3.0, 0.5), (6.0, -5.0, -1.0), (3.0, -0.3, 0.0)])
def test_a_start_too_far_for_plain_steps_goes_to_the_trust_region(
    start: tuple[float, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    # from these starts a Gauss–Newton step raises the cost, or twelve steps do not converge
    r, jac, _ = exponential_fit(5)
    handed = []
    trust_region = lsq.fit_polished
    monkeypatch.setattr(lsq, "fit_polished", lambda *a, **k: handed.append(1) or trust_region(*a, **k))
    x, J = lsq.fit_gauss_newton(r, np.array(start))
    assert handed == [1]
    want = reference_minimum(r, jac, np.array([2.1, -1.2, 0.45]))
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-8)
    np.testing.assert_allclose(J, jac(x), rtol=0, atol=1e-6)


def test_a_linear_problem_takes_one_step() -> None:
    rng = np.random.default_rng(7)
    A, b = rng.normal(size=(30, 4)), rng.normal(size=30)
    calls = []

    def r(x: np.ndarray) -> np.ndarray:
        calls.append(1)
        return A @ x - b

    x, J = lsq.fit_gauss_newton(r, np.zeros(4))
    np.testing.assert_allclose(x, np.linalg.lstsq(A, b, rcond=None)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, A, rtol=0, atol=1e-9)
    # one Jacobian (8 calls), the step (1), a second Jacobian whose step is at the rounding floor
    assert len(calls) <= 1 + 2 * (8 + 1)
