"""``reports/<campaign>/report.html``: one self-contained page that opens offline.

plotly.js is inlined once in the head; every figure is a ``<div>`` plus an inline script
that draws it. Nothing is fetched: no ``<script src>``, no ``<link>``, no web font, no
MathJax. Every name taken from the campaign is HTML-escaped.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from html import escape
from pathlib import Path

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.offline import get_plotlyjs

from calib.assess import iso_shots_world
from calib.campaign import LENGTH_TO_MM, pose_rows
from calib.identify.endeffector import MAX_CONDITION, OUTLIER_CHI2
from calib.identify.joints import POINTS as JOINT_POINTS
from calib.iso9283 import POINTS, p1_approach_clusters, vap_p1
from calib.params import END_EFFECTOR_GROUPS, GROUP_NAMES
from calib.report import CampaignResults, atomic_output, load_results
from calib.report import figures as F

#: fit-quality thresholds (issue #3): a short arc, an RMS far above its kind's, an outlier
MIN_ARC_DEG = 30.0
#: a short arc is a WARNING only if it carries at least this share of its joint point's
#: information; below, the covariance weighting already discounts it and it is only noted
#: (the ~22° arcs of D_i in the q_a sweeps)
SHORT_ARC_WEIGHT = 0.25
RMS_FACTOR = 3.0
MAX_CHI2 = 9.0
#: decimals shown per unit
DECIMALS = {"mm": 3, "deg": 4}
#: ISO table rows, in the paper's order
ISO_ROWS = ("APA", "APAx", "APAy", "APAz", "RP", "RPx", "RPy", "RPz", "RPA", "RPAx", "RPAy", "RPAz")
#: the paper's figures, for comparison
PAPER = {"APA": (5.770, 0.764), "RPA": (3.018, 0.489)}

CSS = """
:root{--fg:#1d2330;--muted:#6b7280;--line:#e3e6eb;--head:#f4f6f9;--accent:#1f5f99;--warn:#b00020}
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;color:var(--fg);
  margin:0 auto;max-width:1240px;padding:1.5rem 1.5rem 4rem;line-height:1.45;font-size:15px}
h1{font-size:1.65rem;margin:.2rem 0}
h2{font-size:1.25rem;border-bottom:2px solid var(--line);padding-bottom:.25rem;margin-top:2.4rem}
h3{font-size:1.05rem;margin:1.6rem 0 .4rem}
.sub{color:var(--muted);margin:0 0 1rem}
nav{background:var(--head);padding:.5rem .9rem;border-radius:6px;font-size:.9rem}
nav a{margin-right:1.1rem;color:var(--accent);text-decoration:none}
table{border-collapse:collapse;margin:.4rem 0 1.1rem;font-size:.86rem}
th,td{padding:.22rem .6rem;border-bottom:1px solid var(--line);text-align:left;vertical-align:top}
thead th{background:var(--head);font-weight:600;border-bottom:2px solid #cfd5dd}
th.num,td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr.group th{background:#e9f0f8;color:var(--accent);font-weight:600}
tr.group .group-method{color:var(--fg);font-weight:400}
tr.null td{color:var(--muted)}
tr.nominal td{color:var(--muted)}
td.code,span.code{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;font-size:.85rem}
.warn{color:var(--warn);font-weight:600}
.warn-note{color:var(--warn);max-width:60rem}
.fit-note{color:#8a6100}
.ok{color:#2e7d32}
.muted{color:var(--muted)}
.note{color:var(--muted);font-size:.85rem;max-width:60rem}
.summary{background:#f1f6fb;border-left:4px solid var(--accent);padding:.55rem 1rem;margin:.6rem 0 1rem;
  font-size:1rem}
.figure{margin:.4rem 0 1.2rem;border:1px solid var(--line);border-radius:6px;padding:.3rem}
.scroll{overflow-x:auto}
"""


# --------------------------------------------------------------------------- formatting


def _finite(v: object) -> bool:
    try:
        return math.isfinite(float(v))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def fmt(v: object, decimals: int = 3, signed: bool = False) -> str:
    """A number with fixed decimals, "—" for NaN/None."""
    if not _finite(v):
        return "—"
    return f"{float(v):+.{decimals}f}" if signed else f"{float(v):.{decimals}f}"  # type: ignore[arg-type]


def fmt_std(v: object, decimals: int) -> str:
    """A standard uncertainty: ``decimals`` places, or one significant digit if that shows 0."""
    if not _finite(v):
        return "—"
    x = float(v)  # type: ignore[arg-type]
    if x > 0 and round(x, decimals) == 0:
        return f"{x:.1g}"
    return f"{x:.{decimals}f}"


def fmt_diff(v: object, decimals: int = 3) -> str:
    """A signed difference; one that rounds to zero shows as "0.000" (no "−0.000")."""
    if _finite(v) and round(float(v), decimals) == 0:  # type: ignore[arg-type]
        return f"{0.0:.{decimals}f}"
    return fmt(v, decimals, signed=True)


def _groups_text(groups: Sequence[int]) -> str:
    """``[1, 2, 3, 4]`` -> "1–4", ``[1, 3]`` -> "1 and 3"."""
    g = sorted(groups)
    if len(g) > 2 and g == list(range(g[0], g[-1] + 1)):
        return f"{g[0]}–{g[-1]}"
    return ", ".join(map(str, g[:-1])) + (" and " if len(g) > 1 else "") + str(g[-1])


def _td(text: str, cls: str = "") -> str:
    return f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>"


def _num(v: object, decimals: int = 3) -> str:
    return _td(fmt(v, decimals), "num")


def _table(head: Sequence[tuple[str, bool]], rows: Iterable[str], cls: str = "") -> str:
    """``head``: (escaped label, numeric?) per column; ``rows``: ready ``<tr>…</tr>`` strings."""
    th = "".join(f'<th class="num">{h}</th>' if num else f"<th>{h}</th>" for h, num in head)
    attr = f' class="{cls}"' if cls else ""
    return f'<div class="scroll"><table{attr}><thead><tr>{th}</tr></thead><tbody>{"".join(rows)}</tbody></table></div>'


def _figure(fig: go.Figure, div_id: str) -> str:
    body = fig.to_html(full_html=False, include_plotlyjs=False, include_mathjax=False, div_id=div_id, config=F.CONFIG)
    return f'<div class="figure">{body}</div>'


# --------------------------------------------------------------------------- sections


def _times(df: pd.DataFrame, utc: bool = False) -> pd.Series:
    """The session's shot times (``time`` column, ISO 8601), unparsable and empty ones left out."""
    if "time" not in df.columns:
        return pd.Series([], dtype="datetime64[ns]")
    t = df["time"].astype(object)
    t = t[t.notna()].astype(str).str.strip()
    t = t[t != ""]
    try:
        parsed = pd.to_datetime(t, errors="coerce", format="ISO8601", utc=utc)
    except (ValueError, TypeError):  # mixed UTC offsets
        parsed = pd.to_datetime(t, errors="coerce", format="ISO8601", utc=True)
    return parsed.dropna()


def _session_times(res: CampaignResults) -> dict[str, pd.Series]:
    """Shot times per session; all in UTC as soon as one session's times carry an offset."""
    times = {k: _times(df) for k, df in res.sessions.items()}
    if any(getattr(t.dt, "tz", None) is not None for t in times.values() if len(t)):
        times = {k: _times(df, utc=True) for k, df in res.sessions.items()}
    return times


def _when(t: pd.Series) -> tuple[str, str]:
    if t.empty:
        return "—", "—"
    zone = " UTC" if getattr(t.dt, "tz", None) is not None else ""
    return (escape(t.min().strftime("%Y-%m-%d %H:%M:%S") + zone), escape(t.max().strftime("%Y-%m-%d %H:%M:%S") + zone))


#: how a session's tracker station reads in the report
STATION_WORDS = {
    "defines": "defines the world frame",
    "same": "same station",
    "registered": "registered",
    "assumed": "assumed unmoved",
}


def facts_section(res: CampaignResults) -> str:
    """The campaign's facts and its sessions (shots, poses, dates)."""
    cfg = res.config
    tracker = cfg.get("tracker", {}) or {}
    units = cfg.get("units", {}) or {}
    length = str(units.get("length", "mm"))
    session_times = _session_times(res)
    times = [t for t in session_times.values() if not t.empty]
    allt = pd.concat(times) if times else pd.Series([], dtype="datetime64[ns]")
    first, last = _when(allt)
    smr = cfg.get("smr_diameter")
    smr_text = f"{escape(str(smr))} {escape(length)}" if smr is not None else "—"
    if _finite(smr) and length != "mm" and length in LENGTH_TO_MM:
        smr_text += f" ({fmt(float(smr) * LENGTH_TO_MM[length], 3)} mm)"  # type: ignore[arg-type]
    n_shots = sum(len(df) for df in res.sessions.values())
    angle = escape(str(units.get("angle", "deg")))
    units_text = f"length {escape(length)}, angle {angle} (all tables below: mm and degrees)"
    facts = [
        ("Campaign", escape(res.name)),
        ("Robot", escape(str(cfg.get("robot", "")))),
        ("Laser tracker", " ".join(escape(str(tracker.get(k, ""))) for k in ("make", "model")).strip() or "—"),
        ("Tracker serial", escape(str(tracker.get("serial", ""))) or "—"),
        ("SMR diameter", smr_text),
        ("Units of the raw files", units_text),
        ("Nominal model", f'<span class="code">{escape(str(cfg.get("model", "")))}</span>'),
        ("Measured", f"{first} → {last}"),
        ("Sessions / shots", f"{len(res.sessions)} sessions, {n_shots} shots"),
        ("Campaign folder", f'<span class="code">{escape(str(res.root))}</span>'),
    ]
    rows = [f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in facts]
    out = [
        (
            f'<h2 id="campaign">Campaign</h2><div class="scroll"><table class="facts"><tbody>{"".join(rows)}'
            "</tbody></table></div>"
        )
    ]
    srows = []
    for key, df in res.sessions.items():
        kind = str(df["kind"].iloc[0]) if "kind" in df.columns and len(df) else key.split("/")[0]
        t0, t1 = _when(session_times[key])
        at_poses = pose_rows(df)  # reference shots (world nests, no robot pose) counted apart
        poses = at_poses["pose"].nunique() if "pose" in df.columns else 0
        targets = at_poses["target"].nunique() if "target" in df.columns else 0
        station = res.stations.get(key)
        status = STATION_WORDS.get(station.status, station.status) if station is not None else "—"
        moved = fmt(station.offset, 3) if station is not None and station.registered else "—"
        srows.append(
            f'<tr class="session-row">{_td(escape(key), "code")}{_td(escape(kind))}'
            f'<td class="num">{len(df)}</td><td class="num">{poses}</td><td class="num">{targets}</td>'
            f'<td class="num">{len(df) - len(at_poses)}</td>{_td(escape(status), "station")}'
            f'<td class="num">{moved}</td>{_td(t0)}{_td(t1)}</tr>'
        )
    out.append("<h3>Sessions</h3>")
    if srows:
        out.append(
            _table(
                [
                    ("Session", False),
                    ("Kind", False),
                    ("Shots", True),
                    ("Poses", True),
                    ("Targets", True),
                    ("Reference shots", True),
                    ("Tracker station", False),
                    ("Station moved by (mm)", True),
                    ("First shot", False),
                    ("Last shot", False),
                ],
                srows,
                "sessions",
            )
        )
        out.append(
            '<p class="note">Shots: every shot of the session; poses and targets: those of the shots at '
            "robot poses; reference shots: the world nests shot without a robot pose, which tie the "
            "session to the world frame. Tracker station: how the session was tied to the frame of "
            "world/nests — the same station (its reference shots agree with the nests where they were), "
            "registered (the tracker had moved; the session was carried back by its reference shots, and "
            "the registration's uncertainty is in every σ below), or assumed (no reference shots).</p>"
        )
        assumed = [k for k, st in res.stations.items() if st.status == "assumed"]
        if assumed:
            out.append(
                f'<p class="warn-note">{len(assumed)} session(s) have no reference shots '
                f"({escape(', '.join(assumed))}): for them the tracker was <b>assumed not to have moved</b> "
                "since world/nests. Nothing in the data checks that assumption.</p>"
            )
    else:
        out.append('<p class="muted">No ingested sessions were given.</p>')
    return "\n".join(out)


def _direct_values(res: CampaignResults) -> dict[str, tuple[float, float]]:
    """Parameter -> (value, σ) by direct measurement, for the rows the end-effector fit refined."""
    ee = res.endeffector.get("parameters")
    if ee is None or ee.empty or not {"direct", "direct_std"} <= set(ee.columns):
        return {}
    return {
        str(r.parameter): (float(r.direct), float(r.direct_std))
        for r in ee.itertuples(index=False)
        if _finite(r.direct)
    }


def _shared_method(methods: Sequence[str]) -> str | None:
    """The method a group's header shows: the one most of its rows share (None if no two do)."""
    counts: dict[str, int] = {}
    for m in methods:
        counts[m] = counts.get(m, 0) + 1
    best = max(counts, key=lambda m: counts[m])  # first of the most common, in table order
    return best if counts[best] > 1 or len(methods) == 1 else None


def _why_nominal(p: pd.DataFrame) -> str | None:
    """The sentence saying that groups 5 and 6 stay nominal, and why; None if any is identified."""
    eg = p[p["group"].isin(END_EFFECTOR_GROUPS)]
    if eg.empty or eg["std"].map(_finite).any():
        return None
    groups = " and ".join(f"{g} ({GROUP_NAMES.get(g, '')})" for g in sorted(eg["group"].astype(int).unique()))
    reasons = []
    for m in dict.fromkeys(eg["method"].astype(str)):
        reasons.append(m.removeprefix("nominal: ") if m.startswith("nominal: ") else m)
    return f"Groups {groups} stay at their nominal values: {'; '.join(reasons)}."


def parameters_section(res: CampaignResults) -> str:
    """The paper's Table 4: nominal, identified ± standard uncertainty, difference; by group.

    When the end-effector fit refined groups 1–4, their direct value ± u is shown beside the
    refined one (which the calibrated model uses). A method shared by most rows of a group is
    said once, in the group's header; a row shows its own only where it differs.
    """
    out = ['<h2 id="parameters">Identified parameters</h2>']
    p = res.parameters
    if p is None or p.empty:
        out.append('<p class="muted">No parameter table (model/parameters.parquet) was given.</p>')
        return "\n".join(out)
    direct = _direct_values(res)
    refined = bool(direct)
    why = _why_nominal(p)
    if why is not None:
        absent = "" if _has_endeffector_section(res) else " This report therefore has no end-effector section."
        out.append(f'<p class="summary params-nominal">{escape(why)}{absent}</p>')
    if refined:
        groups = sorted({int(g) for g in p.loc[p["parameter"].isin(direct), "group"]})
        out.append(
            '<p class="summary params-refined">Groups '
            f"{_groups_text(groups)}: the <b>Direct</b> column is the value by direct measurement "
            "(the world frame and the circle fits of the joint sweeps and link sessions); the <b>Calibrated</b> "
            "column is that value refined by the end-effector fit, which fits the tool SMR's shots with the direct "
            "values and their covariance as a prior. The calibrated model uses the refined value. Groups "
            f"{_groups_text(END_EFFECTOR_GROUPS)} have no direct measurement: their "
            "values come from the end-effector fit alone.</p>"
        )
        head = [
            ("Parameter", False),
            ("Unit", False),
            ("Nominal", True),
            ("Direct ± u", True),
            ("Calibrated ± u", True),
            ("Calibrated − nominal", True),
            ("Calibrated − direct", True),
            ("Method", False),
        ]
    else:
        head = [
            ("Parameter", False),
            ("Unit", False),
            ("Nominal", True),
            ("Identified ± u", True),
            ("Identified − nominal", True),
            ("Method", False),
        ]
    rows = []
    for group, g in p.groupby("group", sort=True):
        gi = int(group)
        label = GROUP_NAMES.get(gi, f"group {gi}")
        methods = [str(m) for m in g["method"]]
        shared = _shared_method(methods)
        header = f"Group {gi}: {escape(label)}"
        if shared is not None:
            rest = "" if all(m == shared for m in methods) else ", except where a row says otherwise"
            header += f'<span class="group-method"> — {escape(shared)}{rest}</span>'
        rows.append(f'<tr class="group"><th colspan="{len(head)}">{header}</th></tr>')
        for r, method in zip(g.itertuples(index=False), methods):
            unit = str(r.unit)
            dec = DECIMALS.get(unit, 4)
            identified = _finite(r.std)
            name = escape(str(r.parameter))
            if identified:
                ident = f"{fmt(r.identified, dec)} ± {fmt_std(r.std, dec)}"
                diff = fmt(float(r.identified) - float(r.nominal), dec, signed=True)
                cls = "param-row"
            else:
                ident = '<span class="muted">nominal</span>'
                diff = "—"
                cls = "param-row nominal"
            cells = [_td(name, "code"), _td(escape(unit)), _num(r.nominal, dec)]
            if refined:
                d = direct.get(str(r.parameter))
                cells.append(_td(f"{fmt(d[0], dec)} ± {fmt_std(d[1], dec)}" if d else "—", "num"))
                cells += [_td(ident, "num"), _td(diff, "num")]
                cells.append(_td(fmt_diff(float(r.identified) - d[0], dec) if d and identified else "—", "num"))
            else:
                cells += [_td(ident, "num"), _td(diff, "num")]
            cells.append(_td("" if method == shared else escape(method), "muted"))
            rows.append(f'<tr class="{cls}" id="param-{name}">{"".join(cells)}</tr>')
    out.append(_table(head, rows, "parameters"))
    out.append(
        '<p class="note">u is the standard uncertainty (1σ), propagated from the tracker shots through '
        "every fit and the world frame. Lengths in mm, angles in degrees. A parameter shown as nominal "
        "is not identified: its method says why.</p>"
    )
    return "\n".join(out)


def fit_quality(res: CampaignResults) -> pd.DataFrame:
    """One row per axis estimate with its weight and χ² in the combination and its warnings.

    Columns: session, joint, nest, frame, n_points, rms, arc_deg, radius, weight, chi2,
    warnings (list of str; empty when the fit looks fine), notes (list of str: a short arc
    that the combination down-weights, weight < :data:`SHORT_ARC_WEIGHT`).

    A short arc (< :data:`MIN_ARC_DEG`) is a warning when its weight is at least
    :data:`SHORT_ARC_WEIGHT` of its joint point's information, or unknown; otherwise a note.
    An RMS over :data:`RMS_FACTOR` × the median of its kind, or a χ² over :data:`MAX_CHI2`,
    is always a warning.
    """
    rows = []
    for key, t in res.axes_tables.items():
        for r in t.itertuples(index=False):
            rows.append(
                {
                    "kind": key.split("/")[0],
                    "session": str(r.session),
                    "joint": str(r.joint),
                    "nest": str(r.nest),
                    "frame": str(r.frame),
                    "n_points": int(r.n_points),
                    "rms": float(r.rms),
                    "arc_deg": float(r.arc_deg),
                    "radius": float(r.radius),
                }
            )
    df = pd.DataFrame(
        rows, columns=["kind", "session", "joint", "nest", "frame", "n_points", "rms", "arc_deg", "radius"]
    )
    est = [jp.estimates for jp in res.joints.values() if jp.estimates is not None and not jp.estimates.empty]
    if est and not df.empty:
        e = pd.concat(est, ignore_index=True)[["session", "joint", "nest", "frame", "weight", "chi2"]]
        e = e.astype({"session": str, "joint": str, "nest": str, "frame": str})
        df = df.merge(e, on=["session", "joint", "nest", "frame"], how="left")
    else:
        df["weight"] = np.nan
        df["chi2"] = np.nan
    median = df.groupby("kind")["rms"].transform("median") if not df.empty else pd.Series(dtype=float)
    warnings, notes = [], []
    for k, r in enumerate(df.itertuples(index=False)):
        w, n = [], []
        if r.arc_deg < MIN_ARC_DEG:
            if not _finite(r.weight):
                w.append(f"short arc ({r.arc_deg:.1f}° < {MIN_ARC_DEG:.0f}°)")
            elif r.weight >= SHORT_ARC_WEIGHT:
                w.append(
                    f"short arc ({r.arc_deg:.1f}° < {MIN_ARC_DEG:.0f}°) with weight {100 * r.weight:.1f} % "
                    f"≥ {100 * SHORT_ARC_WEIGHT:.0f} % of its joint point's information"
                )
            else:
                n.append(f"short arc, down-weighted (weight {100 * r.weight:.1f} %)")
        m = float(median.iloc[k])
        if m > 0 and r.rms > RMS_FACTOR * m:
            w.append(f"RMS {1000 * r.rms:.1f} µm > {RMS_FACTOR:.0f}× the median of its kind ({1000 * m:.1f} µm)")
        if _finite(r.chi2) and r.chi2 > MAX_CHI2:
            w.append(f"χ² {r.chi2:.1f} > {MAX_CHI2:.0f}: disagrees with the combined point")
        warnings.append(w)
        notes.append(n)
    df["warnings"] = warnings
    df["notes"] = notes
    return df.drop(columns="kind")


def fits_section(res: CampaignResults) -> str:
    """World-frame fits, every axis estimate with its quality, the combined joint points, residual plots."""
    out = ['<h2 id="fits">Fit quality</h2>']
    if res.world is not None:
        s = res.world.stats
        rows = [
            (
                '<tr class="world-row"><td>bottom plate: plane</td>'
                f'<td class="num">{int(s.get("plate_points", 0))}</td>'
                f"{_num(1000 * s.get('plate_rms', np.nan), 1)}<td>normal signed towards the guide SMR</td></tr>"
            ),
            (
                f'<tr class="world-row"><td>linear guide: line</td><td class="num">{int(s.get("guide_points", 0))}</td>'
                f"{_num(1000 * s.get('guide_rms', np.nan), 1)}<td>direction signed by increasing q1</td></tr>"
            ),
            (
                f'<tr class="world-row"><td>repeated shots (PW1–3, origin)</td>'
                f'<td class="num">{int(s.get("noise_dof", 0))} dof</td>{_num(1000 * s.get("shot_sigma", np.nan), 1)}'
                "<td>σ per coordinate, pooled</td></tr>"
            ),
        ]
        out.append("<h3>World frame (group 1)</h3>")
        out.append(_table([("Fit", False), ("Points", True), ("RMS (µm)", True), ("Note", False)], rows, "world"))
    q = fit_quality(res)
    if q.empty:
        out.append('<p class="muted">No circle fits (axes/*.parquet) were given.</p>')
    else:
        n_warn = int(sum(bool(w) for w in q["warnings"]))
        n_note = int(sum(bool(n) for n in q["notes"]))
        sessions = q["session"].nunique()
        flag = (
            f'<span class="warn">{n_warn} WARNING{"S" if n_warn != 1 else ""}</span>'
            if n_warn
            else '<span class="ok">no warnings</span>'
        )
        flag += f', <span class="fit-note">{n_note} note{"s" if n_note != 1 else ""}</span>' if n_note else ", no notes"
        out.append("<h3>Circle fits: one joint-axis estimate per nest</h3>")
        out.append(
            f'<p class="summary fit-summary">{len(q)} axis estimates from {sessions} sessions: {flag}. '
            f"A fit gets a WARNING when its arc is under {MIN_ARC_DEG:.0f}° and it carries at least "
            f"{100 * SHORT_ARC_WEIGHT:.0f} % of its joint point's information, its RMS is over "
            f"{RMS_FACTOR:.0f}× the median RMS of its kind (sweeps, link sessions), or its χ² against the "
            f"combined joint point is over {MAX_CHI2:.0f}. A short arc with a smaller weight only gets a "
            "note: the covariance weighting already discounts it (as the ~22° arcs of D_i in the q_a "
            "sweeps, where L_i4 turns little about D_i).</p>"
        )
        head = [
            ("Session", False),
            ("Joint", False),
            ("Nest", False),
            ("Frame", False),
            ("Points", True),
            ("RMS (µm)", True),
            ("Arc (°)", True),
            ("Radius (mm)", True),
            ("Weight (%)", True),
            ("χ²", True),
            ("Quality", False),
        ]
        rows = []
        for r in q.itertuples(index=False):
            frame = "Φ_L" if r.frame == "L" else escape(r.frame)
            parts = []
            if r.warnings:
                parts.append('<span class="warn">WARNING: ' + escape("; ".join(r.warnings)) + "</span>")
            if r.notes:
                parts.append('<span class="fit-note">note: ' + escape("; ".join(r.notes)) + "</span>")
            status = "; ".join(parts) if parts else '<span class="ok">ok</span>'
            cls = "fit-row warn-row" if r.warnings else "fit-row note-row" if r.notes else "fit-row"
            rows.append(
                f'<tr class="{cls}">{_td(escape(r.session), "code")}{_td(escape(r.joint))}'
                f'{_td(escape(r.nest), "code")}{_td(frame)}<td class="num">{r.n_points}</td>'
                f"{_num(1000 * r.rms, 1)}{_num(r.arc_deg, 1)}{_num(r.radius, 3)}"
                f"{_num(100 * r.weight if _finite(r.weight) else np.nan, 1)}{_num(r.chi2, 2)}"
                f"{_td(status)}</tr>"
            )
        out.append(_table(head, rows, "fits"))
        out.append(
            '<p class="note">Weight: the estimate\'s share of the information on its joint point when the '
            "estimates of one point are combined by their covariances; a short arc counts for little. "
            "Frame Φ_L: fitted in the tracker frame (sweeps); otherwise in the frame of the named "
            "link's three nests (link sessions).</p>"
        )
    if res.joints:
        out.append("<h3>Combined joint points at home (Φ_0, mechanism plane)</h3>")
        head = [
            ("Mechanism", False),
            ("Point", False),
            ("x_0 plane (mm)", True),
            ("y_0 (mm)", True),
            ("z_0 (mm)", True),
            ("u(y) (mm)", True),
            ("u(z) (mm)", True),
            ("Estimates", True),
        ]
        rows = []
        for m, jp in res.joints.items():
            sd = np.sqrt(np.diag(jp.cov)).reshape(5, 2)
            for k, p in enumerate(JOINT_POINTS):
                label = f"{p}{m[1:]}"
                n = int((jp.estimates["joint"] == label).sum()) if "joint" in jp.estimates else 0
                rows.append(
                    f'<tr class="joint-row">{_td(escape(m))}{_td(escape(label))}{_num(jp.x_plane, 3)}'
                    f'{_num(jp.yz[k, 0], 3)}{_num(jp.yz[k, 1], 3)}<td class="num">{fmt_std(sd[k, 0], 3)}'
                    f'</td><td class="num">{fmt_std(sd[k, 1], 3)}</td><td class="num">{n}</td></tr>'
                )
        out.append(_table(head, rows, "joints"))
    figs = []
    for k, (key, axes) in enumerate(res.axes.items()):
        r = axes.residuals
        if r is not None and not r.empty:
            figs.append(_figure(F.residual_figure(key, r), f"fig-residuals-{k}"))
    if figs:
        out.append("<h3>Circle-fit residuals per nest</h3>")
        out.append(
            '<p class="note">Radial: distance from the fitted circle in its plane; axial: distance from '
            "that plane. Click a legend entry to hide a nest, double-click to isolate it.</p>"
        )
        out.extend(figs)
    return "\n".join(out)


def _has_endeffector_section(res: CampaignResults) -> bool:
    """A campaign with tool/ sessions (or end-effector tables) gets the end-effector section."""
    return bool(res.endeffector) or any(k.startswith("tool/") for k in res.sessions)


def _g(v: object) -> str:
    """A number with 3 significant digits, "∞" for infinity, "—" for NaN/None."""
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x:.3g}" if math.isfinite(x) else "—"


def _held_parameter(note: str, parameters: pd.DataFrame | None) -> str | None:
    """The parameter a convention note holds: the group 5–6 row whose method starts with it."""
    if parameters is None or not note or "method" not in parameters.columns:
        return None
    hit = parameters[parameters["method"].astype(str).str.startswith(note)]
    return str(hit["parameter"].iloc[0]) if len(hit) else None


def tool_rms(residuals: pd.DataFrame) -> float:
    """RMS (mm) of the residual norms of the shots in the fit (outliers left out)."""
    keep = ~residuals["outlier"].astype(bool) if "outlier" in residuals.columns else np.ones(len(residuals), bool)
    r = residuals.loc[keep, "r"].to_numpy(dtype=float)
    return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def endeffector_section(res: CampaignResults) -> str:
    """Groups 5 and 6: the observable combinations, the identifiability, the tool fit's residuals.

    Empty (no section) for a campaign without tool/ sessions.
    """
    if not _has_endeffector_section(res):
        return ""
    out = ['<h2 id="endeffector">End-effector identification</h2>']
    ee = res.endeffector
    if not ee:
        out.append('<p class="muted">No end-effector tables (endeffector/*.parquet) were given.</p>')
        return "\n".join(out)
    resid = ee.get("residuals")
    ident = ee.get("identifiability")
    comb = ee.get("combinations")
    params = ee.get("parameters")

    facts = []
    if resid is not None and len(resid):
        outlier = resid["outlier"].astype(bool).to_numpy()
        sessions = list(dict.fromkeys(resid["session"].astype(str)))
        rms = tool_rms(resid)
        n_out = int(outlier.sum())
        facts.append(
            f"the tool SMR's shots of {escape(', '.join(sessions))}: {len(resid)} shots, "
            f"{n_out} outlier{'s' if n_out != 1 else ''} left out; RMS of the residuals "
            f'<span class="ee-rms">{fmt(1000 * rms, 1)} µm</span>'
        )
    if ident is not None and len(ident):
        after = ident[ident["problem"] == "after the convention"]
        if len(after):
            facts.append(
                f'condition number after the convention <span class="ee-condition">'
                f"{_g(after['condition'].iloc[0])}</span>"
            )
    refined = params is not None and "direct" in params.columns and params["direct"].map(_finite).any()
    lead = (
        "Groups 5 (tool and carriage) and 6 (the guide's backlash b_q1) fitted by forward kinematics with "
        "the backlash law to "
    )
    tail = (
        ". Groups 1–4 were fitted again with them, their direct values as a prior (see the parameter table)."
        if refined
        else ", groups 1–4 held at their direct values."
    )
    out.append(f'<p class="summary ee-summary">{lead}{"; ".join(facts) or "the tool sessions"}{tail}</p>')

    out.append("<h3>Observable combinations</h3>")
    if comb is None or comb.empty:
        out.append('<p class="muted">No combinations table (endeffector/combinations.parquet) was given.</p>')
    else:
        rows = []
        for r in comb.itertuples(index=False):
            dec = DECIMALS.get(str(r.unit), 4)
            rows.append(
                f'<tr class="comb-row">{_td(escape(str(r.combination)), "code")}{_td(escape(str(r.unit)))}'
                f'<td class="num">{fmt(r.value, dec)} ± {fmt_std(r.std, dec)}</td></tr>'
            )
        out.append(_table([("Combination", False), ("Unit", False), ("Value ± u", True)], rows, "combinations"))
        out.append(
            '<p class="note">What the tool SMR\'s shots determine, whatever the convention below: the '
            "individual parameters of the table above follow from these and the parameters the convention "
            "holds. u: standard uncertainty (1σ), the shots' noise and groups 1–4's uncertainty propagated "
            "through the fit.</p>"
        )

    out.append("<h3>Identifiability</h3>")
    if ident is None or ident.empty:
        out.append('<p class="muted">No identifiability table (endeffector/identifiability.parquet) was given.</p>')
    else:
        head = [
            ("#", True),
            ("Singular value", True),
            ("Relative", True),
            ("Status", False),
            ("Direction", False),
            ("Held by the convention", False),
        ]
        rows = []
        titles = {"all groups 5-6": "All of groups 5–6", "after the convention": "After the convention"}
        for problem, g in ident.groupby("problem", sort=False):
            n_null = int((g["status"] == "null").sum())
            title = titles.get(str(problem), str(problem))
            rows.append(
                f'<tr class="group"><th colspan="{len(head)}">{escape(title)} ({len(g)} parameters)'
                f'<span class="group-method"> — condition number {_g(g["condition"].iloc[0])}, '
                f"{n_null} null direction{'s' if n_null != 1 else ''}</span></th></tr>"
            )
            for r in g.itertuples(index=False):
                null = str(r.status) == "null"
                note = str(r.note) if isinstance(r.note, str) else ""
                held = _held_parameter(note, params)
                conv = ((f'<span class="code">{escape(held)}</span>: ' if held else "") + escape(note)) if note else ""
                status = f'<span class="muted">{escape(str(r.status))}</span>' if null else escape(str(r.status))
                rows.append(
                    f'<tr class="svd-row{" null" if null else ""}" data-problem="{escape(str(problem))}">'
                    f'<td class="num">{int(r.index)}</td><td class="num">{_g(r.singular_value)}</td>'
                    f'<td class="num">{_g(r.relative)}</td>{_td(status)}'
                    f"{_td(escape(str(r.direction)), 'code')}{_td(conv)}</tr>"
                )
        out.append(_table(head, rows, "identifiability"))
        out.append(
            '<p class="note">Singular values of the tool residuals\' Jacobian with its columns scaled to '
            "unit norm; relative: divided by the largest. A null direction is a combination of parameters "
            "the tool SMR cannot see: the convention fixes each by holding one parameter (its value in the "
            "parameter table, its reason in the last column). What is left must have a condition number "
            f"under {MAX_CONDITION:g}, or the fit stops.</p>"
        )

    out.append("<h3>Tool fit residuals</h3>")
    if resid is None or resid.empty:
        out.append('<p class="muted">No residuals table (endeffector/residuals.parquet) was given.</p>')
    else:
        out.append(_figure(F.tool_residual_figure(resid, tool_rms(resid)), "fig-ee-residuals"))
        bad = resid[resid["outlier"].astype(bool)].sort_values(["session", "line"], kind="stable")
        if bad.empty:
            out.append('<p class="ok ee-outliers">No outliers: every tool shot is in the fit.</p>')
        else:
            rows = [
                f'<tr class="outlier-row">{_td(escape(f"{r.session}.tracker.csv"), "code")}'
                f'<td class="num">{int(r.line)}</td><td class="num">{int(r.pose)}</td>{_num(r.r, 3)}'
                f"{_num(r.rx, 3)}{_num(r.ry, 3)}{_num(r.rz, 3)}</tr>"
                for r in bad.itertuples(index=False)
            ]
            out.append(
                f'<p class="ee-outliers"><span class="warn">{len(bad)} outlier{"s" if len(bad) != 1 else ""}'
                "</span> left out of the fit:</p>"
            )
            out.append(
                _table(
                    [
                        ("File", False),
                        ("Line", True),
                        ("Pose", True),
                        ("|r| (mm)", True),
                        ("r_x (mm)", True),
                        ("r_y (mm)", True),
                        ("r_z (mm)", True),
                    ],
                    rows,
                    "outliers",
                )
            )
        out.append(
            '<p class="note">Residual: measured − predicted position of the tool SMR in Φ_W. A shot is an '
            f"outlier, left out of the fit, when |r|²/σ² > {OUTLIER_CHI2:.1f} (χ², 3 degrees of freedom, "
            "p = 10⁻⁴) with σ the robust scale of a first fit; the RMS is over the shots in the fit.</p>"
        )
    return "\n".join(out)


def _factor(before: float, after: float) -> str:
    """ "12.3× better", "2.0× worse" or "unchanged" (within 5 %)."""
    if not (_finite(before) and _finite(after)) or before <= 0 or after <= 0:
        return "—"
    f = before / after
    if f >= 1.05:
        return f"{f:.1f}× better"
    if f <= 1 / 1.05:
        return f"{1 / f:.1f}× worse"
    return "unchanged"


def iso_shots(res: CampaignResults) -> dict[str, pd.DataFrame]:
    """Model -> its ISO sessions' shots in Φ_W (models with ingested ISO sessions, given a world frame)."""
    shots: dict[str, pd.DataFrame] = {}
    if res.world is not None:
        for model in res.iso_models():
            sessions = res.iso_sessions(model)
            if sessions:
                shots[model] = iso_shots_world(res.world, sessions)
    return shots


def iso_vap(shots: Mapping[str, pd.DataFrame]) -> dict[str, float]:
    """Model -> vAP at P1 (mm, :func:`calib.iso9283.vap_p1`); NaN when it cannot be computed.

    The ``iso/<model>.parquet`` columns are fixed, so vAP is computed here from the ingested
    ISO sessions carried into the world frame.
    """
    out = {}
    for model, df in shots.items():
        try:
            out[model] = vap_p1(df)
        except (ValueError, KeyError):
            out[model] = float("nan")
    return out


def _backlash_text(b_q1: float | None) -> str:
    """What the after-calibration ISO program does about the guide's backlash."""
    if b_q1 is None or not _finite(b_q1):
        return ""
    if b_q1 > 0:
        return (
            f" The after-calibration ISO program is compensated for the guide's backlash (calibrated "
            f"b_q1 = {fmt(b_q1, 3)} mm): each q1 command overshoots by b_q1/2 in the direction of its move."
        )
    return " The after-calibration ISO program has no backlash compensation: the calibrated model's b_q1 is 0."


def _summary_line(
    iso: Mapping[str, pd.DataFrame], vap: Mapping[str, float] | None = None, b_q1: float | None = None
) -> str:
    """The before → after line; ``b_q1``: the calibrated model's backlash (mm), None if unknown."""
    vap = vap or {}
    backlash = _backlash_text(b_q1) if "calibrated" in iso else ""

    def mx(df: pd.DataFrame, col: str) -> float:
        v = df[col].to_numpy(dtype=float)
        return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")

    if "nominal" in iso and "calibrated" in iso:
        parts = []
        for metric in ("APA", "RPA", "RP"):
            b, a = mx(iso["nominal"], metric), mx(iso["calibrated"], metric)
            factor = _factor(b, a)
            parts.append(f'<span class="iso-{metric.lower()}">max {metric} {fmt(b)} mm → {fmt(a)} mm ({factor})</span>')
        b, a = vap.get("nominal", float("nan")), vap.get("calibrated", float("nan"))
        parts.append(f'<span class="iso-vap">vAP at P1 {fmt(b)} mm → {fmt(a)} mm ({_factor(b, a)})</span>')
        paper = ", ".join(f"max {m} {b:.3f} → {a:.3f} mm" for m, (b, a) in PAPER.items())
        return (
            f'<p class="summary iso-summary">Before → after calibration: {"; ".join(parts)}.'
            f'<span class="iso-backlash">{escape(backlash)}</span></p>'
            f'<p class="note">The paper reports {paper}. Its "before" figures depend on geometry it does not '
            "give (see the project's docs): compare the after-calibration figures.</p>"
        )
    parts = []
    for model, df in iso.items():
        parts.append(
            f"{escape(F.model_label(model))}: max APA {fmt(mx(df, 'APA'))} mm, "
            f"max RPA {fmt(mx(df, 'RPA'))} mm, max RP {fmt(mx(df, 'RP'))} mm, "
            f"vAP at P1 {fmt(vap.get(model, float('nan')))} mm"
        )
    missing = [m for m in ("nominal", "calibrated") if m not in iso]
    note = f" (no {' and no '.join(missing)} ISO assessment, so no improvement factor)" if missing else ""
    return (
        f'<p class="summary iso-summary">{"; ".join(parts)}{escape(note)}.'
        f'<span class="iso-backlash">{escape(backlash)}</span></p>'
    )


def _iso_table(model: str, df: pd.DataFrame, vap: float = float("nan")) -> str:
    t = df.set_index("point").reindex(list(POINTS))
    head = [("mm", False), *[(p, True) for p in POINTS]]
    rows = [
        '<tr class="iso-n"><th>n (shots)</th>'
        + "".join(f'<td class="num">{int(v) if _finite(v) else "—"}</td>' for v in t["n"])
        + "</tr>"
    ]
    for metric in ISO_ROWS:
        cls = "iso-row" + (" main" if metric in ("APA", "RP", "RPA") else "")
        label = f"<b>{metric}</b>" if metric in ("APA", "RP", "RPA") else metric
        rows.append(
            f'<tr class="{cls}" data-metric="{metric}"><th>{label}</th>'
            + "".join(_num(v, 3) for v in t[metric])
            + "</tr>"
        )
    rows.append(
        '<tr class="iso-row iso-vap" data-metric="vAP"><th>vAP at P1</th>'
        + _num(vap, 3)
        + "".join(_num(np.nan) for _ in POINTS[1:])
        + "</tr>"
    )
    return _table(head, rows, f"iso iso-{escape(model)}")


def iso_section(res: CampaignResults) -> str:
    """The ISO 9283 tables (paper Tables 1, 2, 5), the summary, and the ISO plots."""
    out = ['<h2 id="iso">ISO 9283 pose accuracy and repeatability</h2>']
    iso = {m: res.iso[m] for m in res.iso_models() if m in res.iso}
    if not iso:
        out.append('<p class="muted">No ISO assessment (iso/*.parquet) was given.</p>')
    shots = iso_shots(res)
    vap = iso_vap(shots)
    if iso:
        b_q1 = float(res.calibrated["b_q1"]) if res.calibrated is not None else None
        out.append(_summary_line(iso, vap, b_q1))
        for model, df in iso.items():
            sessions = sorted(res.iso_sessions(model))
            src = f" — sessions {', '.join(escape(s) for s in sessions)}" if sessions else ""
            out.append(f"<h3>{escape(F.model_label(model).capitalize())}{src}</h3>")
            out.append(_iso_table(model, df, vap.get(model, float("nan"))))
        out.append(
            '<p class="note">APA: distance of the barycentre from the commanded point; RP: repeatability '
            "(mean + 3 std of the distances to the barycentre); RPA: relative accuracy of the step from "
            "P1 (none for P1 itself); vAP at P1: multidirectional pose accuracy variation, the largest "
            "distance between the barycentres of P1's shots grouped by the point they were approached "
            "from. Per-axis columns use the absolute coordinate differences.</p>"
        )
        out.append(_figure(F.iso_bars_figure(iso), "fig-iso-bars"))

    for k, (model, df) in enumerate(shots.items()):
        try:
            clusters = p1_approach_clusters(df)
        except ValueError:
            continue
        if len(clusters):
            if k == 0:
                out.append("<h3>P1 by approach direction</h3>")
            out.append(_figure(F.p1_cluster_figure(model, clusters), f"fig-p1-{k}"))
    if shots:
        commanded = None
        bary = {}
        for model, df in shots.items():
            g = df.groupby("point")
            if commanded is None and {"cmd_x", "cmd_y", "cmd_z"} <= set(df.columns):
                commanded = g[["cmd_x", "cmd_y", "cmd_z"]].first().reindex(list(POINTS)).to_numpy(dtype=float)
            bary[model] = g[["x", "y", "z"]].mean().reindex(list(POINTS)).to_numpy(dtype=float)
        if commanded is not None and np.isfinite(commanded).all():
            out.append("<h3>Commanded box and measured barycentres</h3>")
            out.append(_figure(F.iso_box_figure(commanded, bary), "fig-iso-box"))
    return "\n".join(out)


def rejected_shots(res: CampaignResults) -> pd.DataFrame:
    """Every shot a fit left out: the direct method's and the end-effector fit's, one table.

    Columns: file, line, pose, target, fit, residual (mm), threshold (mm, NaN where not given).
    """
    parts = []
    if res.outliers is not None and len(res.outliers):
        o = res.outliers
        parts.append(
            pd.DataFrame(
                {
                    "file": o["session"].astype(str) + ".tracker.csv",
                    "line": o["line"],
                    "pose": o["pose"],
                    "target": o["target"],
                    "fit": o["fit"],
                    "residual": o["residual"],
                    "threshold": o["threshold"],
                }
            )
        )
    refs = [(key, line, target, d) for key, st in res.stations.items() for line, target, d in st.rejected]
    if refs:
        parts.append(
            pd.DataFrame(
                {
                    "file": [f"{k}.tracker.csv" for k, *_ in refs],
                    "line": [r[1] for r in refs],
                    "pose": -1,
                    "target": [r[2] for r in refs],
                    "fit": "reference shots",
                    "residual": [r[3] for r in refs],
                    "threshold": float("nan"),
                }
            )
        )
    r = res.endeffector.get("residuals")
    if r is not None and len(r) and "outlier" in r.columns:
        bad = r[r["outlier"].astype(bool)]
        if len(bad):
            target = str((res.config.get("targets") or {}).get("tool", "tool SMR"))
            parts.append(
                pd.DataFrame(
                    {
                        "file": bad["session"].astype(str) + ".tracker.csv",
                        "line": bad["line"],
                        "pose": bad["pose"],
                        "target": target,
                        "fit": "end-effector fit",
                        "residual": bad["r"],
                        "threshold": float("nan"),
                    }
                )
            )
    if not parts:
        return pd.DataFrame(columns=["file", "line", "pose", "target", "fit", "residual", "threshold"])
    return pd.concat(parts, ignore_index=True).sort_values(["file", "line"], kind="stable", ignore_index=True)


def outliers_section(res: CampaignResults) -> str:
    """The shots left out as gross errors, each named by file and line."""
    if res.outliers is None and not res.endeffector:
        return ""
    table = rejected_shots(res)
    out = ['<h2 id="outliers">Rejected shots</h2>']
    if table.empty:
        out.append('<p class="ok">No shot was left out: every fit kept all of its shots.</p>')
        return "\n".join(out)
    out.append(
        f"<p>{len(table)} shot(s) were left out as gross errors (a beam break, a wrong target): each lay far "
        "beyond the noise of its fit, which was then repeated without it. The file and line say where to look."
        "</p>"
    )
    rows = []
    for r in table.itertuples(index=False):
        pose = "" if int(r.pose) < 0 else str(int(r.pose))
        rows.append(
            f'<tr>{_td(escape(str(r.file)), "code")}<td class="num">{int(r.line)}</td>'
            f'<td class="num">{pose}</td>{_td(escape(str(r.target)))}{_td(escape(str(r.fit)))}'
            f"{_num(r.residual, 3)}{_num(r.threshold, 3)}</tr>"
        )
    out.append(
        _table(
            [
                ("File", False),
                ("Line", True),
                ("Pose", True),
                ("Target", False),
                ("Fit", False),
                ("Residual (mm)", True),
                ("Threshold (mm)", True),
            ],
            rows,
            "outliers",
        )
    )
    return "\n".join(out)


def render_report(res: CampaignResults) -> str:
    """The whole page."""
    created = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    rejected = outliers_section(res)
    sections = [
        facts_section(res),
        parameters_section(res),
        fits_section(res),
        rejected,
        endeffector_section(res),
        iso_section(res),
    ]
    links = [("campaign", "Campaign"), ("parameters", "Parameters"), ("fits", "Fit quality")]
    if rejected:
        links.append(("outliers", "Rejected shots"))
    if _has_endeffector_section(res):
        links.append(("endeffector", "End-effector"))
    links.append(("iso", "ISO 9283"))
    nav = "".join(f'<a href="#{a}">{t}</a>' for a, t in links)
    model = ""
    if res.calibrated is not None:
        model = f' Calibrated model: <span class="code">{escape(Path(res.calibrated.source).name)}</span>.'
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{escape(res.name)}: MedRUE calibration report</title>
<style>{CSS}</style>
<script>window.PlotlyConfig = {{MathJaxConfig: 'local'}};</script>
<script>{get_plotlyjs()}</script>
</head>
<body>
<h1>Calibration report: {escape(res.name)}</h1>
<p class="sub">{escape(str(res.config.get("robot", "")))} kinematic calibration by direct measurement with a laser
tracker. Generated {created}.{model}</p>
<nav>{nav}</nav>
{chr(10).join(s for s in sections if s)}
<p class="note">Units: lengths in mm and angles in degrees throughout (fit residuals and cluster spreads
in µm); coordinates in the world frame Φ_W unless a table says otherwise.</p>
</body>
</html>
"""


def write_report(out_path: Path, campaign_dir: Path, inputs: Mapping[str, Sequence[Path]]) -> None:
    """Write ``report.html`` for a campaign from its results artifacts (atomically).

    Parameters
    ----------
    out_path : the HTML file to write (``reports/<campaign>/report.html``).
    campaign_dir : the campaign folder (for campaign.yaml).
    inputs : artifact kind -> paths (see :mod:`calib.report`).
    """
    text = render_report(load_results(Path(campaign_dir), inputs))
    with atomic_output(Path(out_path)) as tmp:
        tmp.write_text(text, encoding="utf-8")
