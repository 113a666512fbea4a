"""Which nests trace which joint axis, derived from a five-bar's links and joints.

Links of mechanism i: L{i}0 (the base, i.e. the tracker frame), L{i}1 … L{i}4. Joints
join two links: A (L0, L1), B (L1, L2), C (L0, L3), D (L3, L4), E (L2, L4); the first link
of each pair is the one nearer to the base. q_a turns A, q_c turns C.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from calib.kinematics import PROXIMAL

JOINT_LINKS = {"A": ("0", "1"), "B": ("1", "2"), "C": ("0", "3"), "D": ("3", "4"), "E": ("2", "4")}
DRIVEN = {"a": "A", "c": "C"}
BASE = "0"


@dataclass(frozen=True)
class View:
    """Nests of ``traced`` seen from the frame of ``frame`` circle about ``joint``.

    ``frame`` is ``"L"`` (the tracker frame, fixed to the base) or a link name like ``"L23"``.
    """

    joint: str
    frame: str
    traced: str


def _link(mech: str, digit: str) -> str:
    return f"L{mech[1]}{digit}"


def joint_role(mech: str, joint: str) -> str:
    """``"a"`` or ``"c"`` for a proximal joint name (``q4`` of ``m2`` is ``"a"``)."""
    col = int(joint[1:]) - 1
    ja, jc = PROXIMAL[mech]
    if col == ja:
        return "a"
    if col == jc:
        return "c"
    raise ValueError(f"{joint} is not a proximal joint of {mech} (expected q{ja + 1} or q{jc + 1})")


def sweep_views(mech: str, joint: str) -> list[View]:
    """Joints traced in the tracker frame while one proximal joint sweeps, all others locked.

    The locked proximal joint welds its link to the base; any other link hinged to the base
    group then turns about that hinge, which is fixed in the tracker frame.
    """
    moving = DRIVEN[joint_role(mech, joint)]
    locked = "C" if moving == "A" else "A"
    ground = {BASE, JOINT_LINKS[locked][1]}
    views = []
    for name, (p, q) in JOINT_LINKS.items():
        if name == locked:
            continue
        if (p in ground) != (q in ground):
            child = q if p in ground else p
            views.append(View(f"{name}{mech[1]}", "L", _link(mech, child)))
    return views


def link_views(mech: str, layout: Mapping[str, Sequence[str]]) -> list[View]:
    """Joints between two moving links, each seen in the frame of a link with three nests.

    The frame is the link nearer to the base when it has three nests, else the other one.
    """
    views = []
    for name, (p, q) in JOINT_LINKS.items():
        if BASE in (p, q):
            continue
        lp, lq = _link(mech, p), _link(mech, q)
        for frame, traced in ((lp, lq), (lq, lp)):
            if len(layout.get(frame, [])) >= 3 and layout.get(traced):
                views.append(View(f"{name}{mech[1]}", frame, traced))
                break
    return views
