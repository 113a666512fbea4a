"""Sessions of the reference campaign design (CAMPAIGN.md) shot on a simulated robot."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.kinematics import PROXIMAL, UnreachableError, forward, to_world
from calib.model import JOINTS, Model
from calib.program import iso_program
from calib.rotations import apply
from calib.simulate.robot import execute, nest_position
from calib.simulate.scenario import Scenario

Array = NDArray[np.float64]
START = datetime(2026, 11, 2, 8, 0, 0)


@dataclass(frozen=True)
class SessionData:
    """One session as the instruments would export it.

    ``tracker`` has ``pose, target, x, y, z, time, sigma`` (mm, Φ_L); ``robot`` the
    controller log (``pose, q1 … q6`` and, for ISO sessions, ``cycle, point, cmd_*``) or None.
    """

    key: str
    tracker: pd.DataFrame
    robot: pd.DataFrame | None


def shoot(scenario: Scenario, p_W: Array, rng: np.random.Generator) -> tuple[Array, Array]:
    """Tracker measurements of SMR centres ``p_W : (n, 3)``: ``(p_L (n, 3), sigma (n,))``.

    Noise is drawn in the tracker's spherical coordinates (range, two transverse directions).
    """
    p_L = apply(scenario.T_L_W, p_W)
    d = np.linalg.norm(p_L, axis=1)
    r = p_L / d[:, None]
    az = np.cross([0.0, 0.0, 1.0], r)
    az /= np.linalg.norm(az, axis=1, keepdims=True)
    el = np.cross(r, az)
    nz = scenario.noise
    s_r = nz.range_a + nz.range_b * d
    s_t = nz.trans_a + nz.trans_b * d
    e = rng.standard_normal((len(d), 3))
    noisy = p_L + (s_r * e[:, 0])[:, None] * r + (s_t * e[:, 1])[:, None] * az + (s_t * e[:, 2])[:, None] * el
    sigma = np.sqrt((s_r**2 + 2 * s_t**2) / 3.0)
    return noisy, sigma


def _tracker_table(scenario: Scenario, pose: NDArray[np.integer], target: list[str], p_W: Array,
                   rng: np.random.Generator, start: datetime) -> pd.DataFrame:
    p_L, sigma = shoot(scenario, p_W, rng)
    times = [(start + timedelta(seconds=4 * k)).isoformat() for k in range(len(pose))]
    return pd.DataFrame({"pose": np.asarray(pose, dtype=np.int64), "target": target, "x": p_L[:, 0],
                         "y": p_L[:, 1], "z": p_L[:, 2], "time": times, "sigma": sigma})


def _robot_table(q: Array, extra: pd.DataFrame | None = None) -> pd.DataFrame:
    df = pd.DataFrame(q, columns=list(JOINTS))
    df.insert(0, "pose", np.arange(1, len(q) + 1, dtype=np.int64))
    if extra is not None:
        df = pd.concat([df[["pose"]], extra.reset_index(drop=True), df[list(JOINTS)]], axis=1)
    return df


def _static(scenario: Scenario, key: str, names: list[str], p_0_or_W: Array, repeats: int,
            start: datetime, in_world: bool) -> SessionData:
    p = np.repeat(p_0_or_W, repeats, axis=0)
    p_W = p if in_world else to_world(scenario.truth, p)
    target = [n for n in names for _ in range(repeats)]
    pose = np.arange(1, len(p) + 1)
    return SessionData(key, _tracker_table(scenario, pose, target, p_W, scenario.rng(key), start), None)


def guide_program(home: Array, n: int = 25, span: float = 300.0) -> Array:
    """q1 stepping one way over ±span, every other joint at home: (n, 6)."""
    q = np.tile(home, (n, 1))
    q[:, 0] = home[0] + np.linspace(-span, span, n)
    return q


def sweep_program(model: Model, mech: str, joint: str, step: float = 2.0, span: float = 130.0) -> Array:
    """One proximal joint from home in ``step`` over ``span`` (deg), the others at home.

    The direction is the one that keeps the mechanism assemblable and above the plate.
    """
    home = np.array(model.home_vector())
    col = int(joint[1:]) - 1
    if col not in PROXIMAL[mech]:
        raise ValueError(f"{joint} is not a proximal joint of {mech}")
    offsets = np.arange(0.0, span + 1e-9, step)
    for sign in (1.0, -1.0):
        q = np.tile(home, (len(offsets), 1))
        q[:, col] += sign * offsets
        try:
            kin = forward(model, q)
        except UnreachableError:
            continue
        if min(p[:, 2].min() for name, p in kin.points.items() if name.endswith(mech[1])) > 0.0:
            return q
    raise ValueError(f"no sweep direction of {joint} keeps {mech} assemblable")


def link_program(home: Array, mech: str, n: int = 50, amplitude: float = 55.0) -> Array:
    """Home, then ``n`` poses with q_a and q_c moving mostly in opposite directions."""
    ja, jc = PROXIMAL[mech]
    t = 2 * np.pi * np.arange(n) / n
    q = np.tile(home, (n + 1, 1))
    q[1:, ja] += amplitude * np.sin(t + 0.3)
    q[1:, jc] -= amplitude * np.sin(t + 0.3 + 0.6 * np.sin(2 * t))
    return q


def _nest_session(scenario: Scenario, key: str, q: Array, nest_names: list[str], start: datetime) -> SessionData:
    rng = scenario.rng(key)
    run = execute(scenario, q, rng)
    by_name = {n.name: n for n in scenario.nests}
    p_0 = np.stack([nest_position(run.kin, by_name[name]) for name in nest_names], axis=1)  # (n, k, 3)
    pose = np.repeat(np.arange(1, len(q) + 1), len(nest_names))
    target = nest_names * len(q)
    p_W = to_world(scenario.truth, p_0.reshape(-1, 3))
    return SessionData(key, _tracker_table(scenario, pose, target, p_W, rng, start), _robot_table(q))


def sweep_nests(scenario: Scenario, mech: str, joint: str) -> list[str]:
    """Nests shot in a sweep: the driven proximal link's and those of the distal link on the unmoving one."""
    links = scenario.layout[mech]
    i = mech[1]
    driven_a = int(joint[1:]) - 1 == PROXIMAL[mech][0]
    shot = (f"L{i}1", f"L{i}4") if driven_a else (f"L{i}3", f"L{i}2")
    return [n for link in shot for n in links[link]]


def simulate_program(scenario: Scenario, program: pd.DataFrame, key: str, start: datetime = START) -> SessionData:
    """Run a controller program (an ISO log: ``pose, cycle, point, cmd_*, q1 … q6``) and shoot the tool SMR."""
    rng = scenario.rng(key)
    q = program[list(JOINTS)].to_numpy(dtype=float)
    run = execute(scenario, q, rng)
    p_W = to_world(scenario.truth, run.kin.p_S)
    tool = str(scenario.targets["tool"])
    tracker = _tracker_table(scenario, program["pose"].to_numpy(), [tool] * len(q), p_W, rng, start)
    return SessionData(key, tracker, program.reset_index(drop=True))


def simulate_campaign(scenario: Scenario, nominal: Model, iso_sessions: int = 1) -> list[SessionData]:
    """Every session of the reference design, with the ISO path commanded by ``nominal``."""
    truth = scenario.truth
    home = np.array(truth.home_vector())
    k = len(scenario.plate_spots)
    starts = (START + timedelta(hours=h) for h in range(100))
    world = list(scenario.targets["world"])  # type: ignore[call-overload]
    sessions = [
        _static(scenario, "world/nests", world, np.stack([scenario.world_nests[n] for n in world]), 5,
                next(starts), in_world=True),
        _static(scenario, "world/plate", [f"PLATE{j + 1:02d}" for j in range(k)], scenario.plate_spots, 1,
                next(starts), in_world=False),
        _static(scenario, "world/origin", [str(scenario.targets["origin"])], scenario.origin_smr[None], 5,
                next(starts), in_world=False),
    ]
    q = guide_program(home)
    rng = scenario.rng("world/guide")
    run = execute(scenario, q, rng)
    base = scenario.base_smr + np.column_stack([run.q_true[:, 0] + truth["dq1"], np.zeros((len(q), 2))])
    tracker = _tracker_table(scenario, np.arange(1, len(q) + 1), [str(scenario.targets["base"])] * len(q),
                             to_world(truth, base), rng, next(starts))
    sessions.append(SessionData("world/guide", tracker, _robot_table(q)))
    for mech in ("m1", "m2"):
        for col in PROXIMAL[mech]:
            joint = f"q{col + 1}"
            sessions.append(_nest_session(scenario, f"joints/{mech}_{joint}", sweep_program(truth, mech, joint),
                                          sweep_nests(scenario, mech, joint), next(starts)))
        names = [n for link in scenario.layout[mech].values() for n in link]
        sessions.append(_nest_session(scenario, f"links/{mech}", link_program(home, mech), names, next(starts)))
    program = iso_program(nominal, dict(scenario.iso))
    for s in range(iso_sessions):
        sessions.append(simulate_program(scenario, program, f"iso/nominal/s{s + 1:02d}", next(starts)))
    return sessions
