"""``reports/<campaign>/report.html``: one self-contained page that opens offline.

The markup is in jinja2 templates (``calib/report/templates``: ``report.html.j2``, one
template per section, ``macros.html.j2``, ``report.css``); this module computes what they
show as plain data (numbers formatted as text, table rows as dicts and tuples), one
``*_data`` function per section. The templates are autoescaped: every name taken from the
campaign is shown as text. Only plotly's figures (a ``<div>`` plus the inline script that
draws it) and plotly.js itself are passed as HTML, marked with :class:`markupsafe.Markup`.

plotly.js is inlined once in the head. Nothing is fetched: no ``<script src>``, no
``<link>``, no web font, no MathJax.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup
from plotly.offline import get_plotlyjs

from calib import artifact
from calib.acceptance import METRICS, Verdict, acceptance_limits, verdict, worst
from calib.assess import iso_shots_world
from calib.campaign import LENGTH_TO_MM, iso_settings, key_folder, pose_rows
from calib.conditions import Conditions
from calib.conditions import combine as combine_conditions
from calib.identify.endeffector import COV_NAMES, MAX_CONDITION, OUTLIER_CHI2
from calib.identify.joints import POINTS as JOINT_POINTS
from calib.iso9283 import POINTS, p1_approach_clusters, vap_p1
from calib.params import END_EFFECTOR_GROUPS, GROUP_NAMES
from calib.report import CampaignResults, atomic_output, load_results
from calib.report import figures as F
from calib.uncertainty import parameter_covariance, uncertainty_map

#: The fit-quality table's warning thresholds (issue #3). They only draw the reader's eye to
#: a fit, and are stricter than the workflow's stopping limits of the same quantities
#: (config/config.yaml: a circle on an arc under ``min_arc_deg`` = 20° is an error; a joint
#: estimate with χ² over ``max_chi2`` = 40 stops the run): an arc of 20–30° or a χ² of 9–40
#: passes the workflow and is flagged here.
WARN_ARC_DEG = 30.0
#: χ² of an estimate against its combined joint point (2 dof): p ≈ 0.011 above 9
WARN_CHI2 = 9.0
#: a short arc is a WARNING only if it carries at least this share of its joint point's
#: information; below, the covariance weighting already discounts it and it is only noted
#: (the ~22° arcs of D_i in the q_a sweeps)
SHORT_ARC_WEIGHT = 0.25
#: an RMS this many times the median RMS of its kind (sweeps, link sessions) is a WARNING
RMS_FACTOR = 3.0
#: decimals shown per unit
DECIMALS = {"mm": 3, "deg": 4}
#: ISO table rows, in the paper's order; the bold ones
ISO_ROWS = ("APA", "APAx", "APAy", "APAz", "RP", "RPx", "RPy", "RPz", "RPA", "RPAx", "RPAy", "RPAz")
ISO_MAIN = ("APA", "RP", "RPA")
#: the paper's figures, for comparison
PAPER = {"APA": (5.770, 0.764), "RPA": (3.018, 0.489)}
#: the page's sections in order, by anchor (the templates' ``id``), and their nav titles; a
#: section whose data is None (no rejected shots given, no tool/ session) is left out
NAV = (
    ("summary", "Summary"),
    ("method", "Method"),
    ("campaign", "Campaign"),
    ("parameters", "Parameters"),
    ("fits", "Fit quality"),
    ("outliers", "Rejected shots"),
    ("endeffector", "End-effector"),
    ("iso", "ISO 9283"),
    ("uncertainty", "Uncertainty map"),
)
#: the uncertainty map: the grid over the ISO box (x, y, z points), and the volume around it
#: (× the box's half sizes) that stands for the working volume the validation does not visit
UNCERTAINTY_GRID = (9, 5, 5)
UNCERTAINTY_VOLUME_SCALE = 2.0
#: the coverage factor of the expanded uncertainties U = k·u shown beside u
COVERAGE_K = 2
#: hex digits of the report ID (a SHA-256 prefix: 48 bits, no collision between one lab's reports)
REPORT_ID_DIGITS = 12
#: how a session's tracker station reads in the report
STATION_WORDS = {
    "defines": "defines the world frame",
    "same": "same station",
    "registered": "registered",
    "assumed": "assumed unmoved",
}

TEMPLATES = Environment(
    loader=PackageLoader("calib.report", "templates"),
    autoescape=True,
    undefined=StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
    keep_trailing_newline=True,
)


def render(template: str, **context: Any) -> Markup:
    """One template of ``calib/report/templates``, rendered (autoescaped) with ``context``."""
    return Markup(TEMPLATES.get_template(template).render(**context))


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


def _g(v: object) -> str:
    """A number with 3 significant digits, "∞" for infinity, "—" for NaN/None."""
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x:.3g}" if math.isfinite(x) else "—"


def _groups_text(groups: Sequence[int]) -> str:
    """``[1, 2, 3, 4]`` -> "1–4", ``[1, 3]`` -> "1 and 3"."""
    g = sorted(groups)
    if len(g) > 2 and g == list(range(g[0], g[-1] + 1)):
        return f"{g[0]}–{g[-1]}"
    return ", ".join(map(str, g[:-1])) + (" and " if len(g) > 1 else "") + str(g[-1])


def _figure(fig: go.Figure, div_id: str) -> Markup:
    """A figure's ``<div>`` and drawing script (plotly.js itself is in the page's head)."""
    return Markup(
        fig.to_html(full_html=False, include_plotlyjs=False, include_mathjax=False, div_id=div_id, config=F.CONFIG)
    )


# --------------------------------------------------------------------------- certificate


def artifact_paths(inputs: Mapping[str, Sequence[Path]]) -> list[Path]:
    """Every file the report was given (``inputs`` of :func:`write_report`), once each, sorted."""
    return sorted({Path(p) for paths in inputs.values() for p in paths or ()})


def provenance_records(paths: Iterable[Path]) -> tuple[list[dict[str, Any]], list[Path]]:
    """The provenance records of the Parquet artifacts among ``paths``, and the Parquet
    artifacts that have none (written by a test or a tool, not by the workflow).

    Text artifacts (the calibrated model's YAML, the controller program) carry their
    provenance in a comment header and are left out: their inputs are the Parquet artifacts'.
    """
    records, missing = [], []
    for p in paths:
        if p.suffix != ".parquet":
            continue
        try:
            records.append(artifact.read_provenance(p))
        except artifact.ArtifactError:
            missing.append(p)
    return records, missing


def _as_path(name: str) -> Path:
    """A provenance ``inputs`` name as a path: relative names are relative to the working
    directory of the run that wrote it (the project root, as for the report's own run)."""
    path = Path(name)
    return path if path.is_absolute() else Path.cwd() / path


def campaign_inputs(records: Iterable[Mapping[str, Any]], root: Path) -> list[tuple[str, str]]:
    """The raw campaign files that went into the results: ``(path relative to the campaign
    folder, SHA-256)`` of every provenance input under ``root`` (campaign.yaml, the nominal
    model, the tracker exports and controller logs), sorted. A file recorded with two
    checksums (changed between two stages' runs) is listed twice."""
    top = Path(os.path.abspath(root))
    found = set()
    for record in records:
        for name, sha in (record.get("inputs") or {}).items():
            path = Path(os.path.abspath(_as_path(str(name))))
            if path.is_relative_to(top):
                found.add((path.relative_to(top).as_posix(), str(sha)))
    return sorted(found)


def report_id(files: Iterable[tuple[str, str]], records: Iterable[Mapping[str, Any]], code_version: str) -> str:
    """The report's ID: the first :data:`REPORT_ID_DIGITS` hex digits of a SHA-256 over the
    sorted SHA-256s of the raw input files, every artifact's stage settings (``params``) and
    code version, and the report's own code version.

    Two reports have the same ID when they rest on the same measurement files, processed by
    the same code with the same settings; a re-run of a stage (a new ``created`` time, a new
    checksum of an intermediate artifact) does not change it.
    """
    recs = list(records)
    digest = hashlib.sha256()
    payload = {
        "inputs": sorted({sha for _, sha in files}),
        "params": sorted({json.dumps(r.get("params", {}), sort_keys=True) for r in recs}),
        "code": sorted({str(r.get("code_version", "")) for r in recs} | {code_version}),
    }
    digest.update(json.dumps(payload, sort_keys=True).encode())
    return digest.hexdigest()[:REPORT_ID_DIGITS]


def certificate_data(res: CampaignResults, paths: Sequence[Path]) -> dict[str, Any]:
    """The report's ID, its code version, the raw input files with their SHA-256, and what
    weakens them (artifacts without provenance, several code versions, uncommitted code)."""
    records, missing = provenance_records(paths)
    files = campaign_inputs(records, res.root)
    code = artifact.code_version()
    versions = sorted({str(r.get("code_version", "")) for r in records} - {code})
    warnings = []
    if missing:
        warnings.append(
            f"{len(missing)} of {len(records) + len(missing)} results tables carry no provenance: "
            "their input files are not listed and not in the report ID"
        )
    if versions:
        warnings.append(f"the results were written by other code versions ({', '.join(versions)}) than this report")
    if any(v.endswith("-dirty") for v in [code, *versions]):
        warnings.append("code with uncommitted changes (a code version ending in -dirty): it cannot be rebuilt exactly")
    changed = sorted({f for f, _ in files if sum(g == f for g, _ in files) > 1})
    if changed:
        warnings.append(f"input files changed between stages (two checksums): {', '.join(changed)}")
    return {
        "id": report_id(files, records, code),
        "conditions": conditions_text(records),
        "code_version": code,
        "other_versions": versions,
        "files": [{"path": f, "sha256": sha} for f, sha in files],
        "warnings": warnings,
    }


def conditions_text(records: Iterable[Mapping[str, Any]]) -> str | None:
    """The air's temperature, pressure and humidity over the sessions, from the tracker
    exports' headers as the ingest stage recorded them (``params.conditions``):
    ``"20.0 °C, 1013 hPa, 45 % RH"``, a range where sessions differ; None if no export gives any."""
    found = [
        Conditions.from_dict(r["params"]["conditions"])
        for r in records
        if r.get("stage") == "ingest" and isinstance((r.get("params") or {}).get("conditions"), dict)
    ]
    ranges = combine_conditions(found)
    parts = []
    for key, unit, digits in (("temperature_C", "°C", 1), ("pressure_hPa", "hPa", 0), ("humidity_pct", "% RH", 0)):
        r = ranges[key]
        if r is not None:
            lo, hi = (f"{v:.{digits}f}" for v in r)
            parts.append(f"{lo} {unit}" if lo == hi else f"{lo}–{hi} {unit}")
    return ", ".join(parts) or None


# --------------------------------------------------------------------------- summary


def _limit_text(value: float) -> str:
    return f"{value:.3f}".rstrip("0").rstrip(".") if value >= 0.001 else f"{value:g}"


def verdict_text(v: Verdict) -> str:
    """The verdict in one sentence."""
    if v.status == "PASS":
        return "every after-calibration ISO 9283 figure is within its acceptance limit"
    over = [c for c in v.checks if c.ok is False]
    if over:
        return "; ".join(f"max {c.metric} {fmt(c.value)} mm is over its limit {_limit_text(c.limit)} mm" for c in over)
    if not v.checks:
        return "the after-calibration ISO 9283 run is still to be measured"
    return "not measured: " + ", ".join(c.metric for c in v.checks if c.ok is None)


def summary_figures(iso: Mapping[str, pd.DataFrame], v: Verdict, limits: Mapping[str, float]) -> list[dict[str, str]]:
    """One large figure per metric: before and after (mm, "—" if not assessed), the limit, ok."""
    before = worst(iso["nominal"]) if "nominal" in iso else {}
    after = worst(iso["calibrated"]) if "calibrated" in iso else {}
    checks = {c.metric: c for c in v.checks}
    out = []
    for metric in METRICS:
        b, a = before.get(metric, float("nan")), after.get(metric, float("nan"))
        c = checks.get(metric)
        state = "pending" if c is None or c.ok is None else ("ok" if c.ok else "over")
        out.append(
            {
                "metric": metric,
                "before": fmt(b),
                "after": fmt(a) if "calibrated" in iso else "to be measured",
                "factor": _factor(b, a),
                "limit": _limit_text(limits[f"max_{metric}"]),
                "state": state,
            }
        )
    return out


def summary_warnings(
    res: CampaignResults, sections: Mapping[str, Any], v: Verdict, certificate: Mapping[str, Any]
) -> list[str]:
    """Everything the report flags, one line each, for the summary."""
    out = []
    if v.status == "PENDING" and not v.checks:
        out.append("no after-calibration ISO 9283 run (iso/calibrated/): the verdict is pending")
    if "nominal" not in res.iso:
        out.append("no before-calibration ISO 9283 run (iso/nominal/): no improvement factor")
    circles = (sections.get("fits") or {}).get("circles")
    if circles and circles["n_warnings"]:
        n = circles["n_warnings"]
        out.append(f"{n} circle fit{'s' if n != 1 else ''} flagged WARNING (Fit quality)")
    assumed = (sections.get("campaign") or {}).get("assumed") or []
    if assumed:
        out.append(
            f"{len(assumed)} session{'s' if len(assumed) != 1 else ''} without reference shots, the tracker "
            f"assumed unmoved: {', '.join(assumed)}"
        )
    rejected = sections.get("outliers")
    if rejected:
        n = len(rejected)
        out.append(f"{n} shot{'s' if n != 1 else ''} rejected as outlier{'s' if n != 1 else ''} (Rejected shots)")
    params = sections.get("parameters") or {}
    if not params.get("given"):
        out.append("no parameter table: the identified parameters are not shown")
    elif params.get("why_nominal"):
        out.append(params["why_nominal"])
    return out + list(certificate["warnings"])


def _tracker_text(cfg: Mapping[str, Any]) -> str:
    tracker = cfg.get("tracker") or {}
    name = " ".join(str(tracker.get(k) or "") for k in ("make", "model")).split()
    serial = str(tracker.get("serial") or "")
    return (" ".join(name) or "—") + (f", serial {serial}" if serial else "")


def summary_data(res: CampaignResults, sections: Mapping[str, Any], certificate: Mapping[str, Any]) -> dict[str, Any]:
    """What ``summary.html.j2`` shows: who, what and when, before → after, the verdict, the
    counts, the warnings, the report ID."""
    cfg = res.config
    iso = {m: res.iso[m] for m in res.iso_models() if m in res.iso}
    limits = acceptance_limits(cfg.get("acceptance"))
    v = verdict(iso.get("calibrated"), limits)
    given = {k for k in (cfg.get("acceptance") or {})}
    times = [t for t in _session_times(res).values() if not t.empty]
    first, last = _when(pd.concat(times) if times else pd.Series([], dtype="datetime64[ns]"))
    facts = [
        ("Robot", str(cfg.get("robot", "")) or "—"),
        ("Robot serial", str(cfg.get("robot_serial") or "—")),
        ("Campaign", res.name),
        ("Measured", f"{first} → {last}" if times else "—"),
        ("Laser tracker", _tracker_text(cfg)),
        *([("Air (tracker)", certificate["conditions"])] if certificate.get("conditions") else []),
        ("Report ID", certificate["id"]),
        ("Code version", certificate["code_version"]),
    ]
    return {
        "title": " ".join(
            [str(cfg.get("robot") or "Robot"), *([str(cfg["robot_serial"])] if cfg.get("robot_serial") else [])]
        )
        + f": calibration summary, campaign {res.name}",
        "facts": facts,
        "status": v.status,
        "verdict": verdict_text(v),
        "figures": summary_figures(iso, v, limits),
        "limits_from": "campaign.yaml"
        if given == {f"max_{m}" for m in METRICS}
        else ("campaign.yaml and the defaults" if given else "the defaults"),
        "counts": [
            (sum(len(df) for df in res.sessions.values()), "shot", "shots"),
            (len(res.sessions), "session", "sessions"),
            (len(sections.get("outliers") or []), "rejected outlier", "rejected outliers"),
        ],
        "warnings": summary_warnings(res, sections, v, certificate),
    }


def method_data(res: CampaignResults, certificate: Mapping[str, Any]) -> dict[str, Any]:
    """What ``method.html.j2`` states: the ISO box and cycles, the tracker noise, the
    uncertainty and the decision rule, the input files."""
    box = res.config.get("iso") or {}
    length = str((res.config.get("units") or {}).get("length", "mm"))
    to_mm = LENGTH_TO_MM.get(length, 1.0)
    size = [2 * float(h) * to_mm for h in box.get("half_size", [])]
    centre = [float(c) * to_mm for c in box.get("centre", [])]
    n = {}
    for model in ("nominal", "calibrated"):
        df = res.iso.get(model)
        if df is not None and len(df):
            at = df.set_index("point")["n"]
            n[model] = (int(at.get("P1", 0)), int(at.drop("P1", errors="ignore").min()) if len(at) > 1 else 0)
    sigma = res.world.stats.get("shot_sigma", np.nan) if res.world is not None else np.nan
    return {
        "box": " × ".join(fmt(s, 0) for s in size) if len(size) == 3 else None,
        "centre": ", ".join(fmt(c, 1) for c in centre) if len(centre) == 3 else None,
        "cycles": {F.model_label(m): v for m, v in n.items()},
        "sigma": fmt(1000 * sigma, 1) if _finite(sigma) else None,
        "k": COVERAGE_K,
        "files": certificate["files"],
        "other_versions": certificate["other_versions"],
    }


# --------------------------------------------------------------------------- campaign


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
    """The first and last time, "—" for none."""
    if t.empty:
        return "—", "—"
    zone = " UTC" if getattr(t.dt, "tz", None) is not None else ""
    return t.min().strftime("%Y-%m-%d %H:%M:%S") + zone, t.max().strftime("%Y-%m-%d %H:%M:%S") + zone


def campaign_facts(res: CampaignResults) -> list[tuple[str, str, bool]]:
    """The facts table: (label, value, shown as code?) per row."""
    cfg = res.config
    tracker = cfg.get("tracker", {}) or {}
    units = cfg.get("units", {}) or {}
    length = str(units.get("length", "mm"))
    times = [t for t in _session_times(res).values() if not t.empty]
    first, last = _when(pd.concat(times) if times else pd.Series([], dtype="datetime64[ns]"))
    smr = cfg.get("smr_diameter")
    smr_text = f"{smr} {length}" if smr is not None else "—"
    if _finite(smr) and length != "mm" and length in LENGTH_TO_MM:
        smr_text += f" ({fmt(float(smr) * LENGTH_TO_MM[length], 3)} mm)"  # type: ignore[arg-type]
    n_shots = sum(len(df) for df in res.sessions.values())
    angle = str(units.get("angle", "deg"))
    return [
        ("Campaign", res.name, False),
        ("Robot", str(cfg.get("robot", "")), False),
        ("Laser tracker", " ".join(str(tracker.get(k, "")) for k in ("make", "model")).strip() or "—", False),
        ("Tracker serial", str(tracker.get("serial", "")) or "—", False),
        ("SMR diameter", smr_text, False),
        ("Units of the raw files", f"length {length}, angle {angle} (all tables below: mm and degrees)", False),
        ("Nominal model", str(cfg.get("model", "")), True),
        ("Measured", f"{first} → {last}", False),
        ("Sessions / shots", f"{len(res.sessions)} sessions, {n_shots} shots", False),
        ("Campaign folder", str(res.root), True),
    ]


def session_rows(res: CampaignResults) -> list[dict[str, Any]]:
    """One row per session: shots, poses, targets, reference shots, tracker station, dates."""
    session_times = _session_times(res)
    rows = []
    for key, df in res.sessions.items():
        at_poses = pose_rows(df)  # reference shots (world nests, no robot pose) counted apart
        station = res.stations.get(key)
        first, last = _when(session_times[key])
        rows.append(
            {
                "key": key,
                "kind": str(df["kind"].iloc[0]) if "kind" in df.columns and len(df) else key_folder(key),
                "shots": len(df),
                "poses": at_poses["pose"].nunique() if "pose" in df.columns else 0,
                "targets": at_poses["target"].nunique() if "target" in df.columns else 0,
                "reference": len(df) - len(at_poses),
                "station": STATION_WORDS.get(station.status, station.status) if station is not None else "—",
                "moved": fmt(station.offset, 3) if station is not None and station.registered else "—",
                "first": first,
                "last": last,
            }
        )
    return rows


def campaign_data(res: CampaignResults) -> dict[str, Any]:
    """What ``campaign.html.j2`` shows: facts, sessions, the sessions whose station is assumed."""
    return {
        "facts": campaign_facts(res),
        "sessions": session_rows(res),
        "assumed": [k for k, st in res.stations.items() if st.status == "assumed"],
    }


def facts_section(res: CampaignResults) -> Markup:
    """The campaign's facts and its sessions (shots, poses, dates), as HTML."""
    return render("campaign.html.j2", campaign=campaign_data(res))


# --------------------------------------------------------------------------- parameters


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


def parameter_groups(p: pd.DataFrame, direct: Mapping[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """The parameter table by group: number, name, the method its header shows, and its rows.

    A row's ``identified`` is None for a parameter left at nominal; ``direct`` and
    ``from_direct`` (calibrated − direct) are "—" where there is no direct value; ``method``
    is empty where the group's header says it.
    """
    groups = []
    for group, g in p.groupby("group", sort=True):
        gi = int(group)
        methods = [str(m) for m in g["method"]]
        shared = _shared_method(methods)
        rows = []
        for r, method in zip(g.itertuples(index=False), methods):
            unit = str(r.unit)
            dec = DECIMALS.get(unit, 4)
            identified = _finite(r.std)
            d = direct.get(str(r.parameter))
            rows.append(
                {
                    "name": str(r.parameter),
                    "unit": unit,
                    "nominal": fmt(r.nominal, dec),
                    "direct": f"{fmt(d[0], dec)} ± {fmt_std(d[1], dec)}" if d else "—",
                    "identified": f"{fmt(r.identified, dec)} ± {fmt_std(r.std, dec)}" if identified else None,
                    "expanded": fmt_std(COVERAGE_K * float(r.std), dec) if identified else "—",
                    "difference": fmt(float(r.identified) - float(r.nominal), dec, signed=True) if identified else "—",
                    "from_direct": fmt_diff(float(r.identified) - d[0], dec) if d and identified else "—",
                    "method": "" if method == shared else method,
                }
            )
        groups.append(
            {
                "number": gi,
                "name": GROUP_NAMES.get(gi, f"group {gi}"),
                "shared": shared,
                "exceptions": shared is not None and any(m != shared for m in methods),
                "rows": rows,
            }
        )
    return groups


def parameters_data(res: CampaignResults) -> dict[str, Any]:
    """What ``parameters.html.j2`` shows.

    ``refined_groups`` ("1–4") is None unless the end-effector fit refined groups 1–4: then
    their direct value ± u is shown beside the refined one (which the calibrated model uses).
    """
    p = res.parameters
    if p is None or p.empty:
        return {"given": False}
    direct = _direct_values(res)
    refined = sorted({int(g) for g in p.loc[p["parameter"].isin(direct), "group"]})
    return {
        "given": True,
        "why_nominal": _why_nominal(p),
        "has_endeffector_section": _has_endeffector_section(res),
        "refined_groups": _groups_text(refined) if direct else None,
        "endeffector_groups": _groups_text(END_EFFECTOR_GROUPS),
        "groups": parameter_groups(p, direct),
    }


def parameters_section(res: CampaignResults) -> Markup:
    """The paper's Table 4: nominal, identified ± standard uncertainty, difference; by group.

    A method shared by most rows of a group is said once, in the group's header; a row shows
    its own only where it differs.
    """
    return render("parameters.html.j2", parameters=parameters_data(res))


# --------------------------------------------------------------------------- fits


def fit_quality(res: CampaignResults) -> pd.DataFrame:
    """One row per axis estimate with its weight and χ² in the combination and its warnings.

    Columns: session, joint, nest, frame, n_points, rms, arc_deg, radius, weight, chi2,
    warnings (list of str; empty when the fit looks fine), notes (list of str: a short arc
    that the combination down-weights, weight < :data:`SHORT_ARC_WEIGHT`).

    A short arc (< :data:`WARN_ARC_DEG`) is a warning when its weight is at least
    :data:`SHORT_ARC_WEIGHT` of its joint point's information, or unknown; otherwise a note.
    An RMS over :data:`RMS_FACTOR` × the median of its kind, or a χ² over :data:`WARN_CHI2`,
    is always a warning.
    """
    rows = []
    for key, t in res.axes_tables.items():
        for r in t.itertuples(index=False):
            rows.append(
                {
                    "kind": key_folder(key),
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
        if r.arc_deg < WARN_ARC_DEG:
            if not _finite(r.weight):
                w.append(f"short arc ({r.arc_deg:.1f}° < {WARN_ARC_DEG:.0f}°)")
            elif r.weight >= SHORT_ARC_WEIGHT:
                w.append(
                    f"short arc ({r.arc_deg:.1f}° < {WARN_ARC_DEG:.0f}°) with weight {100 * r.weight:.1f} % "
                    f"≥ {100 * SHORT_ARC_WEIGHT:.0f} % of its joint point's information"
                )
            else:
                n.append(f"short arc, down-weighted (weight {100 * r.weight:.1f} %)")
        m = float(median.iloc[k])
        if m > 0 and r.rms > RMS_FACTOR * m:
            w.append(f"RMS {1000 * r.rms:.1f} µm > {RMS_FACTOR:.0f}× the median of its kind ({1000 * m:.1f} µm)")
        if _finite(r.chi2) and r.chi2 > WARN_CHI2:
            w.append(f"χ² {r.chi2:.1f} > {WARN_CHI2:.0f}: disagrees with the combined point")
        warnings.append(w)
        notes.append(n)
    df["warnings"] = warnings
    df["notes"] = notes
    return df.drop(columns="kind")


def world_rows(res: CampaignResults) -> list[tuple[str, str, str, str]] | None:
    """The world frame's fits: (fit, points, RMS in µm, note); None without a world frame."""
    if res.world is None:
        return None
    s = res.world.stats
    return [
        (
            "bottom plate: plane",
            str(int(s.get("plate_points", 0))),
            fmt(1000 * s.get("plate_rms", np.nan), 1),
            "normal signed towards the guide SMR",
        ),
        (
            "linear guide: line",
            str(int(s.get("guide_points", 0))),
            fmt(1000 * s.get("guide_rms", np.nan), 1),
            "direction signed by increasing q1",
        ),
        (
            "repeated shots (PW1–3, origin)",
            f"{int(s.get('noise_dof', 0))} dof",
            fmt(1000 * s.get("shot_sigma", np.nan), 1),
            "σ per coordinate, pooled",
        ),
    ]


def circle_rows(q: pd.DataFrame) -> list[dict[str, Any]]:
    """The circle-fit table from :func:`fit_quality`: one row per axis estimate, as text."""
    return [
        {
            "session": r.session,
            "joint": r.joint,
            "nest": r.nest,
            "frame": "Φ_L" if r.frame == "L" else r.frame,
            "points": str(r.n_points),
            "rms": fmt(1000 * r.rms, 1),
            "arc_deg": fmt(r.arc_deg, 1),
            "radius": fmt(r.radius, 3),
            "weight": fmt(100 * r.weight if _finite(r.weight) else np.nan, 1),
            "chi2": fmt(r.chi2, 2),
            "warnings": "; ".join(r.warnings),
            "notes": "; ".join(r.notes),
        }
        for r in q.itertuples(index=False)
    ]


def joint_rows(res: CampaignResults) -> list[dict[str, str]]:
    """The combined joint points at home (Φ_0): one row per mechanism and point."""
    rows = []
    for m, jp in res.joints.items():
        sd = np.sqrt(np.diag(jp.cov)).reshape(5, 2)
        for k, p in enumerate(JOINT_POINTS):
            label = f"{p}{m[1:]}"
            n = int((jp.estimates["joint"] == label).sum()) if "joint" in jp.estimates else 0
            rows.append(
                {
                    "mechanism": m,
                    "point": label,
                    "x": fmt(jp.x_plane, 3),
                    "y": fmt(jp.yz[k, 0], 3),
                    "z": fmt(jp.yz[k, 1], 3),
                    "u_y": fmt_std(sd[k, 0], 3),
                    "u_z": fmt_std(sd[k, 1], 3),
                    "estimates": str(n),
                }
            )
    return rows


def fits_data(res: CampaignResults) -> dict[str, Any]:
    """What ``fits.html.j2`` shows: world fits, circle fits (None if none), joint points, plots."""
    q = fit_quality(res)
    circles = None
    if not q.empty:
        circles = {
            "rows": circle_rows(q),
            "sessions": q["session"].nunique(),
            "n_warnings": int(sum(bool(w) for w in q["warnings"])),
            "n_notes": int(sum(bool(n) for n in q["notes"])),
        }
    residuals = {
        key: axes.residuals for key, axes in res.axes.items() if axes.residuals is not None and not axes.residuals.empty
    }
    figures = [_figure(F.residual_grid_figure(residuals), "fig-residuals")] if residuals else []
    return {
        "world": world_rows(res),
        "circles": circles,
        "limits": {
            "arc_deg": f"{WARN_ARC_DEG:.0f}",
            "short_arc_weight": f"{100 * SHORT_ARC_WEIGHT:.0f}",
            "rms_factor": f"{RMS_FACTOR:.0f}",
            "chi2": f"{WARN_CHI2:.0f}",
        },
        "joints": joint_rows(res),
        "figures": figures,
    }


def fits_section(res: CampaignResults) -> Markup:
    """World-frame fits, every axis estimate with its quality, the combined joint points, residual plots."""
    return render("fits.html.j2", fits=fits_data(res))


# --------------------------------------------------------------------------- rejected shots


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


def outliers_data(res: CampaignResults) -> list[dict[str, str]] | None:
    """The rejected shots as text rows; None (no section) when no fit's outliers were given."""
    if res.outliers is None and not res.endeffector:
        return None
    return [
        {
            "file": str(r.file),
            "line": str(int(r.line)),
            "pose": "" if int(r.pose) < 0 else str(int(r.pose)),
            "target": str(r.target),
            "fit": str(r.fit),
            "residual": fmt(r.residual, 3),
            "threshold": fmt(r.threshold, 3),
        }
        for r in rejected_shots(res).itertuples(index=False)
    ]


def outliers_section(res: CampaignResults) -> Markup:
    """The shots left out as gross errors, each named by file and line ("" if not given)."""
    return render("outliers.html.j2", outliers=outliers_data(res))


# --------------------------------------------------------------------------- end effector


def _has_endeffector_section(res: CampaignResults) -> bool:
    """A campaign with tool/ sessions (or end-effector tables) gets the end-effector section."""
    return bool(res.endeffector) or any(key_folder(k) == "tool" for k in res.sessions)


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


def combination_rows(comb: pd.DataFrame) -> list[dict[str, str]]:
    """The observable combinations: combination, unit, "value ± u"."""
    rows = []
    for r in comb.itertuples(index=False):
        dec = DECIMALS.get(str(r.unit), 4)
        rows.append(
            {
                "combination": str(r.combination),
                "unit": str(r.unit),
                "value": f"{fmt(r.value, dec)} ± {fmt_std(r.std, dec)}",
            }
        )
    return rows


def identifiability_groups(ident: pd.DataFrame, params: pd.DataFrame | None) -> list[dict[str, Any]]:
    """The SVD table by problem (all of groups 5–6; after the convention), with its rows.

    A null direction's row names the parameter the convention holds for it (``held``, from
    the end-effector parameter table) and why (``note``).
    """
    titles = {"all groups 5-6": "All of groups 5–6", "after the convention": "After the convention"}
    groups = []
    for problem, g in ident.groupby("problem", sort=False):
        rows = []
        for r in g.itertuples(index=False):
            note = str(r.note) if isinstance(r.note, str) else ""
            rows.append(
                {
                    "index": str(int(r.index)),
                    "singular_value": _g(r.singular_value),
                    "relative": _g(r.relative),
                    "status": str(r.status),
                    "null": str(r.status) == "null",
                    "direction": str(r.direction),
                    "held": _held_parameter(note, params),
                    "note": note,
                }
            )
        groups.append(
            {
                "problem": str(problem),
                "title": titles.get(str(problem), str(problem)),
                "n": len(g),
                "condition": _g(g["condition"].iloc[0]),
                "n_null": int((g["status"] == "null").sum()),
                "rows": rows,
            }
        )
    return groups


def tool_outlier_rows(resid: pd.DataFrame) -> list[dict[str, str]]:
    """The tool shots the end-effector fit left out, by session and line."""
    bad = resid[resid["outlier"].astype(bool)].sort_values(["session", "line"], kind="stable")
    return [
        {
            "file": f"{r.session}.tracker.csv",
            "line": str(int(r.line)),
            "pose": str(int(r.pose)),
            "r": fmt(r.r, 3),
            "r_x": fmt(r.rx, 3),
            "r_y": fmt(r.ry, 3),
            "r_z": fmt(r.rz, 3),
        }
        for r in bad.itertuples(index=False)
    ]


def endeffector_data(res: CampaignResults) -> dict[str, Any] | None:
    """What ``endeffector.html.j2`` shows; None (no section) for a campaign without tool/ sessions."""
    if not _has_endeffector_section(res):
        return None
    ee = res.endeffector
    if not ee:
        return {"given": False}
    resid = ee.get("residuals")
    ident = ee.get("identifiability")
    comb = ee.get("combinations")
    params = ee.get("parameters")
    shots = None
    if resid is not None and len(resid):
        shots = {
            "sessions": ", ".join(dict.fromkeys(resid["session"].astype(str))),
            "n": len(resid),
            "n_outliers": int(resid["outlier"].astype(bool).sum()),
            "rms": fmt(1000 * tool_rms(resid), 1),
        }
    condition = None
    if ident is not None and len(ident):
        after = ident[ident["problem"] == "after the convention"]
        if len(after):
            condition = _g(after["condition"].iloc[0])
    residuals = None
    if resid is not None and not resid.empty:
        residuals = {
            "figure": _figure(F.tool_residual_figure(resid, tool_rms(resid)), "fig-ee-residuals"),
            "outliers": tool_outlier_rows(resid),
        }
    return {
        "given": True,
        "shots": shots,
        "condition": condition,
        "refined": params is not None and "direct" in params.columns and bool(params["direct"].map(_finite).any()),
        "combinations": None if comb is None or comb.empty else combination_rows(comb),
        "identifiability": None if ident is None or ident.empty else identifiability_groups(ident, params),
        "max_condition": f"{MAX_CONDITION:g}",
        "residuals": residuals,
        "outlier_chi2": f"{OUTLIER_CHI2:.1f}",
    }


def endeffector_section(res: CampaignResults) -> Markup:
    """Groups 5 and 6: the observable combinations, the identifiability, the tool fit's residuals.

    Empty (no section) for a campaign without tool/ sessions.
    """
    return render("endeffector.html.j2", endeffector=endeffector_data(res))


# --------------------------------------------------------------------------- ISO 9283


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


def iso_summary(
    iso: Mapping[str, pd.DataFrame], vap: Mapping[str, float] | None = None, b_q1: float | None = None
) -> dict[str, Any]:
    """The before → after line; ``b_q1``: the calibrated model's backlash (mm), None if unknown.

    With both assessments, ``comparison`` holds (class, text) per metric and ``paper`` the
    paper's figures; otherwise ``comparison`` is None and ``models`` holds one text per model,
    ``missing`` saying which assessment is missing.
    """
    vap = vap or {}

    def mx(df: pd.DataFrame, col: str) -> float:
        v = df[col].to_numpy(dtype=float)
        return float(np.nanmax(v)) if np.isfinite(v).any() else float("nan")

    out: dict[str, Any] = {"backlash": _backlash_text(b_q1) if "calibrated" in iso else ""}
    if "nominal" in iso and "calibrated" in iso:
        comparison = []
        for metric in ("APA", "RPA", "RP"):
            b, a = mx(iso["nominal"], metric), mx(iso["calibrated"], metric)
            comparison.append((f"iso-{metric.lower()}", f"max {metric} {fmt(b)} mm → {fmt(a)} mm ({_factor(b, a)})"))
        b, a = vap.get("nominal", float("nan")), vap.get("calibrated", float("nan"))
        comparison.append(("iso-vap", f"vAP at P1 {fmt(b)} mm → {fmt(a)} mm ({_factor(b, a)})"))
        paper = ", ".join(f"max {m} {b:.3f} → {a:.3f} mm" for m, (b, a) in PAPER.items())
        return {**out, "comparison": comparison, "paper": paper}
    models = [
        f"{F.model_label(model)}: max APA {fmt(mx(df, 'APA'))} mm, max RPA {fmt(mx(df, 'RPA'))} mm, "
        f"max RP {fmt(mx(df, 'RP'))} mm, vAP at P1 {fmt(vap.get(model, float('nan')))} mm"
        for model, df in iso.items()
    ]
    missing = [m for m in ("nominal", "calibrated") if m not in iso]
    note = f" (no {' and no '.join(missing)} ISO assessment, so no improvement factor)" if missing else ""
    return {**out, "comparison": None, "models": models, "missing": note}


def iso_table(model: str, df: pd.DataFrame, vap: float = float("nan")) -> dict[str, Any]:
    """One model's ISO table: shots per point, a row per metric (:data:`ISO_ROWS`), vAP at P1."""
    t = df.set_index("point").reindex(list(POINTS))
    return {
        "model": model,
        "head": [("mm", False), *[(p, True) for p in POINTS]],
        "n": [str(int(v)) if _finite(v) else "—" for v in t["n"]],
        "metrics": [(metric, metric in ISO_MAIN, [fmt(v, 3) for v in t[metric]]) for metric in ISO_ROWS],
        "vap": [fmt(vap, 3)] + ["—"] * (len(POINTS) - 1),
    }


def before_after_rows(iso: Mapping[str, pd.DataFrame]) -> dict[str, Any] | None:
    """The before → after table per point: APA, RPA, RP (mm) of the nominal and the
    calibrated model side by side; None unless both were assessed."""
    if not ("nominal" in iso and "calibrated" in iso):
        return None
    b = iso["nominal"].set_index("point").reindex(list(POINTS))
    a = iso["calibrated"].set_index("point").reindex(list(POINTS))
    return {
        "head": [("Point", False), *[(f"{m} {when} (mm)", True) for m in METRICS for when in ("before", "after")]],
        "rows": [
            {"point": point, "cells": [fmt(t.loc[point, m], 3) for m in METRICS for t in (b, a)]} for point in POINTS
        ],
    }


def _commanded_and_barycentres(shots: Mapping[str, pd.DataFrame]) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """The commanded P1…P9 (9, 3), None if not in the shots, and each model's barycentres (9, 3)."""
    commanded = None
    bary = {}
    for model, df in shots.items():
        g = df.groupby("point")
        if commanded is None and {"cmd_x", "cmd_y", "cmd_z"} <= set(df.columns):
            commanded = g[["cmd_x", "cmd_y", "cmd_z"]].first().reindex(list(POINTS)).to_numpy(dtype=float)
        bary[model] = g[["x", "y", "z"]].mean().reindex(list(POINTS)).to_numpy(dtype=float)
    return commanded, bary


def iso_data(res: CampaignResults) -> dict[str, Any]:
    """What ``iso.html.j2`` shows: the ISO 9283 tables (paper Tables 1, 2, 5), the summary, the plots."""
    iso = {m: res.iso[m] for m in res.iso_models() if m in res.iso}
    shots = iso_shots(res)
    vap = iso_vap(shots)
    out: dict[str, Any] = {
        "tables": [],
        "summary": None,
        "points": None,
        "per_point": None,
        "p1_figures": [],
        "box": None,
    }
    if iso:
        b_q1 = float(res.calibrated["b_q1"]) if res.calibrated is not None else None
        out["summary"] = iso_summary(iso, vap, b_q1)
        for model, df in iso.items():
            table = iso_table(model, df, vap.get(model, float("nan")))
            table["title"] = F.model_label(model).capitalize()
            table["sessions"] = sorted(res.iso_sessions(model))
            out["tables"].append(table)
        out["points"] = _figure(
            F.iso_points_figure(iso, acceptance_limits(res.config.get("acceptance"))), "fig-iso-points"
        )
        out["per_point"] = before_after_rows(iso)
    for k, (model, df) in enumerate(shots.items()):
        try:
            clusters = p1_approach_clusters(df)
        except ValueError:
            continue
        if len(clusters):
            out["p1_figures"].append(_figure(F.p1_cluster_figure(model, clusters), f"fig-p1-{k}"))
    if shots:
        commanded, bary = _commanded_and_barycentres(shots)
        if commanded is not None and np.isfinite(commanded).all():
            out["box"] = _figure(F.iso_box_figure(commanded, bary), "fig-iso-box")
    return out


def iso_section(res: CampaignResults) -> Markup:
    """The ISO 9283 tables, the summary, and the ISO plots, as HTML."""
    return render("iso.html.j2", iso=iso_data(res))


# --------------------------------------------------------------------------- the page


def uncertainty_data(res: CampaignResults) -> dict[str, Any] | None:
    """What ``uncertainty.html.j2`` shows: U (k = 2) of the SMR over the ISO box and a volume
    twice its size, from the end-effector fit's joint parameter covariance; None without one."""
    table = res.endeffector.get("parameters")
    iso = iso_settings(res.config)
    if table is None or "cov" not in table.columns or res.calibrated is None or iso is None:
        return None
    names, cov = parameter_covariance(table, COV_NAMES)
    if not names:
        return None
    box = uncertainty_map(res.calibrated, names, cov, iso, counts=UNCERTAINTY_GRID)
    wide = uncertainty_map(res.calibrated, names, cov, iso, scale=UNCERTAINTY_VOLUME_SCALE, counts=UNCERTAINTY_GRID)
    um = lambda v: f"{1000.0 * float(v):.1f}"  # noqa: E731
    return {
        "figure": _figure(F.uncertainty_map_figure(box), "fig-uncertainty"),
        "box_range": (um(box["U"].min()), um(box["U"].max())),
        "wide_range": (um(wide["U"].min()), um(wide["U"].max())) if len(wide) else None,
        "wide_points": (len(wide), int(np.prod(UNCERTAINTY_GRID))),
        "scale": f"{UNCERTAINTY_VOLUME_SCALE:g}",
        "n_parameters": len(names),
        "k": COVERAGE_K,
        "b_q1_half": um(0.5 * float(res.parameters.set_index("parameter").loc["b_q1", "std"]))
        if res.parameters is not None and "b_q1" in set(res.parameters["parameter"])
        else None,
    }


def render_report(res: CampaignResults, paths: Sequence[Path] = ()) -> str:
    """The whole page: ``report.html.j2`` with every section's data.

    ``paths``: every file the report was given (:func:`artifact_paths`), for the report ID
    and the list of input files (from the artifacts' provenance).
    """
    certificate = certificate_data(res, paths)
    sections: dict[str, Any] = {
        "campaign": campaign_data(res),
        "parameters": parameters_data(res),
        "fits": fits_data(res),
        "outliers": outliers_data(res),
        "endeffector": endeffector_data(res),
        "iso": iso_data(res),
        "uncertainty": uncertainty_data(res),
    }
    sections = {
        "summary": summary_data(res, sections, certificate),
        "method": method_data(res, certificate),
        **sections,
    }
    return render(
        "report.html.j2",
        name=res.name,
        robot=str(res.config.get("robot", "")),
        created=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        model_file=Path(res.calibrated.source).name if res.calibrated is not None else None,
        nav=[(anchor, title) for anchor, title in NAV if sections[anchor] is not None],
        plotlyjs=Markup(get_plotlyjs()),
        **sections,
    )


def write_report(out_path: Path, campaign_dir: Path, inputs: Mapping[str, Sequence[Path]]) -> None:
    """Write ``report.html`` for a campaign from its results artifacts (atomically).

    Parameters
    ----------
    out_path : the HTML file to write (``reports/<campaign>/report.html``).
    campaign_dir : the campaign folder (for campaign.yaml).
    inputs : artifact kind -> paths (see :mod:`calib.report`).
    """
    text = render_report(load_results(Path(campaign_dir), inputs), artifact_paths(inputs))
    with atomic_output(Path(out_path)) as tmp:
        tmp.write_text(text, encoding="utf-8")
