"""The paper's identification by direct measurement (docs/MODEL.md), stage by stage.

Stages: :func:`identify_world` (group 1), :func:`session_axes` per sweep or link session,
:func:`joint_points` per mechanism, then joint offsets, assembly and link lengths.
:func:`identify` (:mod:`calib.identify.pipeline`) runs them all on ingested session tables.

The names below are imported from their modules when first used (:pep:`562`): importing one
module of the package (the ingest's ``calib.identify.stations``) does not import the rest
(the end-effector fit, scipy's optimisers), ~0.5 s of a job that runs before the stage
processes are ready. A name that is also one of the package's modules (``world_shots``) is not
among them: importing the module would bind its name on the package over the function.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from calib.lazy import lazy_names

if TYPE_CHECKING:
    from calib.identify.axes import AxisError, SessionAxes
    from calib.identify.circle_fits import FitLimits
    from calib.identify.endeffector import EndEffectorFit, identify_end_effector
    from calib.identify.joints import JointError, JointPoints, joint_points
    from calib.identify.parameters import (
        assembly,
        calibrated_model,
        joint_offsets,
        link_lengths,
        parameter_table,
        world_parameters,
    )
    from calib.identify.pipeline import Identification, identify, register, session_axes
    from calib.identify.plausibility import Bounds, PlausibilityError
    from calib.identify.stations import Station, StationError
    from calib.identify.tool_shots import EndEffectorError
    from calib.identify.world import WorldFrame, identify_world
    from calib.identify.world_shots import WorldError

__all__ = [
    "AxisError",
    "Bounds",
    "EndEffectorError",
    "EndEffectorFit",
    "FitLimits",
    "Identification",
    "JointError",
    "JointPoints",
    "PlausibilityError",
    "SessionAxes",
    "Station",
    "StationError",
    "WorldError",
    "WorldFrame",
    "assembly",
    "calibrated_model",
    "identify",
    "identify_end_effector",
    "identify_world",
    "joint_offsets",
    "joint_points",
    "link_lengths",
    "parameter_table",
    "register",
    "session_axes",
    "world_parameters",
]

#: each name's module
_WHERE = {
    "AxisError": "calib.identify.axes",
    "SessionAxes": "calib.identify.axes",
    "FitLimits": "calib.identify.circle_fits",
    "EndEffectorFit": "calib.identify.endeffector",
    "identify_end_effector": "calib.identify.endeffector",
    "JointError": "calib.identify.joints",
    "JointPoints": "calib.identify.joints",
    "joint_points": "calib.identify.joints",
    "assembly": "calib.identify.parameters",
    "calibrated_model": "calib.identify.parameters",
    "joint_offsets": "calib.identify.parameters",
    "link_lengths": "calib.identify.parameters",
    "parameter_table": "calib.identify.parameters",
    "world_parameters": "calib.identify.parameters",
    "Identification": "calib.identify.pipeline",
    "identify": "calib.identify.pipeline",
    "register": "calib.identify.pipeline",
    "session_axes": "calib.identify.pipeline",
    "Bounds": "calib.identify.plausibility",
    "PlausibilityError": "calib.identify.plausibility",
    "Station": "calib.identify.stations",
    "StationError": "calib.identify.stations",
    "EndEffectorError": "calib.identify.tool_shots",
    "WorldFrame": "calib.identify.world",
    "identify_world": "calib.identify.world",
    "WorldError": "calib.identify.world_shots",
}


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
