"""calib.identify.joint_refit: the joints' maps as the refinement's coefficients, and the sweeps'
fits against the refined maps (issue 18)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from calib.error_maps import ErrorMaps, GuideMap, JointMap, joint_errors
from calib.identify.error_maps import MapFit, harmonics
from calib.identify.joint_refit import TERMS, determined, refitted, refitted_fits, start, with_coefficients

MAPS = ErrorMaps(
    GuideMap(0.0, 200.0, 0.0, (0.0, 0.001)),
    {
        "q2": JointMap(10.0, (0.002,), (-0.001,), (-60.0, 70.0)),
        "q3": JointMap(-5.0, (), (), (-65.0, 65.0)),
        "q5": JointMap(0.0, (0.001, 0.0005), (0.0, -0.002), (-40.0, 90.0)),
    },
)


def test_start_pads_the_harmonics_a_sweep_did_not_choose_with_zeros() -> None:
    joints, coef = start(MAPS)
    assert joints == ("q2", "q3", "q5")
    np.testing.assert_array_equal(coef, [[0.002, -0.001, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.001, 0.0, 0.0005, -0.002]])
    assert start(ErrorMaps())[1].shape == (0, TERMS)


@given(st.lists(st.floats(-0.01, 0.01), min_size=3 * TERMS, max_size=3 * TERMS))
def test_the_coefficients_round_trip_and_keep_each_map_in_place(values: list[float]) -> None:
    joints, _ = start(MAPS)
    coef = np.array(values).reshape(3, TERMS)
    maps = with_coefficients(MAPS, joints, coef)
    np.testing.assert_array_equal(start(maps)[1], coef)
    assert maps.guide == MAPS.guide
    for joint in joints:
        assert (maps.joints[joint].home, maps.joints[joint].span) == (MAPS.joints[joint].home, MAPS.joints[joint].span)


def test_with_coefficients_is_the_error_the_kinematics_apply() -> None:
    # q2 at 100° (home 10°): 0.003·(sin 100° − sin 10°) + 0.004·(cos 200° − cos 20°)
    maps = with_coefficients(MAPS, ("q2",), np.array([[0.003, 0.0, 0.0, 0.004]]))
    q = np.array([[0.0, 100.0, 0.0, 0.0, 0.0, 0.0]])
    r = np.radians
    by_hand = 0.003 * (np.sin(r(100)) - np.sin(r(10))) + 0.004 * (np.cos(r(200)) - np.cos(r(20)))
    assert joint_errors(maps, q)[0, 1] == pytest.approx(by_hand, abs=1e-15)


def _sweep(coef: np.ndarray, noise: float = 0.0) -> MapFit:
    """A sweep's fit whose deviations are the harmonics of ``coef`` (plus noise), as the sweep
    would have kept them without a map (order 0)."""
    q = np.linspace(-60.0, 70.0, 27)
    deviation = harmonics(q, 2) @ coef + np.random.default_rng(3).normal(0.0, noise, len(q))
    deviation -= deviation.mean()
    rms = float(np.sqrt(np.mean(deviation**2)))
    return MapFit("q2", 0, (), (), (), rms, rms, len(q), "deg", q, deviation, deviation, np.zeros((0, 0)))


def test_a_refitted_sweep_is_left_with_its_noise() -> None:
    coef = np.array([0.002, -0.001, 0.0015, 0.0005])
    fit = _sweep(coef, noise=0.0002)
    cov = np.diag([1e-8, 4e-8, 9e-8, 1.6e-7])
    new = refitted(fit, JointMap(10.0, tuple(coef[0::2]), tuple(coef[1::2])), cov)
    assert new.order == 2 and new.terms == ("sin1", "cos1", "sin2", "cos2")
    assert new.value == pytest.approx(tuple(coef)) and new.std == pytest.approx((1e-4, 2e-4, 3e-4, 4e-4))
    np.testing.assert_array_equal(new.deviation, fit.deviation)
    assert fit.rms_with > 0.001 and new.rms_with == pytest.approx(0.0002, rel=0.35)
    assert abs(float(np.mean(new.residual))) < 1e-15


def test_refitted_fits_take_each_joints_block_of_the_covariance() -> None:
    joints, coef = start(MAPS)
    cov = np.diag(np.arange(1.0, 1.0 + TERMS * len(joints))) * 1e-8
    fit = _sweep(np.zeros(TERMS))
    q5 = refitted_fits([dataclasses.replace(fit, map="q5")], MAPS, cov)[0]
    assert q5.std == pytest.approx(tuple(np.sqrt(np.arange(9.0, 13.0) * 1e-8)))
    assert q5.value == pytest.approx(tuple(coef[2]))


@pytest.mark.parametrize(
    ("variances", "expected"),
    [
        ([1e-6, 2e-6, 20e-6, 24e-6], 2),  # under and over half the prior's 25e-6 deg²
        ([12.4e-6, 12.6e-6, 0.0, 30e-6], 2),  # at the threshold 12.5e-6
        ([25e-6] * 4, 0),  # the prior alone
    ],
)
def test_determined_counts_the_directions_the_data_narrowed(variances: list[float], expected: int) -> None:
    # rotated, so that the count is over directions, not over coefficients
    Q = np.linalg.qr(np.random.default_rng(7).normal(size=(4, 4)))[0]
    assert determined(Q @ np.diag(variances) @ Q.T) == expected


def test_a_refitted_map_says_how_much_of_it_the_data_determine() -> None:
    fit = _sweep(np.zeros(TERMS))
    assert fit.determined is None
    new = refitted(fit, JointMap(0.0, (0.0, 0.0), (0.0, 0.0)), np.diag([20e-6, 22e-6, 5e-6, 6e-6]))
    assert new.determined == 2
