"""``medrue plan``: every session's program for a campaign folder, and what it will achieve.

From campaign.yaml and the nominal model alone:

1. the direct sessions' programs (guide, four sweeps, two link sessions) and the ISO path,
   each checked on :data:`ROBOTS` robots within :data:`calib.plan.programs.PLAN_SPREAD` of
   the nominal: assemblable with :data:`~calib.plan.programs.ASSEMBLY_MARGIN` and above the
   plate. A sweep or a link session that cannot keep that margin over the reference span is
   shortened, and the plan says so;
2. the direct sessions measured on the simulated nominal robot give groups 1–4's σ, the prior
   of the tool poses' design (:mod:`calib.plan.design`);
3. the tool poses: chosen I-optimally from :data:`CANDIDATES` assemblable candidates;
4. the prediction (:mod:`calib.plan.predict`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import key_folder, pose_rows, read_campaign
from calib.campaign.config import iso_settings, load_config, load_nominal
from calib.identify.endeffector import MIN_POSES
from calib.iso.program import iso_program
from calib.kinematics import PROXIMAL, UnreachableError
from calib.model import JOINTS, Model
from calib.plan.design import (
    Design,
    box_covariances,
    box_information,
    design_covariance,
    predicted_u,
    prior_information,
    select_poses,
)
from calib.plan.predict import STATIONS, Prediction, direct_prior, plan_noise, predict
from calib.plan.programs import (
    LOG_DECIMALS,
    WORLD_NEST_SHOTS,
    ToolPoses,
    above_plate,
    five_bar_margin_ok,
    guide_program,
    link_program,
    perturbed_robots,
    sweep_program,
    tool_candidates,
)
from calib.uncertainty.radius import coverage_radius

__all__ = ["Augment", "Plan", "PlanError", "augment_plan", "make_plan", "session_programs"]

#: robots around the nominal every program is checked on
ROBOTS = 24
#: candidate tool poses the design chooses from
CANDIDATES = 1500
#: the tool poses cover this many times the ISO box (the reference design's ±220 × ±90 × ±70 mm
#: around a ±150 × ±60 × ±40 mm box)
TOOL_BOX_SCALE = (1.47, 1.5, 1.75)
#: where the prediction's tracker stands from the ISO box (mm): the middle of the reference 2–4 m
TRACKER_DISTANCE = 3000.0
#: the world nests' shots the sheet's advice is predicted for
ADVICE_SHOTS = 20
#: the pose counts ``--target-u`` tries, smallest first; below the first, the budget's
#: unmodelled term (from the tool shots' residuals) rests on too few degrees of freedom to
#: trust the U that a prediction of few poses promises
POSE_LADDER = (40, 50, 60, 80, 100, 120, 160, 200)
SWEEP_SPANS = tuple(range(130, 79, -10))
LINK_AMPLITUDES = tuple(range(55, 29, -5))


class PlanError(ValueError):
    """A campaign that cannot be planned, with what is in the way."""


def _table(q: np.ndarray) -> pd.DataFrame:
    df = pd.DataFrame(np.round(q, LOG_DECIMALS), columns=list(JOINTS))
    df.insert(0, "pose", np.arange(1, len(q) + 1, dtype=np.int64))
    return df


def session_programs(
    nominal: Model, config: Mapping[str, Any], iso: Mapping[str, Any], robots: Sequence[Model]
) -> tuple[dict[str, pd.DataFrame], list[str]]:
    """The programs of every session but the tool's, in visiting order, and notes on shortened ones."""
    home = np.array(nominal.home_vector())
    every = [nominal, *robots]
    programs: dict[str, pd.DataFrame] = {"world/guide": _table(guide_program(home))}
    notes: list[str] = []
    for mech in sorted(config["nests"]):
        for col in PROXIMAL[mech]:
            joint = f"q{col + 1}"
            for span in SWEEP_SPANS:
                try:
                    q = sweep_program(nominal, mech, joint, span=float(span), robots=every)
                    break
                except ValueError:
                    continue
            else:
                raise PlanError(
                    f"joints/{mech}_{joint}: no sweep of {joint} from home over {SWEEP_SPANS[-1]}° or more keeps "
                    f"{mech} assemblable on every robot within the plan's tolerance of the nominal model"
                )
            if span != SWEEP_SPANS[0]:
                notes.append(f"joints/{mech}_{joint}: the sweep covers {span}° (not 130°): wider loses the margin")
            programs[f"joints/{mech}_{joint}"] = _table(q)
    for mech in sorted(config["nests"]):
        for amplitude in LINK_AMPLITUDES:
            q = link_program(home, mech, amplitude=float(amplitude))
            if all(above_plate(r, q, mech) and five_bar_margin_ok(r, q).all() for r in every):
                break
        else:
            raise PlanError(f"links/{mech}: no link session of ±{LINK_AMPLITUDES[-1]}° keeps {mech} assemblable")
        if amplitude != LINK_AMPLITUDES[0]:
            notes.append(f"links/{mech}: the joints move ±{amplitude}° (not ±55°): wider loses the margin")
        programs[f"links/{mech}"] = _table(q)
    try:
        path = iso_program(nominal, iso)
    except UnreachableError as exc:
        raise PlanError(f"campaign.yaml iso: the nominal model cannot reach the ISO box: {exc}") from None
    q_iso = path[list(JOINTS)].to_numpy(dtype=float)
    for robot in every:
        bad = ~five_bar_margin_ok(robot, q_iso)
        if bad.any():
            point = path["point"].iloc[int(np.argmax(bad))]
            raise PlanError(
                f"campaign.yaml iso: the ISO path's {point} is too close to a singularity on a robot within the "
                "plan's tolerance of the nominal model: make the box smaller or move its centre"
            )
    path[list(JOINTS)] = np.round(q_iso, LOG_DECIMALS)
    programs["iso/nominal/s01"] = path
    return programs, notes


def tool_table(poses: ToolPoses) -> pd.DataFrame:
    """A tool session's program from its poses."""
    return _table(poses.q)


def shot_sigma(mpe: Mapping[str, float] | None, distance: float = TRACKER_DISTANCE) -> float:
    """σ of one coordinate of a tool shot at ``distance`` mm (the prediction's tracker noise)."""
    return float(plan_noise(mpe).at(distance)[2])


@dataclass(frozen=True)
class Plan:
    """Everything ``medrue plan`` writes (:mod:`calib.plan.sheets`)."""

    name: str
    config: Mapping[str, Any]
    iso: Mapping[str, Any]
    programs: dict[str, pd.DataFrame]
    design: Design
    prediction: Prediction
    notes: list[str] = field(default_factory=list)
    #: the worst U over the ISO box of the parameters' part by the design's linear model (mm): of
    #: the selected poses, and of as many drawn at random (the comparison the sheet shows)
    selected_u: float | None = None
    random_u: float | None = None
    world_shots: int = WORLD_NEST_SHOTS
    #: (shots of each world nest, the worst U over the ISO box predicted with them): what more
    #: shots of the world nests, which define the world frame, would give
    advice: tuple[int, float] | None = None
    #: the half-sizes (mm, Φ_W) of the box about the ISO centre the tool poses were drawn from
    #: (:func:`tool_box`; make_plan always sets it)
    tool_half_box: tuple[float, float, float] | None = None


def _read(folder: Path) -> tuple[dict[str, Any], Model, dict[str, Any]]:
    config = load_config(folder)
    nominal = load_nominal(folder, config)
    iso = iso_settings(config)
    if iso is None:
        raise PlanError(f"{folder}/campaign.yaml: no iso: box (the tool poses and the ISO path are planned over it)")
    return config, nominal, iso


def make_plan(
    folder: Path,
    poses: int = 80,
    target_u: float | None = None,
    seed: int = 0,
    world_shots: int = WORLD_NEST_SHOTS,
    advise: bool = True,
    stations: int = STATIONS,
    tool_half_box: tuple[float, float, float] | None = None,
) -> Plan:
    """Plan the campaign of ``folder`` (module docstring); ``target_u`` (mm): the fewest poses of
    :data:`POSE_LADDER` whose predicted worst U over the ISO box is at most that; ``world_shots``:
    shots of each world nest in world/nests; ``advise``: also predict with :data:`ADVICE_SHOTS`
    of them (:attr:`Plan.advice`); ``stations``: tracker stations the prediction averages over
    (:data:`calib.plan.predict.STATIONS`); ``tool_half_box`` (mm): the box the tool poses are
    drawn from about the ISO centre (None: :func:`tool_box`)."""
    if world_shots < 1:
        raise PlanError(f"--world-shots {world_shots}: each world nest needs at least one shot")
    if target_u is None and poses < MIN_POSES:
        raise PlanError(f"--poses {poses}: the end-effector fit needs at least {MIN_POSES} tool poses")
    config, nominal, iso = _read(Path(folder))
    robots = perturbed_robots(nominal, ROBOTS, seed)
    programs, notes = session_programs(nominal, config, iso, robots)
    if target_u is None and poses < POSE_LADDER[0]:
        notes.append(
            f"tool/ee1: {poses} poses, fewer than {POSE_LADDER[0]}: the U of the budget's unmodelled term rests on "
            "few degrees of freedom"
        )
    prior = prior_information(direct_prior(nominal, config, iso, programs, seed, world_shots))
    box = tool_box(iso, tool_half_box)
    rng = np.random.default_rng([seed, 1902])
    try:
        candidates = tool_candidates(robots, nominal, iso["centre"], rng, CANDIDATES, half_box=tuple(box))
    except ValueError as exc:
        raise PlanError(f"campaign.yaml iso: tool poses around the ISO box: {exc}") from None
    A = box_information(nominal, iso)
    sigma = shot_sigma((config.get("tracker") or {}).get("mpe"))
    q1_home = float(nominal.home["q1"])
    if target_u is None:
        n = poses
        design = select_poses(nominal, candidates, n, prior, A, sigma, q1_home)
        programs["tool/ee1"] = tool_table(design.poses)
        prediction = predict(nominal, config, iso, programs, seed, stations, world_shots)
    else:
        n, design, prediction = _fewest_poses(
            nominal, config, iso, programs, candidates, prior, A, sigma, target_u, seed, world_shots, stations
        )
    # the candidates are drawn independently: the last n, in their order, are a random design
    random_u = float(
        predicted_u(nominal, design_covariance(nominal, candidates.q[-n:], prior, sigma, q1_home), iso).max()
    )
    selected_u = float(predicted_u(nominal, design.cov, iso).max())
    ordered = {k: programs[k] for k in PROGRAM_ORDER if k in programs}
    advice = None
    if advise and world_shots < ADVICE_SHOTS:
        more = predict(nominal, config, iso, programs, seed, stations, ADVICE_SHOTS)
        advice = (ADVICE_SHOTS, _worst(more))
    return Plan(
        str(config["name"]),
        config,
        iso,
        ordered,
        design,
        prediction,
        notes,
        selected_u,
        random_u,
        world_shots,
        advice,
        (float(box[0]), float(box[1]), float(box[2])),
    )


def tool_box(iso: Mapping[str, Any], half_box: tuple[float, float, float] | None = None) -> NDArray[np.float64]:
    """The half-sizes (mm, Φ_W) of the box the tool poses are drawn from about the ISO centre:
    ``half_box``, or :data:`TOOL_BOX_SCALE` times the ISO box's (the reference design's)."""
    if half_box is not None:
        return np.asarray(half_box, dtype=np.float64)
    return np.asarray(np.array(iso["half_size"], dtype=float) * np.array(TOOL_BOX_SCALE), dtype=np.float64)


def _worst(prediction: Prediction) -> float:
    return float(prediction.u_map.loc[prediction.u_map["region"] == "ISO box", "U"].max())


def _fewest_poses(
    nominal: Model,
    config: Mapping[str, Any],
    iso: Mapping[str, Any],
    programs: dict[str, pd.DataFrame],
    candidates: ToolPoses,
    prior: np.ndarray,
    A: np.ndarray,
    sigma: float,
    target_u: float,
    seed: int,
    world_shots: int,
    stations: int,
) -> tuple[int, Design, Prediction]:
    """The first of :data:`POSE_LADDER` whose predicted worst U over the ISO box is ≤ ``target_u``.

    A count whose parameters' U by the linear model alone is above the target is skipped
    without a prediction (the whole U is larger still); the others are screened by a prediction
    from one tracker station and judged by the whole prediction.
    """
    q1_home = float(nominal.home["q1"])
    best = np.inf
    for n in POSE_LADDER:
        design = select_poses(nominal, candidates, n, prior, A, sigma, q1_home)
        linear = float(predicted_u(nominal, design.cov, iso).max())
        if linear > target_u:
            continue
        programs["tool/ee1"] = tool_table(design.poses)
        prediction = predict(nominal, config, iso, programs, seed, 1, world_shots)
        if _worst(prediction) > target_u:
            continue
        if stations > 1:
            prediction = predict(nominal, config, iso, programs, seed, stations, world_shots)
        best = min(best, _worst(prediction))
        if _worst(prediction) <= target_u:
            return n, design, prediction
    reach = (
        f"U up to {best:.4f} mm"
        if np.isfinite(best)
        else f"a U of the parameters alone of {linear:.4f} mm by the design's linear model"
    )
    raise PlanError(
        f"--target-u {target_u:g} mm: even {POSE_LADDER[-1]} tool poses are predicted to give {reach} over the "
        "ISO box (the world frame's definition, the tracker's scale and the robot's repeatability do not shrink "
        f"with more tool poses; more shots of the world nests do: --world-shots, now {world_shots})"
    )


#: the programs of the reference design, in the order they are measured
PROGRAM_ORDER = (
    "world/guide",
    "joints/m1_q2",
    "joints/m1_q3",
    "joints/m2_q4",
    "joints/m2_q5",
    "links/m1",
    "links/m2",
    "tool/ee1",
    "iso/nominal/s01",
)


@dataclass(frozen=True)
class Augment:
    """The extra tool poses of ``medrue plan --augment`` and what they are predicted to do."""

    name: str
    key: str  # the new session, tool/ee<k>
    program: pd.DataFrame
    #: the worst U over the ISO box of the parameters' part (mm): as the campaign's run reports it,
    #: and predicted with the extra poses
    u_before: float
    u_after: float
    measured: int  # tool poses already measured


def augment_plan(
    folder: Path, poses: int = 10, seed: int = 0, tool_half_box: tuple[float, float, float] | None = None
) -> Augment:
    """The ``poses`` tool poses that most reduce the worst predicted U of a measured campaign.

    The campaign is identified in memory as the workflow does; its tool poses and groups 1–4's
    direct σ are the start of the design, linearised at the identified model.
    """
    from calib.identify import identify
    from calib.identify.direct_inputs import direct_inputs

    folder = Path(folder)
    campaign = read_campaign(folder)
    tool = [k for k in campaign.sessions if key_folder(k) == "tool"]
    if not tool:
        raise PlanError(f"{folder}: --augment needs a measured campaign with tool sessions (it has none)")
    iso = iso_settings(campaign.config)
    if iso is None:
        raise PlanError(f"{folder}/campaign.yaml: no iso: box (the extra poses are chosen over it)")
    ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    fit = ident.end_effector
    assert fit is not None
    model = ident.calibrated
    done = []
    for key in sorted(tool):
        rows = pose_rows(campaign.sessions[key]).sort_values("log_line").drop_duplicates("pose")
        done.append(rows[list(JOINTS)].to_numpy(dtype=float))
    q_done = np.concatenate(done)
    fixed = ToolPoses(q_done, np.full(len(q_done), np.nan), np.full((len(q_done), 3), np.nan))
    robots = perturbed_robots(model, ROBOTS, seed)
    box = tool_box(iso, tool_half_box)
    rng = np.random.default_rng([seed, 1903])
    candidates = tool_candidates(robots, model, iso["centre"], rng, CANDIDATES, half_box=tuple(box))
    prior = prior_information(direct_inputs(ident.world, ident.joints, campaign.nominal).direct_cov())
    A = box_information(model, iso)
    q1_home = float(model.home["q1"])
    before = select_poses(model, candidates, 0, prior, A, fit.sigma, q1_home, fixed=fixed)
    design = select_poses(model, candidates, poses, prior, A, fit.sigma, q1_home, fixed=fixed)
    taken = {int(k[len("tool/ee") :]) for k in tool if k[len("tool/ee") :].isdigit()}
    key = f"tool/ee{max(taken, default=1) + 1}"
    # what the run reports, less what the linear model gives the measured poses, plus what it
    # gives them with the new ones: the part no tool pose changes (the world frame's definition)
    # is kept as the run has it
    names, cov = fit.estimated
    reported = box_covariances(model, cov, iso, names)
    change = box_covariances(model, design.cov, iso) - box_covariances(model, before.cov, iso)
    u_before = float(np.max([coverage_radius(c) for c in reported]))
    u_after = float(np.max([coverage_radius(c) for c in reported + change]))
    return Augment(str(campaign.name), key, tool_table(design.poses), u_before, u_after, len(q_done))
