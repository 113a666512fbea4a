"""``reports/<campaign>/campaign.rrd``: the campaign in 3D, as a Rerun recording (rerun-sdk 0.41).

Open it with ``rerun reports/<campaign>/campaign.rrd``. Everything is in the world frame
Φ_W, in mm; entity paths (campaign names escaped with ``rr.escape_entity_path_part``):

====================================== =====================================================
``campaign``                           TextDocument: the campaign's facts
``world``                              ViewCoordinates (right-handed, z up)
``world/frames/{W,L,0,0_nominal}``     Transform3D + TransformAxes3D of Φ_W, Φ_L, Φ_0
                                       (identified; nominal), each with a labelled origin
``world/tracker/<session key>``        Points3D: every tracker shot, carried to Φ_W
``world/fits/<session key>/<J>_<nest>`` ``circle`` (LineStrips3D, the fitted circle) and
                                       ``axis`` (Arrows3D, its normal through the centre)
``world/joints/<m>``                   Points3D A…E combined at home, ``…/axes`` Arrows3D
``world/robot/<model>``                ``links`` (LineStrips3D A-B-E-D-C-A, E-F, F1-F2,
                                       F1-wrist-SMR), ``joints`` (Points3D), ``smr`` at home
``world/tool/shots``                   Points3D: the tool SMR's shots in the end-effector fit
                                       (measured, Φ_W); ``world/tool/outliers`` those left out
``world/tool/residuals_x1000``         Arrows3D: each fitted shot's residual, from the predicted
                                       to the measured position, scaled up ×1000 (µm -> mm);
                                       none for an outlier (it may be metres long once scaled)
``world/iso/commanded``, ``…/box``     the commanded P1…P9 and the ISO box
``world/iso/<model>/barycentres``      measured barycentres (static)
``world/iso/<model>/shot``             on the ``pose`` timeline: the shot of that pose
``world/iso/<model>/clusters/<P>``     on the ``pose`` timeline: the cluster so far
``iso_error/<model>``                  Scalars on ``pose``: |measured − commanded| (mm)
====================================== =====================================================

``pose`` counts the poses of a model's ISO sessions in order (sessions sorted by name).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from calib.campaign import key_folder, pose_rows, smr_radius_mm
from calib.campaign.units import UM_PER_MM
from calib.fit import frame_from_points
from calib.identify.joints import POINTS as JOINT_POINTS
from calib.iso.metrics import POINTS
from calib.kinematics import forward, to_world
from calib.model import Model
from calib.report import CampaignResults, atomic_output, load_results
from calib.report.figures import box_corners, box_edges
from calib.rotations import apply, euler_xyz_to_matrix, transform

Array = NDArray[np.float64]
APPLICATION_ID = "medrue_calibration"
TIMELINE = "pose"
AXIS_LENGTH = 150.0  # mm, the triads of the frames
KIND_COLOURS = {"world": (120, 120, 120), "joints": (31, 119, 180), "links": (44, 160, 44), "iso": (148, 103, 189)}
MODEL_COLOURS = {"nominal": (214, 39, 40), "calibrated": (31, 119, 180)}
OTHER = (255, 127, 14)
TOOL_COLOUR = (23, 190, 207)
OUTLIER_COLOUR = (176, 0, 32)
#: the tool fit's residuals (µm) are drawn this many times longer than they are
RESIDUAL_SCALE = 1000
RESIDUAL_ENTITY = f"world/tool/residuals_x{RESIDUAL_SCALE}"
POINT_COLOURS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (23, 190, 207),
]


def entity(*parts: str) -> str:
    """An entity path from parts that may hold ``/`` (session keys) or odd characters (names)."""
    out: list[str] = []
    for part in parts:
        out.extend(rr.escape_entity_path_part(p) for p in str(part).split("/") if p)
    return "/".join(out)


def _circle(centre: Array, normal: Array, radius: float, n: int = 121) -> Array:
    """(n, 3) points of a full circle."""
    normal = normal / np.linalg.norm(normal)
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    t = np.linspace(0.0, 2.0 * np.pi, n)
    return centre + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)


def _T_W0(params: Mapping[str, float]) -> Array:
    R = euler_xyz_to_matrix(params["gamma_W"], params["beta_W"], params["alpha_W"])
    return transform(R, [params["x_W"], params["y_W"], params["z_W"]])


def _frame(rec: rr.RecordingStream, path: str, T: Array, label: str) -> None:
    rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), rr.TransformAxes3D(AXIS_LENGTH), static=True)
    rec.log(f"{path}/origin", rr.Points3D([[0.0, 0.0, 0.0]], labels=[label], radii=3.0, show_labels=True), static=True)


def _facts(res: CampaignResults) -> str:
    cfg = res.config
    tr = cfg.get("tracker", {}) or {}
    lines = [
        f"Campaign: {res.name}",
        f"Robot: {cfg.get('robot', '')}",
        f"Tracker: {tr.get('make', '')} {tr.get('model', '')}, serial {tr.get('serial', '')}",
        f"SMR diameter: {cfg.get('smr_diameter')} {cfg.get('units', {}).get('length', 'mm')}",
        "Everything in the world frame Φ_W, mm.",
        "",
        "Sessions (shots, poses):",
    ]
    for k, df in res.sessions.items():
        poses = pose_rows(df)
        ref = len(df) - len(poses)
        lines.append(
            f"  {k}: {len(df)} shots, {poses['pose'].nunique()} poses" + (f", {ref} reference shots" if ref else "")
        )
    tool = res.endeffector.get("residuals")
    if tool is not None and len(tool):
        out = tool["outlier"].astype(bool)
        rms = float(np.sqrt(np.mean(tool.loc[~out, "r"].to_numpy(float) ** 2))) if (~out).any() else float("nan")
        lines += [
            "",
            f"End-effector fit: {len(tool)} tool shots of {', '.join(dict.fromkeys(tool['session']))}, "
            f"{int(out.sum())} outlier(s) left out (world/tool/outliers), RMS {UM_PER_MM * rms:.1f} µm.",
            f"  {RESIDUAL_ENTITY}: residual arrows, predicted -> measured, drawn x{RESIDUAL_SCALE} "
            f"(1 µm of residual = {RESIDUAL_SCALE / 1000:g} mm in the view).",
        ]
    for model, df in res.iso.items():
        lines.append(
            f"ISO {model}: max APA {np.nanmax(df['APA'].to_numpy(float)):.3f} mm, "
            f"max RPA {np.nanmax(df['RPA'].to_numpy(float)):.3f} mm"
        )
    return "\n".join(lines)


def log_tracker(rec: rr.RecordingStream, res: CampaignResults) -> None:
    """Every session's shots in Φ_W."""
    if res.world is None:
        return
    for key, df in res.sessions.items():
        if df.empty:
            continue
        p = apply(res.world.T_W_L, df[["x", "y", "z"]].to_numpy(dtype=float))
        colour = KIND_COLOURS.get(key_folder(key), OTHER)
        rec.log(
            entity("world", "tracker", key),
            rr.Points3D(p, radii=1.5, colors=colour, labels=df["target"].astype(str).tolist(), show_labels=False),
            static=True,
        )


def log_fits(rec: rr.RecordingStream, res: CampaignResults) -> None:
    """Each nest's fitted circle and axis, carried to Φ_W (link-frame fits at the home pose)."""
    if res.world is None:
        return
    T_W_L = res.world.T_W_L
    for key, axes in res.axes.items():
        for e in axes.estimates:
            pts = _circle(np.asarray(e.centre, float), np.asarray(e.normal, float), float(e.radius))
            centre, normal = np.asarray(e.centre, float), np.asarray(e.normal, float)
            if e.home is not None:  # fitted in the frame of a neighbouring link's nests: home pose
                T = frame_from_points(*np.asarray(e.home, float).reshape(3, 3))
                pts, centre, normal = apply(T, pts), apply(T, centre), T[:3, :3] @ normal
            pts, centre, normal = apply(T_W_L, pts), apply(T_W_L, centre), T_W_L[:3, :3] @ normal
            normal = normal / np.linalg.norm(normal)
            colour = KIND_COLOURS.get(key_folder(key), OTHER)
            base = entity("world", "fits", key, f"{e.joint}_{e.nest}")
            rec.log(
                f"{base}/circle",
                rr.LineStrips3D([pts], radii=0.4, colors=colour, labels=[f"{e.joint} from {e.nest}"]),
                static=True,
            )
            rec.log(
                f"{base}/axis",
                rr.Arrows3D(origins=[centre - 40.0 * normal], vectors=[80.0 * normal], colors=colour, radii=0.6),
                static=True,
            )


def log_joints(rec: rr.RecordingStream, res: CampaignResults) -> None:
    """The combined joint points A…E at home and their mean axis directions."""
    if res.world is None:
        return
    T_W0 = _T_W0(res.world.params)
    for m, jp in res.joints.items():
        p0 = np.column_stack([np.full(5, jp.x_plane), jp.yz])
        pW = apply(T_W0, p0)
        nW = jp.normals @ T_W0[:3, :3].T
        labels = [f"{p}{m[1:]}" for p in JOINT_POINTS]
        rec.log(entity("world", "joints", m), rr.Points3D(pW, radii=4.0, labels=labels, colors=(0, 0, 0)), static=True)
        rec.log(
            entity("world", "joints", m, "axes"),
            rr.Arrows3D(origins=pW - 70.0 * nW, vectors=140.0 * nW, labels=labels, colors=(60, 60, 60), radii=1.0),
            static=True,
        )


def robot_strips(model: Model) -> tuple[list[Array], list[str], Array, list[str], Array]:
    """Links at home in Φ_W: (strips, strip labels, joint points (k, 3), their labels, SMR centre (3,))."""
    kin = forward(model, model.home_vector())
    P = {k: to_world(model, v[0]) for k, v in kin.points.items()}
    p_w = to_world(model, kin.p_w[0])
    p_S = to_world(model, kin.p_S[0])
    strips, labels = [], []
    for i in ("1", "2"):
        strips.append(np.stack([P[f"{n}{i}"] for n in "ABEDCA"]))
        labels.append(f"five-bar m{i} A-B-E-D-C")
        strips.append(np.stack([P[f"E{i}"], P[f"F{i}"]]))
        labels.append(f"E{i}-F{i}")
    strips.append(np.stack([P["F1"], P["F2"]]))
    labels.append("F1-F2 (wrist shaft)")
    strips.append(np.stack([P["F1"], p_w, p_S]))
    labels.append("wrist → SMR")
    names = sorted(P)
    return strips, labels, np.stack([P[n] for n in names]), names, p_S


def log_robot(rec: rr.RecordingStream, res: CampaignResults, models: Mapping[str, Model]) -> None:
    """The robot at home under each model."""
    smr_radius = smr_radius_mm(res.config)
    for name, model in models.items():
        colour = MODEL_COLOURS.get(name, OTHER)
        strips, labels, pts, names, p_S = robot_strips(model)
        base = entity("world", "robot", name)
        rec.log(f"{base}/links", rr.LineStrips3D(strips, radii=2.0, colors=colour, labels=labels), static=True)
        rec.log(f"{base}/joints", rr.Points3D(pts, radii=4.0, colors=colour, labels=names), static=True)
        rec.log(
            f"{base}/smr", rr.Points3D([p_S], radii=smr_radius, colors=colour, labels=[f"SMR ({name})"]), static=True
        )


def log_iso(rec: rr.RecordingStream, res: CampaignResults) -> None:
    """The commanded box, the barycentres, and per pose the shot and the growing clusters."""
    commanded_done = False
    for name in res.iso_models():
        if name not in res.iso_shots:
            continue
        df = res.iso_shots[name]  # by session then pose, as the ISO stage wrote them
        colour = MODEL_COLOURS.get(name, OTHER)
        xyz = df[["x", "y", "z"]].to_numpy(dtype=float)
        points = df["point"].astype(str).to_numpy()
        seq = np.arange(1, len(df) + 1, dtype=np.int64)
        if not commanded_done and {"cmd_x", "cmd_y", "cmd_z"} <= set(df.columns):
            cmd = df.groupby("point")[["cmd_x", "cmd_y", "cmd_z"]].first().reindex(list(POINTS)).to_numpy(float)
            if np.isfinite(cmd).all():
                rec.log(
                    "world/iso/commanded",
                    rr.Points3D(cmd, radii=3.0, colors=(20, 20, 20), labels=list(POINTS), show_labels=True),
                    static=True,
                )
                rec.log(
                    "world/iso/box",
                    rr.LineStrips3D(box_edges(box_corners(cmd)), radii=0.5, colors=(150, 150, 150)),
                    static=True,
                )
                commanded_done = True
        base = entity("world", "iso", name)
        bary = df.groupby("point")[["x", "y", "z"]].mean().reindex(list(POINTS)).dropna()
        rec.log(
            f"{base}/barycentres",
            rr.Points3D(bary.to_numpy(float), radii=2.5, colors=colour, labels=[f"{p} ({name})" for p in bary.index]),
            static=True,
        )
        time = [rr.TimeColumn(TIMELINE, sequence=seq)]
        rec.send_columns(
            f"{base}/shot",
            indexes=time,
            columns=rr.Points3D.columns(
                positions=xyz, labels=points, colors=np.tile(np.array(colour, np.uint8), (len(xyz), 1))
            ),
        )
        for j, p in enumerate(POINTS):
            mask = points == p
            if not mask.any():
                continue
            pts = xyz[mask]
            m = len(pts)
            cum = np.concatenate([pts[: k + 1] for k in range(m)])
            lengths = np.arange(1, m + 1)
            c = np.tile(np.array(POINT_COLOURS[j], np.uint8), (len(cum), 1))
            rec.send_columns(
                f"{base}/clusters/{p}",
                indexes=[rr.TimeColumn(TIMELINE, sequence=seq[mask])],
                columns=rr.Points3D.columns(
                    positions=cum, colors=c, radii=np.full(len(cum), 0.6, np.float32)
                ).partition(lengths),
            )
        if {"cmd_x", "cmd_y", "cmd_z"} <= set(df.columns):
            err = np.linalg.norm(xyz - df[["cmd_x", "cmd_y", "cmd_z"]].to_numpy(float), axis=1)
            rec.send_columns(entity("iso_error", name), indexes=time, columns=rr.Scalars.columns(scalars=err))


def log_tool(rec: rr.RecordingStream, res: CampaignResults) -> None:
    """The end-effector fit's tool shots (Φ_W) and their residuals, scaled by :data:`RESIDUAL_SCALE`."""
    df = res.endeffector.get("residuals")
    if df is None or df.empty:
        return
    out = df["outlier"].astype(bool).to_numpy()
    measured = df[["x", "y", "z"]].to_numpy(dtype=float)
    predicted = df[["px", "py", "pz"]].to_numpy(dtype=float)
    r_um = UM_PER_MM * df["r"].to_numpy(dtype=float)
    labels = [f"{s} pose {int(p)}: |r| {r:.1f} µm" for s, p, r in zip(df["session"].astype(str), df["pose"], r_um)]
    keep = ~out
    if keep.any():
        rec.log(
            "world/tool/shots",
            rr.Points3D(
                measured[keep],
                radii=2.0,
                colors=TOOL_COLOUR,
                labels=[lb for lb, k in zip(labels, keep) if k],
                show_labels=False,
            ),
            static=True,
        )
        rec.log(
            RESIDUAL_ENTITY,
            rr.Arrows3D(
                origins=predicted[keep],
                vectors=RESIDUAL_SCALE * (measured[keep] - predicted[keep]),
                radii=0.4,
                colors=TOOL_COLOUR,
                labels=[f"{lb} (drawn x{RESIDUAL_SCALE})" for lb, k in zip(labels, keep) if k],
                show_labels=False,
            ),
            static=True,
        )
    if out.any():
        bad = [f"outlier, left out: {lb}" for lb, o in zip(labels, out) if o]
        rec.log(
            "world/tool/outliers",
            rr.Points3D(measured[out], radii=4.0, colors=OUTLIER_COLOUR, labels=bad, show_labels=True),
            static=True,
        )


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/world", name="Φ_W (mm)"),
            rrb.Vertical(
                rrb.TextDocumentView(origin="/campaign", name="Campaign"),
                rrb.TimeSeriesView(origin="/iso_error", name="ISO |measured − commanded| (mm)"),
            ),
            column_shares=[3, 1],
        ),
        collapse_panels=True,
    )


def record(rec: rr.RecordingStream, res: CampaignResults, models: Mapping[str, Model]) -> None:
    """Log the whole campaign into ``rec``."""
    rec.send_recording_name(f"{res.name}: MedRUE calibration")
    rec.log("campaign", rr.TextDocument(_facts(res), media_type=rr.MediaType.TEXT), static=True)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _frame(rec, "world/frames/W", np.eye(4), "Φ_W")
    if res.world is not None:
        _frame(rec, "world/frames/L", res.world.T_W_L, "Φ_L (tracker)")
        _frame(rec, "world/frames/0", _T_W0(res.world.params), "Φ_0 (identified)")
    if "nominal" in models:
        _frame(rec, "world/frames/0_nominal", _T_W0(models["nominal"].values), "Φ_0 (nominal)")
    log_tracker(rec, res)
    log_fits(rec, res)
    log_joints(rec, res)
    log_robot(rec, res, models)
    log_tool(rec, res)
    log_iso(rec, res)


def write_recording(out_path: Path, campaign_dir: Path, inputs: Mapping[str, Sequence[Path]]) -> None:
    """Write ``campaign.rrd`` for a campaign from its results artifacts (atomically).

    Parameters
    ----------
    out_path : the recording to write (``reports/<campaign>/campaign.rrd``).
    campaign_dir : the campaign folder (campaign.yaml and the nominal model it names).
    inputs : artifact kind -> paths (see :mod:`calib.report`); ``model`` gives the calibrated model.
    """
    res = load_results(Path(campaign_dir), inputs)
    models = {"nominal": res.nominal()}
    if res.calibrated is not None:
        models["calibrated"] = res.calibrated
    rec = rr.RecordingStream(APPLICATION_ID)
    if not rr.is_enabled(rec):
        raise RuntimeError("Rerun logging is disabled (is RERUN=off set in the environment?)")
    with atomic_output(Path(out_path), suffix=".rrd") as tmp:
        rec.save(tmp, default_blueprint=blueprint())
        try:
            record(rec, res, models)
        finally:
            rec.flush()
            rec.disconnect()


def read_entities(path: Path) -> dict[str, dict[str, Any]]:
    """What a recording holds, per entity path: rows, static, timelines, columns, and the
    number of positions (``Points3D:positions``) summed over all rows."""
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(Path(path)).store().stream().to_chunks():
        rb = chunk.to_record_batch()
        e = out.setdefault(
            chunk.entity_path,
            {"rows": 0, "static": chunk.is_static, "timelines": set(), "columns": set(), "positions": 0},
        )
        e["rows"] += chunk.num_rows
        e["timelines"] |= set(chunk.timeline_names)
        e["columns"] |= set(rb.schema.names)
        if "Points3D:positions" in rb.schema.names:
            col = rb.column("Points3D:positions")
            lengths = pc.list_value_length(col)
            e["positions"] += (
                int(pc.sum(lengths).as_py() or 0) if isinstance(col.type, (pa.ListType, pa.LargeListType)) else 0
            )
    return out
