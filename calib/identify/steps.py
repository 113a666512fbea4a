"""The identification's stages as functions of tables and objects: one definition each.

The workflow's stages (:mod:`calib.stages`) read their artifacts, call one of these and write
what it returns; the in-memory run (:func:`calib.identify.identify`) calls the same ones in the
workflow's order. What a stage checks, sorts or carries (a plausibility check, the sessions'
order, the error maps) is written here once, so the two cannot drift apart.

========================  ======================================  ==========================
step                      the workflow's stage                    returns
========================  ======================================  ==========================
:func:`world_step`        ``world``                               :class:`WorldFrame`
:func:`joints_step`       ``joints`` (one mechanism)              :class:`JointPoints`
:data:`GROUPS`            ``offsets``, ``assembly``, ``lengths``  a parameter table
:func:`endeffector_step`  ``endeffector``                         :class:`EndEffectorStep`
:func:`model_step`        ``model``                               the table and the model
========================  ======================================  ==========================

(The circle fits of one session are :func:`calib.identify.session_axes`, the ``axes`` stage's.)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import pandas as pd

from calib.campaign.discovery import key_mechanism
from calib.error_maps import ErrorMaps
from calib.identify.axes import AxisEstimate, SessionAxes
from calib.identify.carriage_map import GuideRows
from calib.identify.direct_inputs import direct_inputs
from calib.identify.endeffector import EndEffectorFit, identify_end_effector
from calib.identify.error_maps import MapFit, with_joint_maps
from calib.identify.joint_refit import refitted_fits
from calib.identify.joints import MAX_CHI2, JointPoints, check_nests_shot, joint_points
from calib.identify.lack_of_fit import guide_lack_rows, lack_of_fit, link_rows, tool_rows
from calib.identify.parameters import (
    WHY_NO_TOOL,
    assembly,
    calibrated_model,
    joint_offsets,
    link_lengths,
    parameter_table,
    world_parameters,
)
from calib.identify.plausibility import Bounds, check_parameters
from calib.identify.stations import Station
from calib.identify.tool_shots import tool_shots
from calib.identify.world import WorldFrame, identify_world
from calib.identify.world_shots import world_shots
from calib.kinematics import to_base
from calib.model import JOINTS, Model
from calib.rotations import apply

__all__ = ["GROUPS", "EndEffectorStep", "endeffector_step", "joints_step", "model_step", "world_step"]

#: groups 2–4 of one mechanism, by their stage's name
GROUPS: Mapping[str, Callable[[JointPoints, Model], pd.DataFrame]] = {
    "offsets": joint_offsets,
    "assembly": assembly,
    "lengths": link_lengths,
}


def world_step(
    sessions: Mapping[str, pd.DataFrame],
    targets: Mapping[str, object],
    smr_radius: float,
    stations: Mapping[str, Station] | None = None,
    nominal: Model | None = None,
    bounds: Bounds = Bounds(),
) -> WorldFrame:
    """Group 1 from the registered ``world/*`` sessions; with ``nominal``, checked against it
    first (a world frame that cannot be this robot's stops here, before anything is built on it)."""
    frame = identify_world(world_shots(sessions, targets), float(smr_radius), stations)
    if nominal is not None:
        check_parameters(world_parameters(frame, nominal), nominal, bounds)
    return frame


def joints_step(
    world: WorldFrame,
    sessions: Iterable[SessionAxes],
    nominal: Model,
    mechanism: str,
    max_chi2: float = MAX_CHI2,
    stations: Mapping[str, Station] | None = None,
    nests: Mapping[str, Sequence[str]] | None = None,
) -> JointPoints:
    """Joint points A…E of ``mechanism`` from all its sessions' axes, taken in the order of their
    keys; ``nests``: the mechanism's nests as campaign.yaml lists them (each must have been shot)."""
    estimates = [e for s in sorted(sessions, key=lambda s: s.session) for e in s.estimates]
    if nests is not None:
        check_nests_shot(estimates, nests, mechanism)
    return joint_points(world, estimates, nominal, mechanism, float(max_chi2), stations)


@dataclass(frozen=True)
class EndEffectorStep:
    """What the end-effector stage finds: the fit, the joints' maps' fits, the nominal model the
    fit started from (carrying those maps), and the maps' lack of fit."""

    fit: EndEffectorFit
    joint_fits: tuple[MapFit, ...]
    nominal: Model
    #: what the maps explain and what they leave (:func:`calib.identify.lack_of_fit.lack_of_fit`)
    lack_of_fit: pd.DataFrame


def endeffector_step(
    world: WorldFrame,
    joints: Mapping[str, JointPoints],
    nominal: Model,
    tool: Mapping[str, pd.DataFrame],
    tool_target: str,
    stations: Mapping[str, Station] | None = None,
    *,
    sweeps: Mapping[str, pd.DataFrame] | None = None,
    sweep_estimates: Mapping[str, Sequence[AxisEstimate]] | None = None,
    guide: pd.DataFrame | None = None,
    world_outliers: pd.DataFrame | None = None,
    refine: bool = True,
    links: Mapping[str, pd.DataFrame] | None = None,
    nests: Mapping[str, Mapping[str, Sequence[str]]] | None = None,
) -> EndEffectorStep:
    """Groups 5 and 6 from the ``tool`` sessions (registered), groups 1–4 refined with them.

    With ``sweeps`` (the registered sweep sessions) and ``sweep_estimates`` (their circle fits by
    session), the error maps too (:mod:`calib.identify.error_maps`): the joints' from the sweeps,
    the carriage's in the refinement with the ``guide`` session's shots less ``world_outliers``.
    ``links`` (the registered link sessions by key, the outliers of their circle fits left out)
    join the sweeps' joint maps (:func:`calib.identify.error_maps.joint_map`); with ``nests``
    (campaign.yaml's), what the fitted model leaves at their nests joins the lack of fit
    (:func:`link_session_rows`).
    """
    joint_fits: list[MapFit] = []
    guide_rows: GuideRows | None = None
    if sweeps is not None:
        nominal, joint_fits = with_joint_maps(nominal, sweeps, sweep_estimates or {}, links)
        if guide is not None and world_outliers is not None:
            guide_rows = GuideRows.from_session(world, guide, world_outliers, nominal.home["q1"])
    keyed = {k: st for k, st in (stations or {}).items() if k in tool}
    shots = tool_shots(tool, tool_target, nominal.home["q1"])
    fit = identify_end_effector(direct_inputs(world, joints, nominal, keyed), shots, refine, guide_rows)
    if fit.joint_cov.size:
        joint_fits = refitted_fits(joint_fits, fit.maps, fit.joint_cov)
    tool, guide_lack = tool_rows(fit.residuals, fit.map_shift), guide_lack_rows(fit.guide)
    fitted = nominal.replace(**{**fit.direct, **fit.refined, **fit.values}).with_maps(fit.maps)
    link_lack = link_session_rows(fitted, world, links or {}, nests or {})
    lack = lack_of_fit(fit.maps, fit.map_cov, joint_fits, dict(nominal.home), tool, guide_lack, link_lack)
    return EndEffectorStep(fit, tuple(joint_fits), nominal, lack)


def link_session_rows(
    fitted: Model,
    world: WorldFrame,
    links: Mapping[str, pd.DataFrame],
    nests: Mapping[str, Mapping[str, Sequence[str]]],
) -> list[pd.DataFrame]:
    """The lack-of-fit rows of each link session (:func:`calib.identify.lack_of_fit.link_rows`):
    its nests' shots (registered, Φ_L) carried to Φ_0 by the world frame and ``fitted``."""
    out = []
    for key, table in sorted(links.items()):
        mech = key_mechanism(key)
        if mech is None or mech not in nests:
            continue
        layout = {n: link for link, names in nests[mech].items() for n in names}
        shots = table[table["target"].isin(list(layout))]
        p_0 = to_base(fitted, apply(world.T_W_L, shots[["x", "y", "z"]].to_numpy(dtype=float)))
        q = shots[list(JOINTS)].to_numpy(dtype=float)
        out.append(link_rows(fitted, key, mech, p_0, q, list(shots["target"].astype(str)), layout))
    return out


def model_step(
    world: WorldFrame,
    nominal: Model,
    groups: Sequence[pd.DataFrame],
    refined: pd.DataFrame | None = None,
    maps: ErrorMaps | None = None,
    bounds: Bounds = Bounds(),
) -> tuple[pd.DataFrame, Model]:
    """Every parameter (``model/parameters.parquet``) and the calibrated model.

    ``groups``: the group 2–4 tables; ``refined``: the end-effector stage's parameter rows (None
    without tool sessions: groups 5 and 6 stay nominal); ``maps``: its error maps, carried into
    the model (None: the nominal model's). Nothing is returned for a model that cannot be this
    robot's (:func:`calib.identify.plausibility.check_parameters`).
    """
    tables = [world_parameters(world, nominal), *groups]
    table = parameter_table(nominal, tables, {} if refined is not None else WHY_NO_TOOL, refined)
    check_parameters(table, nominal, bounds)
    calibrated = calibrated_model(nominal, table)
    return table, calibrated if maps is None else calibrated.with_maps(maps)
