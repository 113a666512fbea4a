"""All the identification's stages on read session tables, as the workflow runs them: :func:`identify`
(with :func:`register`, :func:`session_axes` and :func:`link_sessions`, its steps)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from calib.campaign import key_folder, key_joint, key_mechanism
from calib.campaign.layout import GUIDE_KEY, NESTS_KEY
from calib.identify.axes import AxisError, SessionAxes, link_axes, sweep_axes
from calib.identify.circle_fits import FitLimits
from calib.identify.endeffector import EndEffectorFit
from calib.identify.error_maps import MapFit
from calib.identify.joints import MAX_CHI2, JointPoints
from calib.identify.link_lack import without_left_out
from calib.identify.plausibility import Bounds, check_guide_travel
from calib.identify.stations import Station, register_session, registered
from calib.identify.steps import GROUPS, endeffector_step, joints_step, model_step, world_step
from calib.identify.world import WorldFrame
from calib.model import Model
from calib.settings import DEFAULTS


def session_axes(
    df: pd.DataFrame,
    key: str,
    nests: Mapping[str, Mapping[str, list[str]]],
    nominal: Model,
    limits: FitLimits = FitLimits(),
) -> SessionAxes:
    """Axis estimates of one ``joints/…`` or ``links/…`` session, by its key."""
    kind, mech = key_folder(key), key_mechanism(key)
    if kind not in ("joints", "links") or mech is None:
        raise ValueError(f"{key} is not a sweep or link session")
    if mech not in nests:
        raise AxisError(f"{key}: mechanism {mech} has no nests in campaign.yaml")
    if kind == "joints":
        joint = key_joint(key)
        if joint is None:
            raise ValueError(f"{key} is not a sweep session (joints/<mechanism>_<joint>)")
        return sweep_axes(df, key, mech, joint, nests[mech], nominal.home_vector(), limits)
    if kind == "links":
        return link_axes(df, key, mech, nests[mech], nominal.home_vector(), limits)
    raise ValueError(f"{key} is not a sweep or link session")


@dataclass(frozen=True)
class Identification:
    """Everything the identification found, stage by stage."""

    world: WorldFrame
    axes: Mapping[str, SessionAxes]
    joints: Mapping[str, JointPoints]
    parameters: pd.DataFrame
    calibrated: Model
    end_effector: EndEffectorFit | None = None
    stations: Mapping[str, Station] = field(default_factory=dict)
    maps: tuple[MapFit, ...] = ()


def register(
    sessions: Mapping[str, pd.DataFrame], config: Mapping[str, Any]
) -> tuple[dict[str, pd.DataFrame], dict[str, Station]]:
    """Every session but world/nests registered to its tracker frame, as the ingest stage does.

    Returns the registered tables and each session's :class:`~calib.identify.stations.Station`.
    """
    nests = sessions[NESTS_KEY]
    stations = {
        k: register_session(df, nests, config["targets"]["world"], k) for k, df in sessions.items() if k != NESTS_KEY
    }
    return {k: registered(df, stations[k]) if k in stations else df for k, df in sessions.items()}, stations


def link_sessions(sessions: Mapping[str, pd.DataFrame], axes: Mapping[str, SessionAxes]) -> dict[str, pd.DataFrame]:
    """The link sessions by key, without the shots their circle fits left out (as the workflow's
    end-effector stage reads them)."""
    return {
        key: without_left_out(df, axes[key].outliers if key in axes else None)
        for key, df in sessions.items()
        if key_folder(key) == "links"
    }


def identify(
    sessions: Mapping[str, pd.DataFrame],
    config: Mapping[str, Any],
    nominal: Model,
    smr_radius: float,
    limits: FitLimits = FitLimits(),
    max_chi2: float = MAX_CHI2,
    refine: bool = True,
    bounds: Bounds = Bounds(),
    use_maps: bool = DEFAULTS.error_maps,
) -> Identification:
    """Run every stage on read session tables (``calib.campaign`` layout), as the workflow does.

    Sessions are registered to the tracker frame of world/nests first (:func:`register`);
    groups 1–4 by direct measurement; groups 5 and 6 from the ``tool`` sessions when there
    are any (else they stay nominal, as the workflow's model stage says).

    ``use_maps``: also identify the error maps (:mod:`calib.identify.error_maps`: the sweeps'
    joint maps, the carriage's map in the refinement) and carry them in the calibrated model.
    Its default is the workflow's (config.schema.yaml's ``error_maps``).
    """
    if GUIDE_KEY in sessions:
        check_guide_travel(sessions[GUIDE_KEY], str(config.get("units", {}).get("length", "mm")))
    sessions, stations = register(sessions, config)
    world = world_step(sessions, config["targets"], smr_radius, stations, nominal, bounds)
    axes = {
        k: session_axes(df, k, config["nests"], nominal, limits)
        for k, df in sessions.items()
        if key_folder(k) in ("joints", "links")
    }
    joints, groups = {}, []
    for mech in sorted(config["nests"]):
        mine = [a for k, a in axes.items() if key_mechanism(k) == mech]
        joints[mech] = joints_step(world, mine, nominal, mech, max_chi2, stations, config["nests"][mech])
        groups += [group(joints[mech], nominal) for group in GROUPS.values()]
    tool = {k: df for k, df in sessions.items() if key_folder(k) == "tool"}
    ee = None
    map_fits: tuple[MapFit, ...] = ()
    if tool:
        sweeps = (
            {k: without_left_out(df, axes[k].outliers) for k, df in sessions.items() if key_joint(k) is not None}
            if use_maps
            else None
        )
        ee = endeffector_step(
            world,
            joints,
            nominal,
            tool,
            str(config["targets"]["tool"]),
            stations,
            sweeps=sweeps,
            sweep_estimates={k: a.estimates for k, a in axes.items()},
            guide=sessions[GUIDE_KEY],
            world_outliers=world.outliers,
            refine=refine,
            links=link_sessions(sessions, axes),
            nests=config["nests"],
        )
        map_fits = ee.joint_fits
    fit = ee.fit if ee is not None else None
    refined = ee.fit.parameter_rows(ee.nominal) if ee is not None else None
    # the maps are the end-effector stage's: without tool sessions the model keeps the nominal's
    table, calibrated = model_step(world, nominal, groups, refined, fit.maps if fit else None, bounds)
    return Identification(world, axes, joints, table, calibrated, fit, stations, map_fits)
