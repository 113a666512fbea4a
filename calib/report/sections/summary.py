"""The certificate summary that opens the report (``summary.html.j2``): who, what and when,
before → after, the verdict against the acceptance limits, the counts, the warnings."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd
from markupsafe import Markup

from calib.iso.acceptance import FAIL, INCONCLUSIVE, METRICS, PASS, PENDING, Verdict, worst
from calib.report import CampaignResults
from calib.report.formatting import fmt, fmt_limit, render
from calib.report.sections.campaign import first_and_last, shot_times
from calib.report.sections.decision import campaign_verdict, decision_rule
from calib.report.sections.iso import improvement_factor, worst_uncertainty
from calib.report.sections.signoff import robot_name, tracker_text


def verdict_text(v: Verdict) -> str:
    """The verdict in one sentence."""
    if v.status == PASS:
        guard = " with its uncertainty U" if v.rule == "guarded" else ""
        return f"every after-calibration ISO 9283 figure is within its acceptance limit{guard}"
    over = [c for c in v.checks if c.state == FAIL]
    if over:
        return "; ".join(
            f"max {c.metric} {fmt(c.value)} ± {fmt(c.U)} mm is over its limit {fmt_limit(c.limit)} mm" for c in over
        )
    unsure = [c for c in v.checks if c.state == INCONCLUSIVE]
    if unsure and v.status == INCONCLUSIVE:
        return "the measurement cannot tell: " + "; ".join(
            f"max {c.metric} {fmt(c.value)} ± {fmt(c.U)} mm against its limit {fmt_limit(c.limit)} mm" for c in unsure
        )
    return v.reason or "the after-calibration ISO 9283 run is still to be measured"


def summary_figures(iso: Mapping[str, pd.DataFrame], v: Verdict, limits: Mapping[str, float]) -> list[dict[str, str]]:
    """One large figure per metric: before and after (mm, "—" if not assessed), the expanded
    uncertainty U of each where the ISO tables have it ("—" where not), the limit, ok."""
    before = worst(iso["nominal"]) if "nominal" in iso else {}
    after = worst(iso["calibrated"]) if "calibrated" in iso else {}
    checks = {c.metric: c for c in v.checks}
    out = []
    for metric in METRICS:
        b, a = before.get(metric, float("nan")), after.get(metric, float("nan"))
        c = checks.get(metric)
        state = {PASS: "ok", FAIL: "over", INCONCLUSIVE: "unsure"}.get(c.state or "", "pending") if c else "pending"
        if v.status == PENDING:  # a run of another program, or none: its figures decide nothing
            state = "pending"
        out.append(
            {
                "metric": metric,
                "before": fmt(b),
                "after": fmt(a) if "calibrated" in iso else "to be measured",
                "u_before": fmt(worst_uncertainty(iso["nominal"], metric)) if "nominal" in iso else "—",
                "u_after": fmt(worst_uncertainty(iso["calibrated"], metric)) if "calibrated" in iso else "—",
                "factor": improvement_factor(b, a),
                "limit": fmt_limit(limits[f"max_{metric}"]),
                "state": state,
            }
        )
    return out


def summary_warnings(
    res: CampaignResults, sections: Mapping[str, Any], v: Verdict, certificate: Mapping[str, Any]
) -> list[str]:
    """Everything the report flags, one line each, for the summary: a pending verdict first, then
    what the certificate lacks (the sign-off's flags), the data's, the provenance's."""
    out = []
    if v.status == PENDING:
        out.append(f"the verdict is pending: {v.reason}")
    out += list((sections.get("signoff") or {}).get("warnings") or [])
    if "nominal" not in res.iso:
        out.append("no before-calibration ISO 9283 run (iso/nominal/): no improvement factor")
    held_out = sections.get("validation") or {}
    if not held_out.get("made"):
        out.append("no hold-out validation (validate/): the stated U is not checked on this robot")
    elif held_out.get("n") and held_out["within"] < held_out["n"]:
        out.append(
            f"hold-out validation: {held_out['n'] - held_out['within']} of {held_out['n']} poses outside their U"
        )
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


def summary_data(res: CampaignResults, sections: Mapping[str, Any], certificate: Mapping[str, Any]) -> dict[str, Any]:
    """What ``summary.html.j2`` shows: who, what and when, before → after, the verdict, the
    counts, the warnings, the report ID."""
    cfg = res.config
    iso = {m: res.iso[m] for m in res.iso_models() if m in res.iso}
    v, limits = campaign_verdict(res)
    given = {k for k in (cfg.get("acceptance") or {}) if k.startswith("max_")}
    times = shot_times(res)
    first, last = first_and_last(times)
    serial = cfg.get("robot_serial")
    facts = [  # (label, value, class of the value)
        ("Robot", str(cfg.get("robot", "")) or "—", ""),
        ("Robot serial", str(serial) if serial else "— not given", "" if serial else "warn"),
        ("Campaign", res.name, ""),
        ("Measured", f"{first} → {last}" if not times.empty else "—", ""),
        ("Laser tracker", tracker_text(cfg), ""),
        *([("Air (tracker)", certificate["conditions"], "")] if certificate.get("conditions") else []),
        ("Report ID", certificate["id"], "code"),
        ("Code version", certificate["code_version"], "code"),
    ]
    return {
        "title": f"{robot_name(cfg)}: calibration certificate, campaign {res.name}",
        "facts": facts,
        "status": v.status,
        "verdict": verdict_text(v),
        "figures": summary_figures(iso, v, limits),
        "limits_from": "campaign.yaml"
        if given == {f"max_{m}" for m in METRICS}
        else ("campaign.yaml and the defaults" if given else "the defaults"),
        "rule": decision_rule(cfg, v.rule),
        "counts": [
            (sum(len(df) for df in res.sessions.values()), "shot", "shots"),
            (len(res.sessions), "session", "sessions"),
            (len(sections.get("outliers") or []), "rejected outlier", "rejected outliers"),
        ],
        "warnings": summary_warnings(res, sections, v, certificate),
    }


def summary_section(res: CampaignResults, sections: Mapping[str, Any], certificate: Mapping[str, Any]) -> Markup:
    """The certificate summary, as HTML (``sections``: the other sections' data; ``certificate``:
    :func:`calib.report.sections.certificate.certificate_data`)."""
    return render("summary.html.j2", summary=summary_data(res, sections, certificate))
