"""Sessions of the reference campaign design (docs/CAMPAIGN.md) shot on a simulated robot."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.iso.program import START_POINT, iso_program, iso_start_q1, target_program
from calib.kinematics import PROXIMAL, UnreachableError, inverse, to_world
from calib.model import JOINTS, Model
from calib.plan.programs import (
    LOG_DECIMALS,
    ORIGIN_SHOTS,
    REFERENCE_REPEATS,
    SHOT_SECONDS,
    TOOL_POSES,
    WORLD_NEST_SHOTS,
    guide_program,
    link_program,
    sweep_program,
    tool_program,
)
from calib.plan.programs import sweep_nests as nests_of_sweep
from calib.rotations import apply
from calib.simulate.robot import execute
from calib.simulate.scenario import Scenario

Array = NDArray[np.float64]
START = datetime(2026, 11, 2, 8, 0, 0)
#: sessions without reference shots: world/nests shoots the world nests themselves
NO_REFERENCE = ("world/nests",)


@dataclass(frozen=True)
class SessionData:
    """One session as the instruments would export it.

    ``tracker`` has ``pose, target, x, y, z, time, sigma`` (mm, Φ_L); ``robot`` the
    controller log (``pose, q1 … q6`` and, for ISO sessions, ``cycle, point, cmd_*``) or None.
    Reference shots of the world nests (:data:`NO_REFERENCE`, ``Scenario.reference_shots``)
    open and close the tracker table with ``pose`` <NA> (nullable ``Int64``; ``int64`` when a
    table has none); the writer leaves that cell empty.
    """

    key: str
    tracker: pd.DataFrame
    robot: pd.DataFrame | None


def shoot(scenario: Scenario, p_W: Array, rng: np.random.Generator, T_L_W: Array | None = None) -> tuple[Array, Array]:
    """Tracker measurements of SMR centres ``p_W : (n, 3)``: ``(p_L (n, 3), sigma (n,))``.

    Noise is drawn in the tracker's spherical coordinates (range, two transverse directions).
    ``T_L_W`` is the tracker's station (default: the scenario's).
    """
    p_L = apply(scenario.T_L_W if T_L_W is None else T_L_W, p_W)
    d = np.linalg.norm(p_L, axis=1)
    r = p_L / d[:, None]
    az = np.cross([0.0, 0.0, 1.0], r)
    az /= np.linalg.norm(az, axis=1, keepdims=True)
    el = np.cross(r, az)
    s_r, s_t, sigma = scenario.noise.at(d)
    e = rng.standard_normal((len(d), 3))
    noisy = p_L + (s_r * e[:, 0])[:, None] * r + (s_t * e[:, 1])[:, None] * az + (s_t * e[:, 2])[:, None] * el
    return noisy, sigma


def _shot_times(start: datetime, n: int) -> list[str]:
    return [(start + timedelta(seconds=SHOT_SECONDS * k)).isoformat() for k in range(n)]


def has_reference_shots(scenario: Scenario, key: str) -> bool:
    """Whether session ``key`` opens and closes with reference shots of the world nests."""
    return scenario.reference_shots and key not in NO_REFERENCE


def _tracker_table(
    scenario: Scenario,
    key: str,
    pose: NDArray[np.integer],
    target: list[str],
    p_W: Array,
    rng: np.random.Generator,
    start: datetime,
) -> pd.DataFrame:
    """The tracker export of a session: its shots of ``p_W`` (Φ_W), framed by the reference shots.

    Reference shots draw their noise from their own stream (``<key>#reference``), so switching
    them off changes no other shot; the clock runs on through all rows at :data:`SHOT_SECONDS`.
    """
    T_L_W = scenario.station(key)
    bumped = scenario.bump(key) @ T_L_W
    half = len(p_W) // 2  # the bump happens halfway through the session's poses
    first_half, first_sigma = shoot(scenario, p_W[:half], rng, T_L_W)
    second_half, second_sigma = shoot(scenario, p_W[half:], rng, bumped)
    p_L, sigma = np.vstack([first_half, second_half]), np.concatenate([first_sigma, second_sigma])
    pose_col: object = np.asarray(pose, dtype=np.int64)
    if has_reference_shots(scenario, key):
        world: list[str] = list(scenario.targets["world"])  # type: ignore[call-overload]
        names = [str(n) for n in world for _ in range(REFERENCE_REPEATS)]
        ref_W = np.stack([np.asarray(scenario.world_nests[n], dtype=float) for n in names])
        ref_rng = scenario.rng(f"{key}#reference")
        first_L, first_s = shoot(scenario, ref_W, ref_rng, T_L_W)
        last_L, last_s = shoot(scenario, ref_W, ref_rng, bumped)
        p_L, sigma = np.vstack([first_L, p_L, last_L]), np.concatenate([first_s, sigma, last_s])
        none = [pd.NA] * len(names)
        pose_col = pd.array(none + [int(v) for v in np.asarray(pose)] + none, dtype="Int64")
        target = names + list(target) + names
    return pd.DataFrame(
        {
            "pose": pose_col,
            "target": target,
            "x": p_L[:, 0],
            "y": p_L[:, 1],
            "z": p_L[:, 2],
            "time": _shot_times(start, len(p_L)),
            "sigma": sigma,
        }
    )


def _robot_table(q: Array, extra: pd.DataFrame | None = None) -> pd.DataFrame:
    df = pd.DataFrame(q, columns=list(JOINTS))
    df.insert(0, "pose", np.arange(1, len(q) + 1, dtype=np.int64))
    if extra is not None:
        df = pd.concat([df[["pose"]], extra.reset_index(drop=True), df[list(JOINTS)]], axis=1)
    return df


def _static(
    scenario: Scenario, key: str, names: list[str], p_0_or_W: Array, repeats: int, start: datetime, in_world: bool
) -> SessionData:
    p = np.repeat(p_0_or_W, repeats, axis=0)
    p_W = p if in_world else to_world(scenario.truth, p)
    target = [n for n in names for _ in range(repeats)]
    pose = np.arange(1, len(p) + 1)
    return SessionData(key, _tracker_table(scenario, key, pose, target, p_W, scenario.rng(key), start), None)


def _home_q1(scenario: Scenario) -> float:
    """Where every session but an ISO path starts from: q1 of the model's ``home:``."""
    return float(scenario.truth.home["q1"])


def _nest_session(scenario: Scenario, key: str, q: Array, nest_names: list[str], start: datetime) -> SessionData:
    rng = scenario.rng(key)
    run = execute(scenario, q, rng, _home_q1(scenario))
    by_name = {n.name: n for n in scenario.nests}
    p_0 = np.stack([run.nest(by_name[name]) for name in nest_names], axis=1)  # (n, k, 3)
    pose = np.repeat(np.arange(1, len(q) + 1), len(nest_names))
    target = nest_names * len(q)
    p_W = to_world(scenario.truth, p_0.reshape(-1, 3))
    return SessionData(key, _tracker_table(scenario, key, pose, target, p_W, rng, start), _robot_table(q))


def sweep_nests(scenario: Scenario, mech: str, joint: str) -> list[str]:
    """Nests shot in a sweep (:func:`calib.plan.programs.sweep_nests`) of the scenario's layout."""
    return nests_of_sweep(scenario.layout[mech], mech, joint)


__all__ = [
    "START",
    "SessionData",
    "shoot",
    "simulate_campaign",
    "simulate_program",
    "simulate_tool_session",
    "sweep_nests",
    "validation_program",
]


def simulate_tool_session(
    scenario: Scenario, nominal: Model, key: str, start: datetime = START, n: int = TOOL_POSES
) -> SessionData:
    """An end-effector session (``tool/ee<k>``): ``n`` poses from home, one shot of the tool SMR each."""
    rng = scenario.rng(key)
    box = {} if scenario.tool_half_box is None else {"half_box": tuple(map(float, scenario.tool_half_box))}
    q = tool_program(scenario.truth, nominal, scenario.iso["centre"], rng, n, **box).q  # type: ignore[arg-type]
    run = execute(scenario, q, rng, _home_q1(scenario))
    p_W = to_world(scenario.truth, run.p_S)
    tool = str(scenario.targets["tool"])
    tracker = _tracker_table(scenario, key, np.arange(1, len(q) + 1), [tool] * len(q), p_W, rng, start)
    return SessionData(key, tracker, _robot_table(q))


def program_q1_start(program: pd.DataFrame, home_q1: float) -> float:
    """Commanded q1 a program starts from: an ISO path's (:func:`calib.iso.program.iso_start_q1`,
    its first P1 row), else ``home_q1`` for a log without ``point`` or without a P1 row."""
    if "point" in program.columns and (program["point"].astype(str) == START_POINT).any():
        return iso_start_q1(program.assign(point=program["point"].astype(str)))
    return float(home_q1)


def simulate_program(
    scenario: Scenario, program: pd.DataFrame, key: str, start: datetime = START, q1_start: float | None = None
) -> SessionData:
    """Run a controller program (an ISO log: ``pose, cycle, point, cmd_*, q1 … q6``) and shoot the tool SMR.

    The carriage comes from ``q1_start``; by default :func:`program_q1_start` (P1 for an ISO
    path, so its first move is P1 → P9; home q1 for a log without P1).
    """
    rng = scenario.rng(key)
    q = program[list(JOINTS)].to_numpy(dtype=float)
    if q1_start is None:
        q1_start = program_q1_start(program, _home_q1(scenario))
    run = execute(scenario, q, rng, q1_start)
    p_W = to_world(scenario.truth, run.p_S)
    tool = str(scenario.targets["tool"])
    tracker = _tracker_table(scenario, key, program["pose"].to_numpy(), [tool] * len(q), p_W, rng, start)
    return SessionData(key, tracker, program.reset_index(drop=True))


#: a hold-out validation session (``validate/<name>``): targets over this many times the ISO box,
#: the wrist roll spread over this range (deg)
VALIDATION_POSES = 30
VALIDATION_SCALE = 1.5
VALIDATION_GAMMA = (160.0, 200.0)


def validation_program(
    model: Model, iso: Mapping[str, Any], rng: np.random.Generator, n: int = VALIDATION_POSES
) -> pd.DataFrame:
    """The program of a hold-out validation session, as ``medrue compensate`` writes it for ``model``
    (the calibrated one): ``n`` targets uniform over :data:`VALIDATION_SCALE` times the ISO box, each
    with a random wrist roll, in random order from home; ``pose, cmd_x, cmd_y, cmd_z, q1 … q6``.
    Targets the model cannot reach are drawn again."""
    centre, half = np.asarray(iso["centre"], dtype=float), np.asarray(iso["half_size"], dtype=float)
    targets: list[np.ndarray] = []
    rolls: list[float] = []
    while len(targets) < n:
        p = centre + rng.uniform(-1.0, 1.0, 3) * half * VALIDATION_SCALE
        g = float(rng.uniform(*VALIDATION_GAMMA))
        try:
            inverse(model, p, g)
        except UnreachableError:
            continue
        targets.append(p)
        rolls.append(g)
    pose = np.arange(1, n + 1)
    made = target_program(
        model, np.array(targets), np.array(rolls), [str(k) for k in pose], float(model.home["q1"]), pose
    )
    table = made.table.copy()
    table[list(JOINTS)] = np.round(table[list(JOINTS)].to_numpy(dtype=float), LOG_DECIMALS)
    return table


def simulate_campaign(
    scenario: Scenario,
    nominal: Model,
    iso_sessions: int = 1,
    tool_sessions: int = 1,
    programs: Mapping[str, pd.DataFrame] | None = None,
    world_shots: int = WORLD_NEST_SHOTS,
) -> list[SessionData]:
    """Every session of the reference design, with the tool and ISO poses commanded by ``nominal``.

    ``tool_sessions`` end-effector sessions ``tool/ee1`` … (0: an old-format campaign without
    ``tool/``) come after the link sessions, before ``iso_sessions`` ISO runs.

    ``programs``: session key -> the controller program to run instead of the simulator's own
    (``pose, q1 … q6``; an ISO one also ``cycle, point, cmd_*``), as ``medrue plan`` writes them;
    ``world_shots``: shots of each world nest in world/nests.
    """
    given = dict(programs or {})

    def joints(key: str, own: Array) -> Array:
        return given[key][list(JOINTS)].to_numpy(dtype=float) if key in given else own

    truth = scenario.truth
    home = np.array(truth.home_vector())
    k = len(scenario.plate_spots)
    starts = (START + timedelta(hours=h) for h in range(1000))
    world = list(scenario.targets["world"])  # type: ignore[call-overload]
    sessions = [
        _static(
            scenario,
            "world/nests",
            world,
            np.stack([scenario.world_nests[n] for n in world]),
            world_shots,
            next(starts),
            in_world=True,
        ),
        _static(
            scenario,
            "world/plate",
            [f"PLATE{j + 1:02d}" for j in range(k)],
            scenario.plate_spots,
            1,
            next(starts),
            in_world=False,
        ),
        _static(
            scenario,
            "world/origin",
            [str(scenario.targets["origin"])],
            scenario.origin_smr[None],
            ORIGIN_SHOTS,
            next(starts),
            in_world=False,
        ),
    ]
    q = joints("world/guide", guide_program(home))
    rng = scenario.rng("world/guide")
    run = execute(scenario, q, rng, _home_q1(scenario))
    # the SMR rides on the carriage: straightness, rotations and scale move it too
    base = run.carry(scenario.base_smr + np.column_stack([run.q_true[:, 0] + truth["dq1"], np.zeros((len(q), 2))]))
    tracker = _tracker_table(
        scenario,
        "world/guide",
        np.arange(1, len(q) + 1),
        [str(scenario.targets["base"])] * len(q),
        to_world(truth, base),
        rng,
        next(starts),
    )
    sessions.append(SessionData("world/guide", tracker, _robot_table(q)))
    for mech in ("m1", "m2"):
        for col in PROXIMAL[mech]:
            joint = f"q{col + 1}"
            sessions.append(
                _nest_session(
                    scenario,
                    f"joints/{mech}_{joint}",
                    joints(f"joints/{mech}_{joint}", sweep_program(truth, mech, joint)),
                    sweep_nests(scenario, mech, joint),
                    next(starts),
                )
            )
        names = [n for link in scenario.layout[mech].values() for n in link]
        link_q = joints(f"links/{mech}", link_program(home, mech))
        sessions.append(_nest_session(scenario, f"links/{mech}", link_q, names, next(starts)))
    for t in range(tool_sessions):
        key = f"tool/ee{t + 1}"
        if key in given:
            sessions.append(simulate_program(scenario, given[key], key, next(starts)))
        else:
            sessions.append(simulate_tool_session(scenario, nominal, key, next(starts)))
    own_iso = given.get("iso/nominal/s01")
    if own_iso is None and iso_sessions:
        own_iso = iso_program(nominal, dict(scenario.iso))
    for s in range(iso_sessions):
        key = f"iso/nominal/s{s + 1:02d}"
        sessions.append(simulate_program(scenario, given.get(key, own_iso), key, next(starts)))
    return sessions
