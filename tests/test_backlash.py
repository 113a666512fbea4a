"""The guide's backlash law (MODEL.md): direction of the last q1 move, lag, compensation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.backlash import backlash_direction, backlash_lag, carriage_q1, compensate_backlash, with_backlash
from calib.iso.program import iso_program, iso_start_q1
from calib.kinematics import forward
from calib.model import load_model

NOMINAL = load_model(Path(__file__).resolve().parents[1] / "raw" / "nominal.yaml")
ISO = {"centre": [15.0, -3.7, 106.6], "half_size": [150.0, 60.0, 40.0], "cycles": 3, "gamma": 180.0}


@pytest.mark.parametrize(
    ("q1", "start", "expected"),
    [
        # the first move is from home: 0 -> 10 is +x
        ([10.0, 20.0, 5.0], 0.0, [1, 1, -1]),
        ([-10.0, -5.0], 0.0, [-1, 1]),
        # zero moves keep the direction of the last non-zero one
        ([10.0, 10.0, 10.0, 4.0, 4.0, 9.0], 0.0, [1, 1, 1, -1, -1, 1]),
        # no move at all yet: the carriage homed from below, +x
        ([0.0, 0.0, -3.0], 0.0, [1, 1, -1]),
        ([5.0, 5.0], 5.0, [1, 1]),
        # the start is not always 0 (an ISO path starts at P1)
        ([100.0, 80.0], 120.0, [-1, -1]),
    ],
)
def test_direction_of_the_last_move(q1: list[float], start: float, expected: list[int]) -> None:
    assert backlash_direction(q1, start).tolist() == [float(e) for e in expected]


def test_initial_direction_can_be_chosen() -> None:
    assert backlash_direction([0.0, 0.0, 2.0], 0.0, initial=-1.0).tolist() == [-1.0, -1.0, 1.0]


def test_lag_is_half_the_lost_motion_against_the_move() -> None:
    model = NOMINAL.replace(b_q1=0.08)
    assert carriage_q1(model, [10.0, 5.0, 5.0], 0.0).tolist() == pytest.approx([9.96, 5.04, 5.04], abs=1e-12)
    assert backlash_lag(0.08, [1.0, -1.0]).tolist() == pytest.approx([-0.04, 0.04])


def test_zero_backlash_changes_nothing() -> None:
    q = np.tile(NOMINAL.home_vector(), (4, 1))
    q[:, 0] = [10.0, -20.0, -20.0, 5.0]
    assert np.array_equal(with_backlash(NOMINAL, q, 0.0), q)


def test_forward_sees_the_lag_along_x() -> None:
    """A lag of the carriage moves the tool SMR by the same amount along x_0 and nowhere else."""
    model = NOMINAL.replace(b_q1=0.1)
    q = np.tile(NOMINAL.home_vector(), (3, 1))
    q[:, 0] = [50.0, 20.0, 20.0]
    moved = forward(model, with_backlash(model, q, 0.0)).p_S - forward(model, q).p_S
    assert moved == pytest.approx(np.array([[-0.05, 0, 0], [0.05, 0, 0], [0.05, 0, 0]]), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-300, 300, allow_nan=False).map(lambda v: round(v, 1)), min_size=1, max_size=40),
    st.floats(0.0, 0.2),
)
def test_compensation_puts_the_carriage_on_target(targets: list[float], b: float) -> None:
    """Commands of :func:`compensate_backlash` executed with the lag land on the targets.

    Holds whenever every move between distinct targets is larger than the compensation.
    """
    model = NOMINAL.replace(b_q1=b)
    targets_arr = np.array(targets)
    steps = np.abs(np.diff(np.concatenate([[0.0], targets_arr])))
    if np.any((steps > 0) & (steps <= b)):
        return
    cmd = compensate_backlash(model, targets_arr, 0.0)
    assert carriage_q1(model, cmd, 0.0) == pytest.approx(targets_arr, abs=1e-12)


def test_iso_program_compensates_from_p1() -> None:
    """Before calibration (b_q1 = 0) no compensation; with b_q1 the first move is P1 -> P9."""
    plain = iso_program(NOMINAL, ISO)
    model = NOMINAL.replace(b_q1=0.076)
    comp = iso_program(model, ISO)
    assert np.array_equal(plain[["q2", "q3", "q4", "q5", "q6"]], comp[["q2", "q3", "q4", "q5", "q6"]])
    s = backlash_direction(plain["q1"].to_numpy(), iso_start_q1(plain))
    assert (comp["q1"] - plain["q1"]).to_numpy() == pytest.approx(0.038 * s, abs=1e-12)
    # P9 lies at −x of P1 in this box (corner C8 is (−, +, +)): the first move is in −x
    assert s[0] == -1.0 and comp["point"].iloc[0] == "P9"
    # executed with the lag, every pose's carriage is where the inverse kinematics put it
    reached = carriage_q1(model, comp["q1"].to_numpy(), iso_start_q1(plain))
    assert reached == pytest.approx(plain["q1"].to_numpy(), abs=1e-12)
