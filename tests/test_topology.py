"""Which nests trace which joint axis follows from the five-bar's links and joints."""

from __future__ import annotations

import pytest

from calib.identify.topology import View, joint_role, link_views, sweep_views

LAYOUT = {"L21": ["N1", "N2", "N3"], "L22": ["N4"], "L23": ["N5", "N6", "N7"], "L24": ["N8", "N9", "N10"]}


@pytest.mark.parametrize(
    "mech, joint, expected",
    [
        ("m2", "q4", [View("A2", "L", "L21"), View("D2", "L", "L24")]),  # q_a sweeps: L24 turns about D
        ("m2", "q5", [View("B2", "L", "L22"), View("C2", "L", "L23")]),  # q_c sweeps: L22 turns about B
        ("m1", "q2", [View("A1", "L", "L11"), View("D1", "L", "L14")]),
        ("m1", "q3", [View("B1", "L", "L12"), View("C1", "L", "L13")]),
    ],
)
def test_sweep_views(mech: str, joint: str, expected: list[View]) -> None:
    assert sweep_views(mech, joint) == expected


def test_link_views_use_a_three_nest_frame() -> None:
    assert link_views("m2", LAYOUT) == [View("B2", "L21", "L22"), View("D2", "L23", "L24"), View("E2", "L24", "L22")]


def test_link_views_fall_back_to_the_other_link() -> None:
    layout = {**LAYOUT, "L23": ["N5"], "L22": ["N4", "N11", "N12"]}
    views = link_views("m2", layout)
    assert View("D2", "L24", "L23") in views  # L23 has one nest: seen from L24 instead
    assert View("E2", "L22", "L24") in views


@pytest.mark.parametrize("mech, joint", [("m1", "q4"), ("m2", "q2"), ("m2", "q6")])
def test_joint_role_refuses_foreign_joints(mech: str, joint: str) -> None:
    with pytest.raises(ValueError, match=f"{joint} is not a proximal joint of {mech}"):
        joint_role(mech, joint)
