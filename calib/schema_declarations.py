"""Every artifact kind, declared: its columns, types, units and path patterns (:func:`declare`,
read once by :func:`calib.schemas.kinds`). The patterns are the results store's paths
(:mod:`calib.store.paths`), not a second copy of the layout.

The vocabularies the declarations use (the world vector, the joint points, the end-effector
parameters, the outlier columns, the ISO metrics) are owned by the modules that compute them,
which never import the schemas (their list columns go through :mod:`calib.list_columns`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pyarrow as pa

from calib.store.paths import (
    axes_outliers_path,
    axes_path,
    below_campaign,
    endeffector_paths,
    estimates_path,
    fit_quality_path,
    ingest_path,
    iso_directions_path,
    iso_path,
    iso_shots_path,
    joints_path,
    model_paths,
    residuals_path,
    stage_path,
    station_path,
    uncertainty_paths,
    validation_path,
    verdict_path,
    world_outliers_path,
    world_path,
)
from calib.table_schema import (
    BOOL,
    FLOAT,
    INT,
    ROW,
    TEXT,
    TYPES,
    Kind,
    field,
    list_field,
    outer,
    row_times,
    row_unit_field,
    text_fields,
)

__all__ = ["declare"]

#: any campaign: the path patterns are the results store's paths (calib.store.paths) below
#: ``results/<c>/``, with ``*`` for what varies
C = "*"


def _at(path: str) -> str:
    return below_campaign(path)


# --------------------------------------------------------------------------------------
# Declarations
# --------------------------------------------------------------------------------------


def _session_fields(columns: Sequence[str], units: Mapping[str, str]) -> list[pa.Field]:
    kinds = {"session": "text", "kind": "text", "target": "text", "time": "text", "point": "text"}
    kinds |= dict.fromkeys(("pose", "line", "log_line", "cycle"), "int") | {"reference": "bool"}
    return [field(c, TYPES[kinds.get(c, "float")], units[c]) for c in columns]


def _parameter_fields() -> list[pa.Field]:
    return [
        field("parameter", TEXT),
        field("group", INT),
        row_unit_field(),
        *(field(c, FLOAT, ROW) for c in ("nominal", "identified", "std")),
        field("method", TEXT),
    ]


def declare() -> list[Kind]:
    from calib.campaign import COLUMNS, ISO_COLUMNS, UNITS, VALIDATE_COLUMNS
    from calib.fit.robust import OUTLIER_COLUMNS, OUTLIER_UNITS
    from calib.identify.joints import POINTS
    from calib.identify.tool_names import COV_NAMES
    from calib.identify.world import VECTOR, vector_unit
    from calib.iso.metrics import METRIC_COLUMNS
    from calib.iso.uncertainty import UNCERTAINTY_COLUMNS
    from calib.params import BY_NAME
    from calib.uncertainty.budget import MAP_TERMS

    world_units = [vector_unit(n) for n in VECTOR]
    per_world = ["" if u == "mm" else f"mm/{u}" for u in world_units]  # mm per mm is a plain number
    joint_labels = [f"{p}_{c}" for p in POINTS for c in "yz"]
    outlier_types = {"line": INT, "pose": INT, "residual": FLOAT, "threshold": FLOAT, "sigmas": FLOAT, "p": FLOAT}
    return [
        Kind(
            "session",
            1,
            pa.schema(_session_fields(COLUMNS, UNITS)),
            (_at(ingest_path(C, "*/*")),),
            "one session's shots, validated, in mm and deg, registered to the tracker frame of world/nests",
        ),
        Kind(
            "iso_session",
            1,
            pa.schema(_session_fields(ISO_COLUMNS, UNITS)),
            (_at(ingest_path(C, "iso/*/*")),),
            "one ISO session's shots, with the commanded point of each pose",
        ),
        Kind(
            "validate_session",
            1,
            pa.schema(_session_fields(VALIDATE_COLUMNS, UNITS)),
            (_at(ingest_path(C, "validate/*")),),
            "one hold-out validation session's shots, with the commanded point of each pose",
        ),
        Kind(
            "station",
            1,
            pa.schema(
                [
                    *text_fields("session", "status"),
                    *(field(c, FLOAT, "mm") for c in ("sigma", "offset", "layout_rms")),
                    field("n_reference", INT),
                    field("drift", TEXT, "mm", layout="'<nest> <distance>' items joined by ', '"),
                    field("rejected", TEXT, "mm", layout="'<line> <target> <distance>' items joined by '; '"),
                    list_field(
                        "T_L0_Ls",
                        16,
                        ["mm" if c == 3 and r < 3 else "" for r in range(4) for c in range(4)],
                        "T_L0_Ls (4, 4), row-major: p_L0 = T_L0_Ls @ p_Ls",
                    ),
                    list_field(
                        "cov",
                        36,
                        outer(["mm"] * 3 + ["rad"] * 3),
                        "(6, 6) row-major over a left perturbation (dt_x, dt_y, dt_z mm, dr_x, dr_y, dr_z rad) "
                        "of T_L0_Ls",
                    ),
                ]
            ),
            (_at(station_path(C, "*/*")), _at(station_path(C, "iso/*/*"))),
            "how one session's tracker frame relates to that of world/nests",
        ),
        Kind(
            "world",
            1,
            pa.schema(
                [
                    field("quantity", TEXT),
                    row_unit_field(),
                    field("value", FLOAT, ROW),
                    field("std", FLOAT, ROW),
                    list_field(
                        "cov",
                        len(VECTOR),
                        row_times(world_units),
                        f"covariance row over the world vector ({', '.join(VECTOR)}); null on the "
                        "T_W_L_<r><c> and stat_<name> rows",
                    ),
                ]
            ),
            (_at(world_path(C)),),
            "group 1: the world vector with its covariance, T_W_L (16 rows, row-major) and the fits' figures",
        ),
        Kind(
            "outliers",
            2,
            pa.schema([field(c, outlier_types.get(c, TEXT), OUTLIER_UNITS[c]) for c in OUTLIER_COLUMNS]),
            (_at(world_outliers_path(C)), _at(axes_outliers_path(C, "*/*"))),
            "the shots a stage's robust fits left out",
        ),
        Kind(
            "axes",
            1,
            pa.schema(
                [
                    *text_fields("session", "joint", "nest", "frame"),
                    field("n_points", INT),
                    field("rms", FLOAT, "mm"),
                    field("arc_deg", FLOAT, "deg"),
                    field("radius", FLOAT, "mm"),
                    list_field("centre", 3, "mm", "circle centre (x, y, z) in the fit's frame"),
                    list_field("normal", 3, "", "unit normal of the circle's plane (x, y, z) in the fit's frame"),
                    field("home_sigma", FLOAT, "mm"),
                    list_field(
                        "cov",
                        36,
                        outer(["mm"] * 3 + [""] * 3),
                        "(6, 6) row-major over (centre x, y, z mm, normal x, y, z)",
                    ),
                    list_field(
                        "home",
                        9,
                        "mm",
                        "the home frame's three shots (3, 3) row-major in the tracker frame; null for a "
                        "fit in the tracker frame",
                    ),
                ]
            ),
            (_at(axes_path(C, "*/*")),),
            "circle fits of one sweep or link session, one row per nest estimate",
        ),
        Kind(
            "axes_residuals",
            1,
            pa.schema(
                [
                    *text_fields("session", "joint", "nest", "frame"),
                    field("pose", INT),
                    field("radial", FLOAT, "mm"),
                    field("axial", FLOAT, "mm"),
                ]
            ),
            (_at(residuals_path(C, "*/*")),),
            "the residuals of the shots each circle was fitted to",
        ),
        Kind(
            "joints",
            1,
            pa.schema(
                [
                    *text_fields("mechanism", "quantity"),
                    *(field(c, FLOAT, "mm") for c in ("value", "std", "x_plane")),
                    list_field("cov", len(joint_labels), "mm2", f"covariance row over ({', '.join(joint_labels)})"),
                    list_field("normal", 3, "", "mean axis direction of the row's joint in Φ_0 (x, y, z)"),
                    list_field("dworld", len(VECTOR), per_world, f"∂value/∂(world vector: {', '.join(VECTOR)})"),
                ]
            ),
            (_at(joints_path(C, "*")),),
            "joint points A…E of one mechanism at home, (y, z) per row",
        ),
        Kind(
            "joint_estimates",
            1,
            pa.schema(
                [
                    *text_fields("mechanism", "joint", "session", "nest", "frame"),
                    *(field(c, FLOAT, "mm") for c in ("y", "z", "std_y", "std_z")),
                    field("weight", FLOAT),
                    field("chi2", FLOAT),
                    field("arc_deg", FLOAT, "deg"),
                    field("rms", FLOAT, "mm"),
                    field("n_points", INT),
                ]
            ),
            (_at(estimates_path(C, "*")),),
            "one row per nest estimate of a joint point",
        ),
        Kind(
            "fit_quality",
            1,
            pa.schema(
                [
                    *text_fields("session", "joint", "nest", "frame"),
                    field("n_points", INT),
                    field("rms", FLOAT, "mm"),
                    field("arc_deg", FLOAT, "deg"),
                    field("radius", FLOAT, "mm"),
                    field("weight", FLOAT),
                    field("chi2", FLOAT),
                    field("warnings", TEXT, layout="one warning per line"),
                    field("notes", TEXT, layout="one note per line"),
                ]
            ),
            (_at(fit_quality_path(C)),),
            "every circle fit judged over the campaign: its weight and χ² in its joint point, its warnings and notes",
        ),
        Kind(
            "parameters",
            1,
            pa.schema(_parameter_fields()),
            (
                *(_at(stage_path(C, g, "*")) for g in ("offsets", "assembly", "lengths")),
                _at(model_paths(C)["parameters"]),
            ),
            "identified parameters (groups 2, 3, 4 of one mechanism, or every parameter)",
        ),
        Kind(
            "endeffector_parameters",
            1,
            pa.schema(
                [
                    *_parameter_fields(),
                    field("direct", FLOAT, ROW),
                    field("direct_std", FLOAT, ROW),
                    list_field(
                        "cov",
                        len(COV_NAMES),
                        row_times([BY_NAME[n].unit for n in COV_NAMES]),
                        f"covariance row over ({', '.join(COV_NAMES)}); NaN where a parameter was not "
                        "estimated, null on a row not estimated",
                    ),
                ]
            ),
            (_at(endeffector_paths(C)["parameters"]),),
            "the parameters the end-effector fit decides (groups 5, 6; 1–4 when refined)",
        ),
        Kind(
            "endeffector_residuals",
            3,
            pa.schema(
                [
                    field("session", TEXT),
                    field("pose", INT),
                    field("line", INT),
                    *(field(c, FLOAT, "mm") for c in ("x", "y", "z", "px", "py", "pz", "rx", "ry", "rz", "r")),
                    field("s", FLOAT),
                    field("gamma", FLOAT, "deg"),
                    field("q1", FLOAT, "mm"),
                    *(field(f"q{j}", FLOAT, "deg") for j in range(2, 7)),
                    field("sigmas", FLOAT),
                    field("outlier", BOOL),
                ]
            ),
            (_at(endeffector_paths(C)["residuals"]),),
            "per tool shot in the world frame: measured, predicted, residual",
        ),
        Kind(
            "endeffector_identifiability",
            1,
            pa.schema(
                [
                    field("problem", TEXT),
                    field("index", INT),
                    field("singular_value", FLOAT),
                    field("relative", FLOAT),
                    *text_fields("status", "direction", "note"),
                    field("condition", FLOAT),
                ]
            ),
            (_at(endeffector_paths(C)["identifiability"]),),
            "one row per singular direction of the column-scaled Jacobian",
        ),
        Kind(
            "endeffector_combinations",
            1,
            pa.schema(
                [field("combination", TEXT), row_unit_field(), field("value", FLOAT, ROW), field("std", FLOAT, ROW)]
            ),
            (_at(endeffector_paths(C)["combinations"]),),
            "the combinations of groups 5 and 6 the tool shots observe",
        ),
        Kind(
            "endeffector_maps",
            1,
            pa.schema(
                [
                    *text_fields("map", "term"),
                    field("value", FLOAT, ROW),
                    field("std", FLOAT, ROW),
                    row_unit_field(),
                    field("order", INT),
                ]
            ),
            (_at(endeffector_paths(C)["maps"]),),
            "the error maps outside the 37 parameters: each coefficient with its standard uncertainty",
        ),
        Kind(
            "endeffector_lack_of_fit",
            1,
            pa.schema(
                [
                    *text_fields("map", "row"),
                    field("x", FLOAT, "[x_unit]"),
                    *(field(c, FLOAT, ROW) for c in ("value", "residual", "U")),
                    row_unit_field(),
                    field("x_unit", TEXT, layout="names the unit of x on its row"),
                ]
            ),
            (_at(endeffector_paths(C)["lack_of_fit"]),),
            "what the error maps explain and leave: each map's data before and after it, the map with its band (k = 2)",
        ),
        Kind(
            "iso",
            2,
            pa.schema(
                [
                    *text_fields("model", "point"),
                    field("n", INT),
                    *(field(c, FLOAT, "mm") for c in METRIC_COLUMNS[3:]),
                    *(field(c, FLOAT, "mm") for c in UNCERTAINTY_COLUMNS),
                ]
            ),
            (_at(iso_path(C, "*")),),
            "ISO 9283 metrics per point of one model's ISO sessions, with their expanded uncertainty (k = 2)",
        ),
        Kind(
            "iso_shots",
            1,
            pa.schema(
                [
                    *text_fields("model", "session"),
                    *(field(c, INT) for c in ("pose", "line", "cycle")),
                    field("point", TEXT),
                    *(field(c, FLOAT, "mm") for c in ("cmd_x", "cmd_y", "cmd_z", "x", "y", "z")),
                    field("approach", TEXT),
                ]
            ),
            (_at(iso_shots_path(C, "*")),),
            "one model's ISO shots in Φ_W, each pose with the point it was approached from",
        ),
        Kind(
            "iso_directions",
            1,
            pa.schema([*text_fields("model", "point"), field("directions", INT), field("vAP", FLOAT, "mm")]),
            (_at(iso_directions_path(C, "*")),),
            "per point of one model's ISO run: its approach directions and vAP (ISO 9283)",
        ),
        Kind(
            "budget",
            2,
            pa.schema(
                [
                    field("term", TEXT),
                    row_unit_field(),
                    field("value", FLOAT, ROW),
                    list_field("cov", 9, "mm2", "(3, 3) row-major in Φ_W; null on the rows of one number"),
                    list_field(
                        "path",
                        3,
                        "mm",
                        "the guide SMR's smooth path (x, y, z in Φ_0) about the straight guide at q1 = value, "
                        "on the 'guide path' rows; null on the others",
                    ),
                    field("source", TEXT),
                ]
            ),
            (_at(uncertainty_paths(C)["budget"]),),
            "the uncertainty budget of a calibrated position: each term, its covariance and where it comes from",
        ),
        Kind(
            "uncertainty_map",
            2,
            pa.schema(
                [
                    field("region", TEXT),
                    *(field(c, FLOAT, "mm") for c in ("x", "y", "z", "U")),
                    field("extrapolated", BOOL),
                    *(field(f"U_{t}", FLOAT, "mm") for t in MAP_TERMS),
                ]
            ),
            (_at(uncertainty_paths(C)["map"]),),
            "U (95 %) of the SMR over a grid of the ISO box and of twice its size, with each term's own",
        ),
        Kind(
            "verdict",
            1,
            pa.schema(
                [
                    field("metric", TEXT),
                    *(field(c, FLOAT, "mm") for c in ("value", "U", "limit")),
                    *text_fields("state", "point", "rule", "reason"),
                ]
            ),
            (_at(verdict_path(C)),),
            "the verdict on the after-calibration ISO figures: each metric against its limit, the rule, the state",
        ),
        Kind(
            "validation",
            1,
            pa.schema(
                [
                    field("session", TEXT),
                    field("pose", INT),
                    field("line", INT),
                    *(field(c, FLOAT, "mm") for c in ("cmd_x", "cmd_y", "cmd_z", "x", "y", "z", "error", "U")),
                    field("U_check", FLOAT, "mm"),
                    *(field(c, BOOL) for c in ("within", "extrapolated", "current")),
                ]
            ),
            (_at(validation_path(C)),),
            "the hold-out validation: per pose of the validate/ sessions, the measured error against the predicted U",
        ),
    ]
