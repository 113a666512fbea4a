"""Degenerate input is refused with FitError and a message that says what was expected."""

import numpy as np
import pytest

from calib.fit import FitError, fit_circle, fit_line, fit_plane, fit_rigid, frame_from_points
from tests.support.reference_fits import circle_reference


def circle(points):
    """fit_circle with the workflow's default arc limit."""
    return fit_circle(points, min_arc_deg=20.0)


RNG = np.random.default_rng(0)
GOOD = RNG.uniform(-100, 100, (6, 3)) + 5000
LINE = np.outer(np.arange(6.0), [1.0, 2.0, 3.0]) + 5000
SAME = np.tile([5000.0, 1.0, 2.0], (5, 1))
NAN = GOOD.copy()
NAN[2, 1] = np.nan
INF = GOOD.copy()
INF[4, 0] = np.inf
ARC_10 = circle_reference(
    np.random.default_rng(1), n=10, radius=100.0, arc_deg=10.0, sigma=0.001, offset=(5000, 0, 0)
).points


@pytest.mark.parametrize(
    "fit, args, match",
    [
        (circle, (GOOD[:2],), r"need at least 3 points for a circle, got 2"),
        (circle, (np.empty((0, 3)),), r"need at least 3 points for a circle, got 0"),
        (circle, (NAN,), r"points must be finite; NaN or inf in rows \[2\]"),
        (circle, (INF,), r"points must be finite; NaN or inf in rows \[4\]"),
        (circle, (SAME,), r"all 5 points coincide"),
        (circle, (LINE,), r"collinear; a circle needs at least 3 non-collinear points"),
        (circle, (np.vstack([GOOD[:2], GOOD[:1]]),), r"collinear"),  # 2 distinct points
        (circle, (ARC_10,), r"arc of 10\.0° .*shorter than min_arc_deg = 20\.0°"),
        (lambda p: fit_circle(p, min_arc_deg=12.5), (ARC_10,), r"min_arc_deg = 12\.5°"),
        (lambda p: fit_circle(p, min_arc_deg=-1), (GOOD,), r"min_arc_deg must be in \[0, 360\)"),
        (circle, (GOOD[:, :2],), r"points must have shape \(n, 3\), got \(6, 2\)"),
        (circle, (GOOD[0],), r"points must have shape \(n, 3\), got \(3,\)"),
        (circle, ([["a", "b", "c"]] * 3,), r"points must be a numeric \(n, 3\) array"),
        (fit_plane, (GOOD[:2],), r"need at least 3 points for a plane, got 2"),
        (fit_plane, (NAN,), r"finite"),
        (fit_plane, (SAME,), r"coincide"),
        (fit_plane, (LINE,), r"collinear; a plane needs at least 3 non-collinear points"),
        (fit_line, (GOOD[:1],), r"need at least 2 points for a line, got 1"),
        (fit_line, (NAN,), r"finite"),
        (fit_line, (SAME,), r"all 5 points coincide; a line needs points that are spread out"),
        (
            fit_rigid,
            (GOOD, GOOD[:5]),
            r"src and dst must have the same shape \(n, 3\), "
            r"got \(6, 3\) and \(5, 3\)",
        ),
        (fit_rigid, (GOOD[:2], GOOD[:2]), r"need at least 3 point pairs for a rigid fit, got 2"),
        (
            fit_rigid,
            (LINE, GOOD),
            r"src points are collinear; a rigid fit needs at least 3 "
            r"non-collinear points",
        ),
        (fit_rigid, (GOOD, LINE), r"dst points are collinear"),
        (fit_rigid, (SAME, SAME[::-1]), r"all 5 src points coincide"),
        (fit_rigid, (GOOD, NAN), r"dst must be finite"),
        (frame_from_points, (GOOD[0], GOOD[0], GOOD[1]), r"b coincides with a"),
        (frame_from_points, (LINE[0], LINE[1], LINE[3]), r"a, b, c are collinear"),
        (frame_from_points, (GOOD[0], GOOD[1], GOOD[0]), r"collinear"),  # c on a
        (frame_from_points, (GOOD[:3], GOOD[3:], GOOD[[0, 2, 0]]), r"collinear \(items \[0\]\)"),
        (frame_from_points, (NAN[2], GOOD[0], GOOD[1]), r"frame points must be finite"),
        (frame_from_points, (GOOD[:2, :2], GOOD[2:4, :2], GOOD[4:, :2]), r"shape \(\.\.\., 3\), got \(2, 2\)"),
        (frame_from_points, (GOOD[:2], GOOD[:3], GOOD[:2]), r"must broadcast"),
    ],
)
def test_degenerate_input_is_refused(fit, args, match):
    with pytest.raises(FitError, match=match):
        fit(*args)


def test_fit_error_is_a_value_error():
    assert issubclass(FitError, ValueError)
