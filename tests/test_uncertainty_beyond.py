"""The budget's term of the carriage beyond the tool poses' travel (calib.uncertainty.beyond):
the guide's smooth path, its change beyond the span, the covariance in Φ_W, the budget table's
round trip, and the term in a position's covariance."""

from __future__ import annotations

import numpy as np
import pytest

from calib.rotations import euler_xyz_to_matrix
from calib.uncertainty.beyond import beyond_covariance, beyond_shift, guide_path
from calib.uncertainty.budget import TERMS, Budget, position_covariance_parts

#: the guide session's poses (CAMPAIGN.md: about 25 over ±300 mm)
Q1 = np.linspace(-300.0, 300.0, 25)
#: the simulated tracker's noise per coordinate (mm)
NOISE = 0.007


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_the_guide_path_recovers_a_bend_within_the_noise(seed: int) -> None:
    # a 40 µm bow and a 15 µm S along z_0, a 20 µm tilt along y_0 (what the map's bias takes)
    rng = np.random.default_rng(seed)
    u = Q1 / 300.0
    true = np.column_stack([0 * u, 0.02 * u, 0.04 * u**2 + 0.015 * 0.5 * (5 * u**3 - 3 * u)])
    path = guide_path(Q1, true + rng.normal(0.0, NOISE, true.shape))
    # the fit of a few terms to 25 shots: its error ~ σ √(p/n), well below one shot's noise
    assert np.sqrt(np.mean((path - true) ** 2)) < 0.5 * NOISE


def test_the_guide_path_of_a_straight_guide_is_mostly_flat() -> None:
    # 200 straight guides, shot with noise alone: the criterion keeps most paths flat (no term);
    # where it takes a wiggle of the noise for a bend, the change over the last 90 mm stays
    # within a few shots' noise (a polynomial's end is where its noise is largest)
    changes = []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        path = guide_path(Q1, rng.normal(0.0, NOISE, (len(Q1), 3)))
        change = beyond_shift(np.column_stack([Q1, path]), (-210.0, 215.0), np.array([-300.0, 300.0]))
        changes.append(np.abs(change).max() / NOISE)
    assert np.median(changes) == 0.0
    assert np.percentile(changes, 90) < 1.5 and max(changes) < 4.0


PATH = np.column_stack([Q1, 0 * Q1, 0.03 * (Q1 / 300.0) ** 2, -0.01 * Q1 / 300.0])


@pytest.mark.parametrize(
    ("q1", "expected_um"),
    [
        (0.0, (0.0, 0.0, 0.0)),
        (-200.0, (0.0, 0.0, 0.0)),  # the span's end
        (200.0, (0.0, 0.0, 0.0)),
        # beyond: the path's change from the end, by hand: 30 (u² − (2/3)²) µm, −10 (u − 2/3) µm
        (-300.0, (0.0, 30.0 * (1 - 4 / 9), -10.0 * (-1 + 2 / 3))),
        (250.0, (0.0, 30.0 * ((5 / 6) ** 2 - 4 / 9), -10.0 * (5 / 6 - 2 / 3))),
        (350.0, (0.0, 30.0 * (1 - 4 / 9), -10.0 * (1 - 2 / 3))),  # held beyond the guide's travel
    ],
)
def test_the_change_is_zero_within_the_span_and_the_path_s_beyond(q1: float, expected_um: tuple) -> None:
    d = beyond_shift(PATH, (-200.0, 200.0), [q1])[0]
    # the path is linear between the guide's shots, 25 mm apart: within 0.1 µm of the bow
    assert 1e3 * d == pytest.approx(expected_um, abs=0.1)


def test_no_path_or_no_span_is_no_term() -> None:
    assert not beyond_shift(np.zeros((0, 4)), (-200.0, 200.0), [300.0]).any()
    assert not beyond_shift(PATH, (float("nan"), float("nan")), [300.0]).any()


def test_the_covariance_is_each_axis_change_squared_turned_into_phi_w() -> None:
    # Φ_0 turned 90° about z_W: its y axis is −x_W, so a change along y_0 is a variance along x_W
    R_W0 = euler_xyz_to_matrix(0.0, 0.0, 90.0)
    C = beyond_covariance(PATH, (-200.0, 200.0), R_W0, [-300.0])[0]
    dy, dz = 0.03 * (1 - 4 / 9), -0.01 * (-1 + 2 / 3)
    assert C == pytest.approx(np.diag([dy**2, 0.0, dz**2]), abs=1e-12)


def _budget(path: np.ndarray, span: tuple[float, float]) -> Budget:
    return Budget(
        ("x_W",),
        np.array([[1e-6]]),
        np.diag([4e-5, 4e-5, 4e-5]),
        np.diag([1e-5, 1e-5, 1e-5]),
        np.diag([2e-5, 2e-5, 2e-5]),
        3e-6,
        np.array([-200.0, -100.0, 300.0]),
        np.array([200.0, 100.0, 500.0]),
        span,
        path,
    )


def test_the_budget_table_keeps_the_span_and_the_path() -> None:
    budget = _budget(PATH, (-200.0, 200.0))
    table = budget.to_table({"carriage beyond": "the guide session"})
    back = Budget.from_table(table, budget.names, budget.cov)
    assert back.span == (-200.0, 200.0)
    np.testing.assert_allclose(back.path, PATH)
    row = table.set_index("term").loc["carriage beyond"]
    # its number: the largest change per coordinate, at −300 mm: √((dy² + dz²)/3)
    dy, dz = 0.03 * (1 - 4 / 9), -0.01 * (-1 + 2 / 3)
    assert row["value"] == pytest.approx(np.sqrt((dy**2 + dz**2) / 3.0)) and row["source"] == "the guide session"


def test_a_budget_table_without_guide_rows_has_no_term() -> None:
    table = _budget(np.zeros((0, 4)), (float("nan"), float("nan"))).to_table({})
    assert "carriage beyond" not in set(table["term"]) and table["path"].isna().all()
    back = Budget.from_table(table, ("x_W",), np.array([[1e-6]]))
    assert back.path.shape == (0, 4) and np.isnan(back.span).all()


def test_a_position_s_covariance_holds_the_term_beyond_the_span_only(nominal) -> None:
    budget = _budget(PATH, (-200.0, 200.0))
    q = np.tile([nominal.home[j] for j in ("q1", "q2", "q3", "q4", "q5", "q6")], (2, 1))
    q[:, 0] = [0.0, -300.0]
    parts = position_covariance_parts(budget, nominal, q, np.zeros((2, 3)))
    assert tuple(parts) == TERMS
    assert not parts["carriage beyond"][0].any()
    R_W0 = euler_xyz_to_matrix(*(nominal[n] for n in ("gamma_W", "beta_W", "alpha_W")))
    expected = beyond_covariance(PATH, (-200.0, 200.0), R_W0, [-300.0])[0]
    np.testing.assert_allclose(parts["carriage beyond"][1], expected)
    assert np.trace(parts["carriage beyond"][1]) > 0


def test_the_stage_reads_the_guide_rows_back_from_the_lack_of_fit_table() -> None:
    from calib.identify.lack_of_fit import guide_lack_rows, guide_rows_of

    rng = np.random.default_rng(7)
    rows = np.column_stack([Q1, rng.normal(0, NOISE, (len(Q1), 6))])
    table = guide_lack_rows(rows)
    np.testing.assert_allclose(guide_rows_of(table), rows[:, :4])
    assert guide_rows_of(table.iloc[0:0]).shape == (0, 4)
    torn = table.drop(index=table.index[(table["map"] == "guide y") & (table["row"] == "data")][:3])
    with pytest.raises(ValueError, match=r"the guide rows' axes are not at the same q1 \(guide x: 25, guide y: 22"):
        guide_rows_of(torn)
