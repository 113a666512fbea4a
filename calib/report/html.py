"""``reports/<campaign>/report.html``: one self-contained page that opens offline.

The markup is in jinja2 templates (``calib/report/templates``: ``report.html.j2``, one
template per section, ``macros.html.j2``, ``report.css``); the sections' modules
(:mod:`calib.report.sections`) compute what they show as plain data (numbers formatted as
text, table rows as dicts and tuples), one ``*_data`` and one ``*_section`` function per
section; :mod:`calib.report.formatting` holds the formatting rules and the template
environment. This module puts the page together. The templates are autoescaped: every name
taken from the campaign is shown as text. Only plotly's figures (a ``<div>`` plus the inline
script that draws it) and plotly.js itself are passed as HTML, marked with
:class:`markupsafe.Markup`.

plotly.js is inlined once in the head. Nothing is fetched: no ``<script src>``, no
``<link>``, no web font, no MathJax.

Every public name of the sections is importable from here too, as it was before the
sections had modules of their own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from markupsafe import Markup
from plotly.offline import get_plotlyjs

from calib.report import CampaignResults, atomic_output, load_results
from calib.report.formatting import COVERAGE_K, DECIMALS, TEMPLATES, fmt, fmt_diff, fmt_std, render
from calib.report.sections.campaign import STATION_WORDS, campaign_data, campaign_facts, facts_section, session_rows
from calib.report.sections.certificate import (
    REPORT_ID_DIGITS,
    artifact_paths,
    campaign_inputs,
    certificate_data,
    conditions_text,
    provenance_records,
    report_id,
)
from calib.report.sections.endeffector import (
    combination_rows,
    endeffector_data,
    endeffector_section,
    identifiability_groups,
    tool_outlier_rows,
    tool_rms,
)
from calib.report.sections.fits import (
    RMS_FACTOR,
    SHORT_ARC_WEIGHT,
    WARN_ARC_DEG,
    WARN_CHI2,
    circle_rows,
    fits_data,
    fits_section,
    joint_rows,
    world_rows,
)
from calib.report.sections.iso import (
    ISO_MAIN,
    ISO_ROWS,
    PAPER,
    before_after_rows,
    iso_data,
    iso_section,
    iso_shots,
    iso_summary,
    iso_table,
    iso_vap,
)
from calib.report.sections.method import method_data
from calib.report.sections.outliers import OUTLIER_RULE, outliers_data, outliers_section, rejected_shots
from calib.report.sections.parameters import parameter_groups, parameters_data, parameters_section
from calib.report.sections.signoff import robot_name, signoff_data
from calib.report.sections.summary import summary_data, summary_figures, summary_warnings, verdict_text
from calib.report.sections.uncertainty import uncertainty_data
from calib.report.sections.validation import validation_data

__all__ = [
    "COVERAGE_K",
    "DECIMALS",
    "ISO_MAIN",
    "ISO_ROWS",
    "NAV",
    "PAPER",
    "REPORT_ID_DIGITS",
    "RMS_FACTOR",
    "SHORT_ARC_WEIGHT",
    "STATION_WORDS",
    "TEMPLATES",
    "WARN_ARC_DEG",
    "WARN_CHI2",
    "artifact_paths",
    "before_after_rows",
    "campaign_data",
    "campaign_facts",
    "campaign_inputs",
    "certificate_data",
    "circle_rows",
    "combination_rows",
    "conditions_text",
    "endeffector_data",
    "endeffector_section",
    "facts_section",
    "fits_data",
    "fits_section",
    "fmt",
    "fmt_diff",
    "fmt_std",
    "identifiability_groups",
    "iso_data",
    "iso_section",
    "iso_shots",
    "iso_summary",
    "iso_table",
    "iso_vap",
    "joint_rows",
    "method_data",
    "outliers_data",
    "outliers_section",
    "parameter_groups",
    "parameters_data",
    "parameters_section",
    "provenance_records",
    "rejected_shots",
    "render",
    "render_report",
    "report_id",
    "session_rows",
    "summary_data",
    "summary_figures",
    "summary_warnings",
    "tool_outlier_rows",
    "tool_rms",
    "uncertainty_data",
    "verdict_text",
    "world_rows",
    "write_report",
]

#: the page's sections in order, by anchor (the templates' ``id``), and their nav titles; a
#: section whose data is None (no rejected shots given, no tool/ session) is left out. The
#: certificate (summary, sign-off) and the results come first, the technical sections after
#: them as appendices (report.html.j2)
NAV = (
    ("summary", "Summary"),
    ("signoff", "Sign-off"),
    ("iso", "ISO 9283"),
    ("validation", "Hold-out"),
    ("parameters", "Parameters"),
    ("method", "Method"),
    ("campaign", "Campaign"),
    ("fits", "Fit quality"),
    ("outliers", "Rejected shots"),
    ("endeffector", "End-effector"),
    ("uncertainty", "Uncertainty map"),
)


def render_report(res: CampaignResults, paths: Sequence[Path] = ()) -> str:
    """The whole page: ``report.html.j2`` with every section's data.

    ``paths``: every file the report was given (:func:`artifact_paths`), for the report ID
    and the list of input files (from the artifacts' provenance).
    """
    certificate = certificate_data(res, paths)
    sections: dict[str, Any] = {
        "signoff": signoff_data(res),
        "campaign": campaign_data(res),
        "parameters": parameters_data(res),
        "fits": fits_data(res),
        "outliers": outliers_data(res),
        "endeffector": endeffector_data(res),
        "iso": iso_data(res),
        "validation": validation_data(res),
        "uncertainty": uncertainty_data(res),
    }
    sections = {
        "summary": summary_data(res, sections, certificate),
        "method": method_data(res, certificate),
        **sections,
    }
    created = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    return render(
        "report.html.j2",
        name=res.name,
        robot=str(res.config.get("robot", "")),
        created=created,
        model_file=Path(res.calibrated.source).name if res.calibrated is not None else None,
        nav=[(anchor, title) for anchor, title in NAV if sections[anchor] is not None],
        plotlyjs=Markup(get_plotlyjs()),
        report_id=certificate["id"],
        header=f"{robot_name(res.config)}: calibration certificate and report, campaign {res.name}",
        footer=f"Generated {created}",
        outlier_rule=OUTLIER_RULE,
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
