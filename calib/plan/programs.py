"""The robot programs of the reference campaign design (docs/CAMPAIGN.md), as joint tables.

Each builder returns the commanded joints ``q : (n, 6)`` (mm, deg) in visiting order from
home. The simulator measures them; ``medrue plan`` writes them, after checking them on
robots that differ from the nominal (:func:`perturbed_robots`), because the real robot the
programs will drive is only known to millimetres and degrees.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.kinematics import PROXIMAL, Kinematics, UnreachableError, forward, inverse
from calib.model import Model
from calib.params import PARAMETERS

__all__ = [
    "ASSEMBLY_MARGIN",
    "LOG_DECIMALS",
    "ORIGIN_SHOTS",
    "PLAN_SPREAD",
    "REFERENCE_REPEATS",
    "SHOT_SECONDS",
    "TOOL_HALF_BOX",
    "WORLD_NEST_SHOTS",
    "ToolPoses",
    "above_plate",
    "five_bar_margin_ok",
    "guide_program",
    "half_box_arg",
    "link_program",
    "perturbed_robots",
    "sweep_nests",
    "sweep_program",
    "tool_candidates",
    "tool_program",
]

Array = NDArray[np.float64]

#: decimals of a controller log's joints (1e-6 mm or deg)
LOG_DECIMALS = 6
#: seconds between two tracker shots (a shot and the robot's move to the next pose)
SHOT_SECONDS = 4
#: shots of each world nest at the start and again at the end of every session but world/nests
REFERENCE_REPEATS = 2
#: shots of each world nest in world/nests, and of the origin SMR in world/origin
WORLD_NEST_SHOTS = 5
ORIGIN_SHOTS = 5
#: five-bar margin of every pose: the fraction of the stretched length kept clear of a singularity
ASSEMBLY_MARGIN = 0.05
#: end-effector session of the reference design: poses, half box around the ISO centre
#: (mm, Φ_W), wrist roll range (deg), proximal joint wiggle (deg)
TOOL_POSES = 80
TOOL_HALF_BOX = (220.0, 90.0, 70.0)
TOOL_GAMMA = (140.0, 220.0)
TOOL_WIGGLE = 3.0
#: how far from the nominal a real robot may be, per group (mm, deg): the paper's Table 4
#: (identified − nominal: up to ~6 mm, ~1.5°); a plan must stay assemblable on all of them
PLAN_SPREAD: Mapping[int, tuple[float | None, float | None]] = {
    1: (6.0, 0.3),
    2: (None, 1.5),
    3: (5.0, 1.5),
    4: (4.0, None),
    5: (0.3, 0.3),
}


def perturbed_robots(nominal: Model, n: int, seed: int = 0) -> list[Model]:
    """``n`` robots drawn uniformly within :data:`PLAN_SPREAD` of ``nominal``.

    Examples
    --------
    >>> from calib.model import load_model  # doctest: +SKIP
    >>> len(perturbed_robots(load_model("nominal.yaml"), 4))  # doctest: +SKIP
    4
    """
    rng = np.random.default_rng([seed, 1901])
    robots = []
    for _ in range(n):
        updates = {}
        for spec in PARAMETERS:
            mm, deg = PLAN_SPREAD.get(spec.group, (None, None))
            scale = mm if spec.unit == "mm" else deg
            if scale is not None and spec.name != "dq1":
                updates[spec.name] = nominal[spec.name] + rng.uniform(-scale, scale)
        robots.append(nominal.replace(**updates))
    return robots


def guide_program(home: Array, n: int = 25, span: float = 300.0) -> Array:
    """q1 stepping one way over ±span, every other joint at home: (n, 6)."""
    q = np.tile(home, (n, 1))
    q[:, 0] = home[0] + np.linspace(-span, span, n)
    return q


def five_bar_margin_ok(model: Model, q: ArrayLike, margin: float = ASSEMBLY_MARGIN) -> NDArray[np.bool_]:
    """Per pose of ``q : (n, 6)``: forward kinematics succeeds with room to spare.

    Each five-bar's |B_i − D_i| must stay ``margin`` × (l_i2 + l_i4) inside
    [|l_i2 − l_i4|, l_i2 + l_i4] (5 % of the fully stretched length by default), and F2 ahead
    of F1 (:func:`calib.kinematics.forward`).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    try:
        return _margin_ok(model, forward(model, q), margin)
    except UnreachableError:  # one pose cannot be assembled: find which, pose by pose
        pass
    ok = np.zeros(len(q), dtype=bool)
    for k in range(len(q)):
        try:
            ok[k] = _margin_ok(model, forward(model, q[k]), margin)[0]
        except UnreachableError:
            continue
    return ok


def _margin_ok(model: Model, kin: Kinematics, margin: float) -> NDArray[np.bool_]:
    ok = np.ones(len(kin.p_S), dtype=bool)
    for i in ("1", "2"):
        l2, l4 = model[f"l_{i}2"], model[f"l_{i}4"]
        room = margin * (l2 + l4)
        bd = np.linalg.norm(kin.points[f"B{i}"] - kin.points[f"D{i}"], axis=1)
        ok &= (abs(l2 - l4) + room <= bd) & (bd <= l2 + l4 - room)
    return ok


def above_plate(model: Model, q: ArrayLike, mech: str, clearance: float = 0.0) -> bool:
    """Whether every joint point of ``mech`` stays ``clearance`` mm above the plate (z_0 > 0) at
    every pose of ``q : (n, 6)``; False when the mechanism cannot be assembled at one."""
    try:
        kin = forward(model, np.atleast_2d(np.asarray(q, dtype=float)))
    except UnreachableError:
        return False
    return bool(min(p[:, 2].min() for name, p in kin.points.items() if name.endswith(mech[1])) > clearance)


def sweep_program(
    model: Model,
    mech: str,
    joint: str,
    step: float = 2.0,
    span: float = 130.0,
    robots: Sequence[Model] = (),
) -> Array:
    """One proximal joint from home in ``step`` over ``span`` (deg), the others at home.

    The direction is the first (+, then −) that keeps the mechanism assemblable and above the
    plate on ``model``; with ``robots``, also on each of them with :data:`ASSEMBLY_MARGIN`.
    """
    home = np.array(model.home_vector())
    col = int(joint[1:]) - 1
    if col not in PROXIMAL[mech]:
        raise ValueError(f"{joint} is not a proximal joint of {mech}")
    offsets = np.arange(0.0, span + 1e-9, step)
    for sign in (1.0, -1.0):
        q = np.tile(home, (len(offsets), 1))
        q[:, col] += sign * offsets
        if above_plate(model, q, mech) and all(
            above_plate(r, q, mech) and five_bar_margin_ok(r, q).all() for r in robots
        ):
            return q
    raise ValueError(f"no sweep direction of {joint} keeps {mech} assemblable over {span:g}°")


def link_program(home: Array, mech: str, n: int = 50, amplitude: float = 55.0) -> Array:
    """Home, then ``n`` poses with q_a and q_c moving mostly in opposite directions."""
    ja, jc = PROXIMAL[mech]
    t = 2 * np.pi * np.arange(n) / n
    q = np.tile(home, (n + 1, 1))
    q[1:, ja] += amplitude * np.sin(t + 0.3)
    q[1:, jc] -= amplitude * np.sin(t + 0.3 + 0.6 * np.sin(2 * t))
    return q


def sweep_nests(links: Mapping[str, Sequence[str]], mech: str, joint: str) -> list[str]:
    """Nests shot in a sweep of ``joint``: the driven proximal link's and those of the distal
    link on the unmoving one. ``links``: campaign.yaml's ``nests:`` of ``mech`` (link -> names)."""
    i = mech[1]
    driven_a = int(joint[1:]) - 1 == PROXIMAL[mech][0]
    shot = (f"L{i}1", f"L{i}4") if driven_a else (f"L{i}3", f"L{i}2")
    return [str(n) for link in shot for n in links[link]]


class ToolPoses(NamedTuple):
    """Commanded poses of an end-effector session, in visiting order.

    ``q : (n, 6)`` the controller log; ``gamma : (n,)`` wrist roll (deg) and ``target_W : (n, 3)``
    SMR target (mm, Φ_W) given to the inverse kinematics before q2 … q5 were moved.
    """

    q: Array
    gamma: Array
    target_W: Array


def tool_program(
    truth: Model | Sequence[Model],
    nominal: Model,
    centre_W: ArrayLike,
    rng: np.random.Generator,
    n: int = TOOL_POSES,
    half_box: tuple[float, float, float] = TOOL_HALF_BOX,
    gamma: tuple[float, float] = TOOL_GAMMA,
    wiggle: float = TOOL_WIGGLE,
    max_tries: int = 100,
) -> ToolPoses:
    """Commanded poses of an end-effector session (:class:`ToolPoses`), drawn at random.

    Each pose: an SMR target uniform in ``centre_W ± half_box`` (Φ_W) and a roll γ uniform in
    ``gamma``, through the controller's (``nominal``) inverse kinematics; then q2 … q5 each
    moved by up to ± ``wiggle`` deg so that the wrist's α, β ≠ 0. Poses the inverse kinematics
    cannot reach, or without :func:`five_bar_margin_ok` on ``truth`` (one robot or several)
    and ``nominal``, are drawn again. Draws are independent, so their order is a random
    visiting order: q1 is approached from both sides.
    """
    robots = [truth] if isinstance(truth, Model) else list(truth)
    centre = np.asarray(centre_W, dtype=float)
    box = np.asarray(half_box, dtype=float)
    qs: list[Array] = []
    gs: list[float] = []
    ts: list[Array] = []
    for _ in range(max_tries * n):
        if len(qs) == n:
            break
        target = centre + rng.uniform(-1.0, 1.0, 3) * box
        g = float(rng.uniform(*gamma))
        dq = rng.uniform(-wiggle, wiggle, 4)
        try:
            q = inverse(nominal, target, g)[0]
        except UnreachableError:
            continue
        q[1:5] += dq
        q = np.round(q, LOG_DECIMALS)
        if all(five_bar_margin_ok(r, q)[0] for r in robots) and five_bar_margin_ok(nominal, q)[0]:
            qs.append(q)
            gs.append(g)
            ts.append(target)
    if len(qs) < n:
        raise ValueError(f"only {len(qs)} of {n} tool poses assemblable after {max_tries * n} draws")
    return ToolPoses(np.stack(qs), np.array(gs), np.stack(ts))


def tool_candidates(
    robots: Sequence[Model],
    nominal: Model,
    centre_W: ArrayLike,
    rng: np.random.Generator,
    n: int,
    half_box: tuple[float, float, float] = TOOL_HALF_BOX,
    gamma: tuple[float, float] = TOOL_GAMMA,
    wiggle: float = TOOL_WIGGLE,
    batch: int = 256,
) -> ToolPoses:
    """``n`` poses drawn as :func:`tool_program` draws them, checked in batches: the candidates of a
    design (:mod:`calib.plan.design`). Their order means nothing."""
    centre = np.asarray(centre_W, dtype=float)
    box = np.asarray(half_box, dtype=float)
    qs, gs, ts = [np.zeros((0, 6))], [np.zeros(0)], [np.zeros((0, 3))]
    found, drawn = 0, 0
    while found < n:
        if drawn > 100 * n:
            raise ValueError(f"only {found} of {n} tool poses assemblable after {drawn} draws")
        target = centre + rng.uniform(-1.0, 1.0, (batch, 3)) * box
        g = rng.uniform(*gamma, batch)
        dq = rng.uniform(-wiggle, wiggle, (batch, 4))
        drawn += batch
        q = np.full((batch, 6), np.nan)
        for k in range(batch):
            try:
                q[k] = inverse(nominal, target[k], float(g[k]))[0]
            except UnreachableError:
                continue
        keep = np.isfinite(q).all(axis=1)
        q, target, g, dq = q[keep], target[keep], g[keep], dq[keep]
        q[:, 1:5] += dq
        q = np.round(q, LOG_DECIMALS)
        ok = np.ones(len(q), dtype=bool)
        for robot in (nominal, *robots):
            ok[ok] = five_bar_margin_ok(robot, q[ok])
        qs.append(q[ok])
        gs.append(g[ok])
        ts.append(target[ok])
        found += int(ok.sum())
    return ToolPoses(np.concatenate(qs)[:n], np.concatenate(gs)[:n], np.concatenate(ts)[:n])


def half_box_arg(text: str) -> tuple[float, float, float]:
    """A command line's ``X,Y,Z`` half-sizes of a box (mm), each positive: an argparse ``type``.

    >>> half_box_arg("290,90,70")
    (290.0, 90.0, 70.0)
    """
    import argparse

    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(
            f"expected three positive half-sizes in mm as X,Y,Z (like 290,90,70), got {text!r}"
        )
    return (values[0], values[1], values[2])
