"""A robot's history page (``reports/robots/<serial>.html``) and the fleet's index (``reports/index.html``).

Both read the campaigns' artifacts (their parameter tables, ISO tables and session tables)
into :class:`calib.history.CampaignRecord`; :mod:`calib.history` computes the series, the
changes and the verdict; the pages are jinja2 templates (``history.html.j2``,
``index.html.j2``), rendered and formatted by :mod:`calib.report.formatting` like the campaign
report, self-contained and offline (plotly.js inlined once in the head, nothing fetched). The
templates' version is a param of the rules (``FLEET_TEMPLATES``, workflow/rules/fleet.smk): an
edit of the campaign report's sections re-runs no history.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from markupsafe import Markup
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from calib import artifact
from calib import history as H
from calib.iso.acceptance import METRICS, PENDING, Verdict, acceptance_limits, worst
from calib.report import atomic_output
from calib.report import figures as F
from calib.report.formatting import figure, fmt, fmt_std, render
from calib.store.paths import INDEX

__all__ = [
    "CampaignFiles",
    "campaign_record",
    "history_stage",
    "index_context",
    "index_stage",
    "render_history",
    "render_index",
    "write_history",
    "write_index",
]

#: small multiples per row of the parameter figure
COLUMNS = 4
#: height of one row of small multiples (px)
ROW_HEIGHT = 190
#: decimals of a change in the table, per unit
DECIMALS = {"mm": 4, "deg": 5}
DRIFT_COLOUR = "#b00020"


@dataclass(frozen=True)
class CampaignFiles:
    """The artifacts of one campaign that a history or the index reads.

    Attributes
    ----------
    name : the campaign's name.
    serial : its campaign.yaml ``robot_serial`` (None if it gives none).
    robot : its campaign.yaml ``robot``.
    parameters : ``results/<c>/model/parameters.parquet``.
    iso : ISO model → ``results/<c>/iso/<model>.parquet`` (those the campaign has).
    sessions : its session tables ``results/<c>/ingest/<key>.parquet`` (for the first shot).
    acceptance : campaign.yaml's ``acceptance`` (None: the defaults).
    report : ``reports/<c>/report.html``.
    verdict : ``results/<c>/verdict.parquet``: the campaign's verdict, as its report states it
        (guarded, PENDING when its after-calibration run is not of its current model).
    """

    name: str
    serial: str | None
    robot: str
    parameters: str
    iso: Mapping[str, str]
    sessions: Sequence[str]
    acceptance: Mapping[str, float] | None
    report: str
    verdict: str = ""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CampaignFiles:
        """From the plain mapping the workflow passes as a rule's params."""
        return cls(
            name=str(d["name"]),
            serial=None if d.get("serial") is None else str(d["serial"]),
            robot=str(d.get("robot", "")),
            parameters=str(d["parameters"]),
            iso={str(k): str(v) for k, v in dict(d.get("iso", {})).items()},
            sessions=[str(s) for s in d.get("sessions", [])],
            acceptance=d.get("acceptance"),
            report=str(d["report"]),
            verdict=str(d.get("verdict", "")),
        )


def campaign_record(files: CampaignFiles, *, with_parameters: bool = True) -> H.CampaignRecord:
    """One campaign's :class:`calib.history.CampaignRecord` read from its artifacts."""
    times: list[str] = []
    for path in files.sessions:
        table = artifact.read_table(path)
        if "time" in table.columns:
            times += [str(t) for t in table["time"] if isinstance(t, str) and t]
    iso = {model: artifact.read_table(path) for model, path in files.iso.items() if Path(path).is_file()}
    parameters = (
        artifact.read_table(files.parameters)
        if with_parameters
        else pd.DataFrame(columns=["parameter", "group", "unit", "identified", "std"])
    )
    after = iso.get("calibrated")
    # the verdict stage's, never recomputed here: a simple comparison would pass a run of
    # another model's program, or one within its U of a limit
    status = (
        Verdict.from_table(artifact.read_table(files.verdict, "verdict")).status
        if files.verdict and Path(files.verdict).is_file()
        else PENDING
    )
    return H.CampaignRecord(
        name=files.name,
        date=H.first_shot(times),
        parameters=parameters,
        iso_nominal=worst(iso["nominal"]) if "nominal" in iso else None,
        iso_calibrated=worst(after) if after is not None else None,
        verdict=status,
    )


# --------------------------------------------------------------------------- figures


def parameter_figure(series: pd.DataFrame, drift: pd.DataFrame) -> go.Figure | None:
    """Small multiples: each tested parameter's value ± BAND_K σ per campaign; a panel with a
    significant drift is titled with ⚠ and the campaigns after each drift are drawn red."""
    tested = series[np.isfinite(series["std"].to_numpy(dtype=float))]
    names = list(dict.fromkeys(tested["parameter"]))
    if not names:
        return None
    flagged = drift[drift["significant"]] if len(drift) else drift
    after = {(r.parameter, r.to_campaign) for r in flagged.itertuples(index=False)}
    drifted = {p for p, _ in after}
    units = dict(zip(tested["parameter"], tested["unit"]))
    titles = [f"{'⚠ ' if n in drifted else ''}{n} ({units[n]})" for n in names]
    rows = math.ceil(len(names) / COLUMNS)
    fig = make_subplots(rows=rows, cols=COLUMNS, subplot_titles=titles, vertical_spacing=0.35 / rows + 0.02)
    for k, name in enumerate(names):
        s = tested[tested["parameter"] == name].sort_values("index")
        row, col = k // COLUMNS + 1, k % COLUMNS + 1
        colour = DRIFT_COLOUR if name in drifted else F.PALETTE[0]
        unit = str(s["unit"].iloc[0])
        fig.add_trace(
            go.Scatter(
                x=s["campaign"],
                y=s["upper"],
                mode="lines",
                line={"width": 0},
                hoverinfo="skip",
                showlegend=False,
            ),
            row=row,
            col=col,
        )
        fig.add_trace(
            go.Scatter(
                x=s["campaign"],
                y=s["lower"],
                mode="lines",
                line={"width": 0},
                fill="tonexty",
                fillcolor="rgba(31,119,180,0.18)" if name not in drifted else "rgba(176,0,32,0.15)",
                hoverinfo="skip",
                showlegend=False,
            ),
            row=row,
            col=col,
        )
        marker = [DRIFT_COLOUR if (name, c) in after else colour for c in s["campaign"]]
        fig.add_trace(
            go.Scatter(
                x=s["campaign"],
                y=s["identified"],
                mode="lines+markers",
                line={"color": colour, "width": 1.5},
                marker={"color": marker, "size": 7},
                error_y={"type": "data", "array": H.BAND_K * s["std"], "visible": True, "color": colour},
                name=name,
                showlegend=False,
                hovertemplate=f"%{{x}}<br>{name} = %{{y:.5f}} {unit}<extra></extra>",
            ),
            row=row,
            col=col,
        )
    fig.update_xaxes(showticklabels=rows == 1)
    for col in range(1, COLUMNS + 1):  # the campaigns' names under the last row only
        fig.update_xaxes(showticklabels=True, tickangle=-30, row=rows, col=col)
    F.layout(fig, f"Identified parameters across the campaigns, ±{H.BAND_K:g} σ", height=ROW_HEIGHT * rows + 120)
    fig.update_annotations(font_size=11)
    return fig


def accuracy_figure(acc: pd.DataFrame, limits: Mapping[str, float]) -> go.Figure | None:
    """APA, RPA, RP (worst over P1 … P9) per campaign, before (dashed) and after calibration."""
    if not len(acc):
        return None
    fig = go.Figure()
    for k, m in enumerate(METRICS):
        colour = F.PALETTE[k]
        for model, dash in (("calibrated", "solid"), ("nominal", "dot")):
            y = acc[f"{m}_{model}"].to_numpy(dtype=float)
            if not np.isfinite(y).any():
                continue
            fig.add_trace(
                go.Scatter(
                    x=acc["campaign"],
                    y=y,
                    mode="lines+markers",
                    line={"color": colour, "dash": dash},
                    name=f"{m} {F.model_label(model)}",
                )
            )
        limit = limits.get(f"max_{m}")
        if limit is not None:
            fig.add_hline(y=limit, line={"color": colour, "dash": "dash", "width": 1}, opacity=0.5)
    fig.update_yaxes(type="log", title_text="mm (log)")
    return F.layout(fig, "Accuracy over time: worst ISO 9283 figures over P1 … P9", height=380)


# --------------------------------------------------------------------------- pages


def _decimals(unit: str) -> int:
    return DECIMALS.get(unit, 4)


def _change_rows(drift: pd.DataFrame) -> list[dict[str, Any]]:
    rows = []
    for r in drift.itertuples(index=False):
        d = _decimals(str(r.unit))
        rows.append(
            {
                "parameter": r.parameter,
                "unit": r.unit,
                "pair": f"{r.from_campaign} → {r.to_campaign}",
                "before": fmt(r.before, d),
                "after": fmt(r.after, d),
                "delta": fmt(r.delta, d, signed=True),
                "sigma_c": fmt_std(r.sigma_c, d),
                "z": fmt(abs(r.z), 1) if math.isfinite(r.z) else "—",
                "significant": bool(r.significant),
                "tested": math.isfinite(r.z),
            }
        )
    # the flagged changes first, then by parameter and pair, as the table reads
    return sorted(rows, key=lambda row: not row["significant"])


def _accuracy_rows(acc: pd.DataFrame) -> list[dict[str, Any]]:
    return [
        {
            "campaign": r["campaign"],
            "date": r["date"][:10] if r["date"] else "—",
            "figures": [(fmt(r[f"{m}_nominal"]), fmt(r[f"{m}_calibrated"])) for m in METRICS],
            "verdict": r["verdict"],
        }
        for r in acc.to_dict("records")
    ]


def _created() -> str:
    return datetime.now(UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def render_history(
    serial: str, records: Sequence[H.CampaignRecord], limits: Mapping[str, float], index_href: str = "../index.html"
) -> tuple[str, pd.DataFrame, pd.DataFrame]:
    """The history page of robot ``serial`` over ``records`` (any order), its drift and accuracy tables."""
    ordered = H.order(records)
    series, drift, acc = H.series(ordered), H.changes(ordered), H.accuracy(ordered)
    decision = H.recalibration(drift, acc)
    held = sorted(set(series["parameter"]) - set(series[np.isfinite(series["std"].to_numpy(dtype=float))]["parameter"]))
    pfig, afig = parameter_figure(series, drift), accuracy_figure(acc, limits)
    html = str(
        render(
            "history.html.j2",
            serial=serial,
            created=_created(),
            plotlyjs=Markup(get_plotlyjs()),
            decision=decision,
            k=f"{H.THRESHOLD:g}",
            drift_k=f"{H.DRIFT_K:g}",
            scatter=f"{H.SCATTER:g}",
            band_k=H.BAND_K,
            campaigns=[(r.name, r.date.date().isoformat() if r.date else "—") for r in ordered],
            undated=[r.name for r in ordered if r.date is None],
            parameter_figure=figure(pfig, "parameter-figure") if pfig is not None else None,
            accuracy_figure=figure(afig, "accuracy-figure") if afig is not None else None,
            changes=_change_rows(drift),
            flagged=int(drift["significant"].sum()) if len(drift) else 0,
            tested=int(np.isfinite(drift["z"].to_numpy(dtype=float)).sum()) if len(drift) else 0,
            held=held,
            accuracy=_accuracy_rows(acc),
            metrics=METRICS,
            false_alarm=H.false_alarm_rate(len(set(series["parameter"]) - set(held))),
            per_pair=len(set(series["parameter"]) - set(held)),
            index_href=index_href,
        )
    )
    return html, drift, acc


def write_history(
    serial: str,
    campaigns: Sequence[Mapping[str, Any]],
    html_path: str | os.PathLike[str],
    drift_path: str | os.PathLike[str],
    accuracy_path: str | os.PathLike[str],
    *,
    stage: str = "history",
    params: Mapping[str, Any] | None = None,
) -> None:
    """Read robot ``serial``'s campaigns (:meth:`CampaignFiles.from_dict` mappings), write its
    page, its drift table (:data:`calib.history.CHANGE_UNITS`) and its accuracy table."""
    files = [CampaignFiles.from_dict(c) for c in campaigns]
    records = [campaign_record(f) for f in files]
    limits = acceptance_limits(files[-1].acceptance if files else None)
    html, drift, acc = render_history(
        serial, records, limits, index_href=os.path.relpath(INDEX, Path(html_path).parent)
    )
    inputs = [p for f in files for p in (f.parameters, *f.iso.values(), *f.sessions) if Path(p).is_file()]
    record = dict(params or {}) | {"serial": serial, "threshold": H.THRESHOLD}
    artifact.write_table(drift, drift_path, stage=stage, inputs=inputs, params=record, units=H.CHANGE_UNITS)
    artifact.write_table(acc, accuracy_path, stage=stage, inputs=inputs, params=record, units=H.ACCURACY_UNITS)
    with atomic_output(Path(html_path)) as tmp:
        tmp.write_text(html, encoding="utf-8")


def _href(target: str, index_dir: Path) -> str:
    return Path(os.path.relpath(target, index_dir)).as_posix()


def index_context(
    campaigns: Sequence[CampaignFiles],
    records: Mapping[str, H.CampaignRecord],
    robots: Mapping[str, tuple[str, str, str]],
    decisions: Mapping[str, H.Decision],
    index_dir: Path,
) -> dict[str, Any]:
    """What ``index.html.j2`` shows: a row per campaign (by date) and per robot.

    ``robots``: slug → (serial, page path, robot name); ``decisions``: slug → its verdict.
    """
    slug_of = {serial: slug for slug, (serial, _, _) in robots.items()}
    rows: list[dict[str, Any]] = []
    for f in campaigns:
        r = records[f.name]
        slug = slug_of.get(f.serial) if f.serial is not None else None
        rows.append(
            {
                "name": f.name,
                "robot": f.robot,
                "serial": f.serial or "—",
                "date": r.date.date().isoformat() if r.date else "—",
                "verdict": r.verdict,
                "report": _href(f.report, index_dir),
                "history": _href(robots[slug][1], index_dir) if slug is not None else None,
                "sort": (r.date is None, r.date or datetime.min, f.name),
            }
        )
    rows.sort(key=lambda row: row["sort"])
    robot_rows = []
    for slug, (serial, page, robot) in sorted(robots.items(), key=lambda kv: kv[1][0]):
        mine = [f.name for f in campaigns if f.serial == serial]
        d = decisions[slug]
        robot_rows.append(
            {
                "serial": serial,
                "robot": robot,
                "campaigns": len(mine),
                "status": d.status,
                "reason": d.reasons[0] if d.reasons else "",
                "page": _href(page, index_dir),
            }
        )
    return {"campaigns": rows, "robots": robot_rows}


def render_index(context: Mapping[str, Any]) -> str:
    """The fleet's index page."""
    return str(render("index.html.j2", created=_created(), **context))


def write_index(
    out_path: str | os.PathLike[str],
    campaigns: Sequence[Mapping[str, Any]],
    robots: Mapping[str, Mapping[str, str]],
) -> None:
    """Write ``reports/index.html``.

    Parameters
    ----------
    campaigns : every campaign (:meth:`CampaignFiles.from_dict` mappings).
    robots : slug → ``{"serial", "page", "drift", "accuracy", "robot"}``: each robot's page and
        the drift and accuracy tables its history wrote.
    """
    files = [CampaignFiles.from_dict(c) for c in campaigns]
    records = {f.name: campaign_record(f, with_parameters=False) for f in files}
    decisions = {
        slug: H.recalibration(artifact.read_table(r["drift"]), artifact.read_table(r["accuracy"]))
        for slug, r in robots.items()
    }
    info = {slug: (r["serial"], r["page"], r.get("robot", "")) for slug, r in robots.items()}
    context = index_context(files, records, info, decisions, Path(out_path).parent)
    with atomic_output(Path(out_path)) as tmp:
        tmp.write_text(render_index(context), encoding="utf-8")


def _stages() -> tuple[Any, Any]:
    # the workflow's log= behaviour (calib.stages): progress and a failure's traceback to the log
    from calib.runtime.stage_log import stage

    return stage("history")(write_history), stage("index")(write_index)


history_stage, index_stage = _stages()
