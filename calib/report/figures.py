"""Plotly figures of the report: fit residuals, the tool fit's residuals, the P1 clusters, ISO
bars, the ISO box in 3D.

Every text that comes from the campaign (session, nest, model names) is HTML-escaped
here, because plotly renders its strings as (a subset of) HTML. Lengths are mm in Φ_W,
except residuals and the P1 cluster spreads, shown in µm to keep the numbers readable.
"""

from __future__ import annotations

from collections.abc import Mapping
from html import escape

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from numpy.typing import NDArray
from plotly.subplots import make_subplots

from calib.campaign.units import UM_PER_MM
from calib.iso.metrics import CORNER_FRACTION, CORNER_SIGNS, POINTS

Array = NDArray[np.float64]

MODEL_COLOURS = {"nominal": "#d62728", "calibrated": "#1f77b4"}
OTHER_COLOURS = ("#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
FONT = {"family": "system-ui, -apple-system, 'Segoe UI', Roboto, Helvetica, Arial, sans-serif", "size": 12}
#: plotly.js config of every figure: no logo, no "Share chart" upload to Plotly Cloud
CONFIG = {"displaylogo": False, "showSendToCloud": False, "responsive": True}


def model_label(model: str) -> str:
    """``nominal`` -> "before (nominal model)", ``calibrated`` -> "after (calibrated model)"."""
    return {"nominal": "before (nominal model)", "calibrated": "after (calibrated model)"}.get(model, model)


def model_colour(model: str, k: int = 0) -> str:
    return MODEL_COLOURS.get(model, OTHER_COLOURS[k % len(OTHER_COLOURS)])


def layout(fig: go.Figure, title: str, height: int = 420) -> go.Figure:
    fig.update_layout(
        title={"text": title, "x": 0.0, "xanchor": "left", "font": {"size": 15}},
        font=FONT,
        height=height,
        margin={"l": 60, "r": 20, "t": 60, "b": 50},
        template="plotly_white",
        legend={"font": {"size": 11}},
    )
    return fig


#: columns of the circle-fit residuals' small multiples; each session takes a radial and an
#: axial panel, one above the other
RESIDUAL_COLUMNS = 3


def residual_grid_figure(residuals: Mapping[str, pd.DataFrame]) -> go.Figure:
    """Circle-fit residuals of every session as small multiples: per session, radial (top) and
    axial (below) residual (µm) against pose, one trace per nest; every radial panel shares
    one y range and every axial panel another, so sessions compare at a glance.

    ``residuals``: session key -> ``joint, nest, frame, pose, radial, axial`` (mm), as the axes
    stage writes them.
    """
    keys = list(residuals)
    cols = min(RESIDUAL_COLUMNS, max(len(keys), 1))
    blocks = -(-len(keys) // cols) if keys else 1
    titles = []
    for b in range(blocks):
        for part in ("radial", "axial"):
            for c in range(cols):
                k = b * cols + c
                titles.append(f"{escape(keys[k])}: {part}" if k < len(keys) else "")
    fig = make_subplots(
        rows=2 * blocks,
        cols=cols,
        vertical_spacing=0.1 / blocks,
        horizontal_spacing=0.05,
        subplot_titles=titles,
    )
    for k, key in enumerate(keys):
        b, c = divmod(k, cols)
        groups = residuals[key].groupby(["joint", "nest", "frame"], sort=False)
        for j, ((joint, nest, frame), g) in enumerate(groups):
            g = g.sort_values("pose")
            where = "Φ_L" if str(frame) == "L" else f"frame of {frame}"
            name = escape(f"{joint} · {nest}")
            hover = escape(f"{key}: {joint} · {nest} ({where})") + "<br>pose %{x}<br>%{y:.1f} µm<extra></extra>"
            colour = PALETTE[j % len(PALETTE)]
            for r, col in ((0, "radial"), (1, "axial")):
                fig.add_trace(
                    go.Scatter(
                        x=g["pose"].to_numpy(),
                        y=UM_PER_MM * g[col].to_numpy(dtype=float),
                        mode="lines+markers",
                        marker={"size": 3, "color": colour},
                        line={"width": 1, "color": colour},
                        name=name,
                        showlegend=False,
                        hovertemplate=hover,
                    ),
                    row=2 * b + r + 1,
                    col=c + 1,
                )
    # shared ranges: every radial panel matches the first radial axis, every axial the first axial
    for b in range(blocks):
        for c in range(cols):
            for r, ref in ((0, "y"), (1, f"y{cols + 1}")):
                row = 2 * b + r + 1
                n = (row - 1) * cols + c + 1
                if n != (1 if r == 0 else cols + 1):
                    fig.update_yaxes(matches=ref, row=row, col=c + 1)
                fig.update_yaxes(zeroline=True, row=row, col=c + 1)
            # a session's two panels share their pose axis, labelled below the axial one
            radial_x = "x" if b == 0 and c == 0 else f"x{2 * b * cols + c + 1}"
            fig.update_xaxes(showticklabels=False, row=2 * b + 1, col=c + 1)
            fig.update_xaxes(matches=radial_x, row=2 * b + 2, col=c + 1)
        fig.update_yaxes(title_text="radial (µm)", row=2 * b + 1, col=1)
        fig.update_yaxes(title_text="axial (µm)", row=2 * b + 2, col=1)
    for c in range(cols):
        fig.update_xaxes(title_text="pose", row=2 * blocks, col=c + 1)
    fig.update_annotations(font={"size": 11})
    return layout(fig, "Circle-fit residuals per session and nest", height=150 + 300 * blocks)


def log_ticks(values: Array) -> list[float]:
    """Tick values 1, 2, 5, 10, 20 … spanning ``values`` (> 0), for a log axis: plotly labels
    every minor tick of a short log range with its leading digit only (40 reads "4")."""
    if not len(values):
        return [1.0, 10.0, 100.0]
    lo, hi = np.floor(np.log10(np.min(values))), np.ceil(np.log10(np.max(values)))
    return [float(m * 10.0**e) for e in np.arange(lo, hi + 1) for m in (1, 2, 5) if m * 10.0**e <= 10.0**hi]


def tool_residual_figure(residuals: pd.DataFrame, rms: float) -> go.Figure:
    """The end-effector fit's residuals per pose (µm): |r| on a log scale, one trace per session,
    outliers marked, the RMS as a line; below, r_x, r_y, r_z of the shots in the fit.

    ``residuals``: the end-effector stage's table (``session, pose, line, rx, ry, rz, r, s,
    gamma, outlier``; mm, Φ_W). ``rms``: RMS of the inliers' |r| (mm).
    """
    titles = ("|measured − predicted| (log scale)", "components in Φ_W (shots in the fit)")
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.1, subplot_titles=titles)
    df = residuals.copy()
    df["outlier"] = df["outlier"].astype(bool)
    df["session"] = df["session"].astype(str)
    hover = (
        "%{customdata[0]} pose %{x}, line %{customdata[1]}<br>|r| %{customdata[2]:.1f} µm"
        "<br>last q1 move %{customdata[3]}, γ %{customdata[4]:.1f}°<extra></extra>"
    )

    def custom(g: pd.DataFrame) -> np.ndarray:
        s = np.where(g["s"].to_numpy(dtype=float) > 0, "+x", "−x") if "s" in g.columns else np.full(len(g), "—")
        gamma = g["gamma"].to_numpy(dtype=float) if "gamma" in g.columns else np.full(len(g), np.nan)
        return np.stack(
            [
                [escape(v) for v in g["session"]],
                g["line"].astype(int).astype(str),
                UM_PER_MM * g["r"].to_numpy(dtype=float),
                s,
                gamma,
            ],
            axis=1,
        ).astype(object)

    for k, (session, g) in enumerate(df.groupby("session", sort=True)):
        g = g[~g["outlier"]].sort_values("pose")
        if g.empty:
            continue
        colour = PALETTE[k % len(PALETTE)]
        fig.add_trace(
            go.Scatter(
                x=g["pose"].to_numpy(),
                y=UM_PER_MM * g["r"].to_numpy(dtype=float),
                mode="markers",
                marker={"size": 6, "color": colour},
                name=escape(session),
                legendgroup=escape(session),
                customdata=custom(g),
                hovertemplate=hover,
            ),
            row=1,
            col=1,
        )
    bad = df[df["outlier"]]
    if len(bad):
        fig.add_trace(
            go.Scatter(
                x=bad["pose"].to_numpy(),
                y=UM_PER_MM * bad["r"].to_numpy(dtype=float),
                mode="markers",
                marker={"size": 11, "color": "#b00020", "symbol": "x"},
                name=f"outliers ({len(bad)}, left out)",
                customdata=custom(bad),
                hovertemplate="outlier: " + hover,
            ),
            row=1,
            col=1,
        )
    if np.isfinite(rms) and len(df):
        x = [float(df["pose"].min()), float(df["pose"].max())]
        fig.add_trace(
            go.Scatter(
                x=x,
                y=[UM_PER_MM * rms] * 2,
                mode="lines",
                line={"color": "#444", "dash": "dash", "width": 1},
                name=f"RMS {UM_PER_MM * rms:.1f} µm",
                hoverinfo="skip",
            ),
            row=1,
            col=1,
        )
    good = df[~df["outlier"]].sort_values(["session", "pose"])
    for col, colour in (("rx", "#1f77b4"), ("ry", "#2ca02c"), ("rz", "#ff7f0e")):
        name = f"r_{col[1]}"
        fig.add_trace(
            go.Scatter(
                x=good["pose"].to_numpy(),
                y=UM_PER_MM * good[col].to_numpy(dtype=float),
                mode="markers",
                marker={"size": 5, "color": colour, "opacity": 0.8},
                name=name,
                customdata=[escape(v) for v in good["session"]],
                hovertemplate=f"{name} %{{y:.1f}} µm<br>%{{customdata}} pose %{{x}}<extra></extra>",
            ),
            row=2,
            col=1,
        )
    r_um = UM_PER_MM * df["r"].to_numpy(dtype=float)
    ticks = log_ticks(r_um[np.isfinite(r_um) & (r_um > 0)])
    fig.update_yaxes(
        type="log", title_text="|r| (µm)", tickvals=ticks, ticktext=[f"{v:g}" for v in ticks], row=1, col=1
    )
    fig.update_yaxes(title_text="r (µm)", row=2, col=1, zeroline=True)
    fig.update_xaxes(title_text="pose", row=2, col=1)
    return layout(fig, f"End-effector fit: tool SMR residuals per pose (RMS {UM_PER_MM * rms:.1f} µm)", height=520)


def p1_cluster_figure(model: str, clusters: pd.DataFrame) -> go.Figure:
    """The P1 shots minus their barycentre, coloured by the point they were approached from.

    ``clusters``: :func:`calib.iso.metrics.p1_approach_clusters` of the model's sessions in Φ_W
    (``x, y, z`` mm, ``approach``). Shown as x–y and x–z views in µm (the paper's Figure 5).
    """
    xyz = clusters[["x", "y", "z"]].to_numpy(dtype=float)
    d = UM_PER_MM * (xyz - xyz.mean(axis=0))
    approach = clusters["approach"].astype(object).where(clusters["approach"].notna(), None)
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.1, subplot_titles=("x–y (top view)", "x–z (side view)"))
    labels = [p for p in POINTS[1:] if (approach == p).any()]
    others = sorted({str(a) for a in approach.dropna()} - set(POINTS))
    for k, label in enumerate([*labels, *others, None]):
        mask = (approach.isna() if label is None else approach == label).to_numpy()
        if not mask.any():
            continue
        name = "first shot (no predecessor)" if label is None else f"from {escape(label)}"
        colour = "#7f7f7f" if label is None else PALETTE[k % len(PALETTE)]
        for col, (a, b) in ((1, (0, 1)), (2, (0, 2))):
            fig.add_trace(
                go.Scatter(
                    x=d[mask, a],
                    y=d[mask, b],
                    mode="markers",
                    name=name,
                    legendgroup=name,
                    showlegend=col == 1,
                    marker={"size": 6, "color": colour, "opacity": 0.8},
                    hovertemplate=name + "<br>Δ %{x:.1f}, %{y:.1f} µm<extra></extra>",
                ),
                row=1,
                col=col,
            )
    fig.update_xaxes(title_text="Δx (µm)", row=1, col=1)
    fig.update_yaxes(title_text="Δy (µm)", row=1, col=1, scaleanchor="x", scaleratio=1)
    fig.update_xaxes(title_text="Δx (µm)", row=1, col=2)
    fig.update_yaxes(title_text="Δz (µm)", row=1, col=2, scaleanchor="x2", scaleratio=1)
    title = f"P1 by approach direction, {escape(model_label(model))}: shots minus the P1 barycentre (n = {len(d)})"
    return layout(fig, title, height=440)


#: before and after are drawn on one axis when their largest values differ by less than this
#: factor; otherwise each on its own panel, the after values in µm
SPLIT_FACTOR = 20.0
#: the acceptance limit is drawn as a line when at most this many times the largest after
#: value, else only named (a line far above would press the dots onto the axis)
LIMIT_IN_VIEW = 3.0


def split_before_after(before: float, after: float) -> bool:
    """Whether before and after need panels of their own (their maxima, mm, differ by
    :data:`SPLIT_FACTOR` or more): on one linear axis the after values would lie on zero."""
    return bool(np.isfinite(before) and np.isfinite(after) and after > 0 and before / after >= SPLIT_FACTOR)


def iso_points_figure(iso: Mapping[str, pd.DataFrame], limits: Mapping[str, float] | None = None) -> go.Figure:
    """APA (P1 … P9) and RPA (P2 … P9) per point as dots on linear axes, before and after.

    A row per metric. When ``iso`` has both the nominal and the calibrated model and their
    values differ by :data:`SPLIT_FACTOR` or more (:func:`split_before_after`), each model has
    a panel of its own: before in mm on the left, after in µm on the right, with the
    acceptance limit (``limits``: ``max_APA``, ``max_RPA`` in mm) as a dashed line; otherwise
    every model is on one panel in mm. ``iso``: model -> its ISO table (a row per point).
    """
    metrics = (("APA", POINTS), ("RPA", POINTS[1:]))
    tables = {m: df.set_index("point").reindex(list(POINTS)) for m, df in iso.items()}
    peak = {m: float(np.nanmax(t[["APA", "RPA"]].to_numpy(dtype=float))) for m, t in tables.items()}
    split = "nominal" in tables and "calibrated" in tables
    split = split and split_before_after(peak["nominal"], peak["calibrated"])
    # a panel: (its models, the scale from mm, its unit)
    if split:
        panels = [(["nominal"], 1.0, "mm"), (["calibrated"], UM_PER_MM, "µm")]
        titles = [f"{metric}, {model_label(ms[0])} ({u})" for metric, _ in metrics for ms, _, u in panels]
    else:
        panels = [(list(tables), 1.0, "mm")]
        titles = [f"{metric} per point (mm)" for metric, _ in metrics]
    fig = make_subplots(rows=2, cols=len(panels), horizontal_spacing=0.1, vertical_spacing=0.16, subplot_titles=titles)
    for r, (metric, points) in enumerate(metrics, start=1):
        for c, (models, scale, unit) in enumerate(panels, start=1):
            for k, model in enumerate(models):
                y = scale * tables[model].loc[list(points), metric].to_numpy(dtype=float)
                name = escape(model_label(model))
                fig.add_trace(
                    go.Scatter(
                        x=list(points),
                        y=y,
                        mode="markers+lines",
                        line={"width": 1, "color": model_colour(model, k), "dash": "dot"},
                        marker={"size": 9, "color": model_colour(model, k)},
                        name=name,
                        legendgroup=name,
                        showlegend=r == 1,
                        hovertemplate=name + f"<br>{metric} %{{x}}: %{{y:.3f}} {unit}<extra></extra>",
                    ),
                    row=r,
                    col=c,
                )
            limit = (limits or {}).get(f"max_{metric}")
            if limit is not None and "calibrated" in models:
                # drawn where it does not squash the dots; else said in words at the top
                y_max = scale * float(np.nanmax(tables["calibrated"].loc[list(points), metric].to_numpy(dtype=float)))
                shown = scale * float(limit) <= LIMIT_IN_VIEW * y_max
                fig.add_hline(
                    y=scale * float(limit) if shown else y_max,
                    line={"color": "#b00020", "dash": "dash", "width": 1 if shown else 0},
                    annotation_text=f"acceptance limit {scale * float(limit):g} {unit}" + ("" if shown else " (above)"),
                    annotation_position="top left",
                    annotation_font={"size": 10, "color": "#b00020"},
                    row=r,
                    col=c,
                )
            fig.update_yaxes(title_text=f"{metric} ({unit})", rangemode="tozero", row=r, col=c)
    title = "ISO 9283 accuracy per point, before and after calibration"
    if split:
        title += " (before in mm, after in µm: about " + f"{peak['nominal'] / peak['calibrated']:.0f}× apart)"
    return layout(fig, title, height=560)


def box_corners(commanded: Array) -> Array:
    """The 8 corners C1 … C8 of the ISO box from the commanded P1 … P9 ``(9, 3)``."""
    p1 = commanded[0]
    return p1 + (commanded[1:] - p1) / CORNER_FRACTION


def box_edges(corners: Array) -> list[Array]:
    """The 12 edges of the box with corners C1 … C8 (CORNER_SIGNS order), each ``(2, 3)``."""
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(CORNER_SIGNS[i] != CORNER_SIGNS[j]) == 1:
                edges.append(np.stack([corners[i], corners[j]]))
    return edges


def iso_box_figure(commanded: Array, barycentres: Mapping[str, Array]) -> go.Figure:
    """The commanded ISO box and points with each model's measured barycentres, in Φ_W (mm)."""
    fig = go.Figure()
    edges = box_edges(box_corners(commanded))
    ex: list[float | None] = []
    ey: list[float | None] = []
    ez: list[float | None] = []
    for e in edges:
        for axis, out in enumerate((ex, ey, ez)):
            out.extend([e[0, axis], e[1, axis], None])
    fig.add_trace(
        go.Scatter3d(
            x=ex,
            y=ey,
            z=ez,
            mode="lines",
            line={"color": "#999", "width": 2},
            name="ISO box (corners C1…C8)",
            hoverinfo="skip",
        )
    )
    fig.add_trace(
        go.Scatter3d(
            x=commanded[:, 0],
            y=commanded[:, 1],
            z=commanded[:, 2],
            mode="markers+text",
            text=list(POINTS),
            textposition="top center",
            name="commanded P1…P9",
            marker={"size": 6, "color": "#222", "symbol": "diamond-open"},
            hovertemplate="commanded %{text}<br>%{x:.3f}, %{y:.3f}, %{z:.3f} mm<extra></extra>",
        )
    )
    for k, (model, bary) in enumerate(barycentres.items()):
        name = escape(f"barycentres, {model_label(model)}")
        err = np.linalg.norm(bary - commanded, axis=1)
        fig.add_trace(
            go.Scatter3d(
                x=bary[:, 0],
                y=bary[:, 1],
                z=bary[:, 2],
                mode="markers",
                name=name,
                marker={"size": 5, "color": model_colour(model, k)},
                text=list(POINTS),
                customdata=err,
                hovertemplate=name + "<br>%{text}: %{x:.3f}, %{y:.3f}, %{z:.3f} mm"
                "<br>APA %{customdata:.3f} mm<extra></extra>",
            )
        )
        lx: list[float | None] = []
        ly: list[float | None] = []
        lz: list[float | None] = []
        for a, b in zip(commanded, bary):
            for axis, out in enumerate((lx, ly, lz)):
                out.extend([a[axis], b[axis], None])
        fig.add_trace(
            go.Scatter3d(
                x=lx,
                y=ly,
                z=lz,
                mode="lines",
                showlegend=False,
                hoverinfo="skip",
                line={"color": model_colour(model, k), "width": 2, "dash": "dot"},
            )
        )
    fig.update_layout(
        scene={
            "xaxis_title": "x_W (mm)",
            "yaxis_title": "y_W (mm)",
            "zaxis_title": "z_W (mm)",
            "aspectmode": "data",
            "camera": {"eye": {"x": 1.3, "y": -1.9, "z": 1.2}},
        }
    )
    return layout(fig, "Commanded ISO box and measured barycentres (Φ_W)", height=600)


def uncertainty_map_figure(box: pd.DataFrame) -> go.Figure:
    """U (95 %, µm) of the SMR over the ISO box: one x–y map per z level of the grid.

    ``box``: the ISO box's rows of ``uncertainty/map.parquet`` (x, y, z, U in mm), a regular grid.
    """
    levels = sorted(box["z"].unique())
    fig = make_subplots(
        rows=1,
        cols=len(levels),
        shared_yaxes=True,
        subplot_titles=[f"z = {z:.0f} mm" for z in levels],
        horizontal_spacing=0.04,
    )
    top = float(box["U"].max()) * UM_PER_MM
    for k, z in enumerate(levels, start=1):
        level = box[box["z"] == z].pivot_table(index="y", columns="x", values="U")
        fig.add_trace(
            go.Heatmap(
                x=level.columns.to_numpy(),
                y=level.index.to_numpy(),
                z=UM_PER_MM * level.to_numpy(),
                zmin=0.0,
                zmax=top,
                colorscale="Viridis",
                showscale=k == len(levels),
                colorbar={"title": {"text": "U (µm)"}},
                hovertemplate="x %{x:.0f} mm, y %{y:.0f} mm: U %{z:.1f} µm<extra></extra>",
            ),
            row=1,
            col=k,
        )
        fig.update_xaxes(title_text="x_W (mm)", row=1, col=k)
    fig.update_yaxes(title_text="y_W (mm)", row=1, col=1)
    return layout(fig, "Predicted SMR position uncertainty U (k = 2) over the ISO box", height=340)
