"""What page 1 adds to the summary for the certificate to be signed (``signoff.html.j2``).

Who the robot was calibrated for, where and by whom (campaign.yaml's ``certificate:``), the
laser tracker's own calibration (``tracker:``), the decision rule and the statement of
conformity (:mod:`calib.report.sections.decision`), the files to load into the controller with
their SHA-256, and the signature lines. A field campaign.yaml does not give is a blank line to
fill in by hand; one the certificate needs is flagged, and listed in :func:`signoff_warnings`.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import date
from pathlib import Path
from typing import Any

from markupsafe import Markup

from calib import artifact
from calib.report import CampaignResults
from calib.report.formatting import render
from calib.report.sections.campaign import shot_times
from calib.report.sections.decision import campaign_verdict, conformity_statement, decision_rule

#: campaign.yaml's ``certificate:`` fields, in the order the page shows them
PEOPLE = (("customer", "Customer"), ("location", "Location"), ("operator", "Operator"), ("approver", "Approver"))
#: who signs, by their ``certificate:`` field
SIGNERS = (("operator", "Operator"), ("approver", "Approver"))
#: the words for a tracker without ``tracker.mpe``: the uncertainty budget then uses a typical
#: tracker's MPE (docs/CAMPAIGN.md, ``tracker.mpe``), which no certificate of this one states
DEFAULT_MPE_TEXT = "default ±(15 µm + 6 µm/m), not the instrument's certificate"
#: what each file of the calibrated model is, by its suffix
MODEL_FILE_ROLES = {
    ".yaml": "the calibrated kinematic model",
    ".yml": "the calibrated kinematic model",
    ".csv": "the ISO 9283 validation program (backlash-compensated)",
}
#: what the best-37 model file is (calib.identify.geometric)
GEOMETRIC_ROLE = "the best 37 parameters for a controller that takes no error maps"
#: the flags, one sentence each (the summary's warnings list them)
NO_SERIAL = "no robot_serial in campaign.yaml: the certificate does not identify the robot it is for"
NO_TRACKER_CERTIFICATE = "no tracker calibration certificate number (tracker.certificate in campaign.yaml)"
NO_CALIBRATION_DUE = "no tracker calibration due date (tracker.calibration_due in campaign.yaml)"
DEFAULT_MPE = f"the tracker's MPE is the {DEFAULT_MPE_TEXT} (tracker.mpe in campaign.yaml)"


def robot_name(cfg: Mapping[str, Any]) -> str:
    """``MedRUE MR-0001``: the robot type and, when campaign.yaml gives it, its serial."""
    serial = cfg.get("robot_serial")
    return " ".join([str(cfg.get("robot") or "Robot"), *([str(serial)] if serial else [])])


def tracker_text(cfg: Mapping[str, Any]) -> str:
    """``FARO ION, serial SIM-0001``; "—" for a campaign.yaml without ``tracker:``."""
    tracker = cfg.get("tracker") or {}
    name = " ".join(str(tracker.get(k) or "") for k in ("make", "model")).split()
    serial = str(tracker.get("serial") or "")
    return (" ".join(name) or "—") + (f", serial {serial}" if serial else "")


def mpe_text(tracker: Mapping[str, Any]) -> str:
    """The tracker's MPE as campaign.yaml states it, or :data:`DEFAULT_MPE_TEXT`."""
    mpe = tracker.get("mpe")
    if not mpe:
        return DEFAULT_MPE_TEXT
    return f"±({float(mpe['a_um']):g} µm + {float(mpe['b_um_per_m']):g} µm/m), k = 2 (tracker.mpe)"


def overdue(due: str | None, res: CampaignResults) -> str | None:
    """The sentence flagging a campaign whose last shot is after the tracker's calibration due
    date (``YYYY-MM-DD``); None when it is not, or either date is unknown."""
    times = shot_times(res)
    if not due or times.empty:
        return None
    try:
        limit = date.fromisoformat(due)
    except ValueError:  # the schema checks the pattern, not the calendar (2027-02-30)
        return f"the tracker's calibration due date {due} is not a date"
    last = times.max().date()
    if last <= limit:
        return None
    return f"the campaign was measured after the tracker's calibration was due: last shot {last.isoformat()}, due {due}"


def tracker_rows(res: CampaignResults) -> list[dict[str, Any]]:
    """The tracker's rows: instrument, calibration certificate, due date, MPE; ``flag`` marks a
    value the certificate needs and campaign.yaml does not give (or a due date passed)."""
    tracker = res.config.get("tracker") or {}
    due = tracker.get("calibration_due")
    return [
        {"label": "Instrument", "value": tracker_text(res.config), "flag": not tracker},
        {
            "label": "Calibration certificate",
            "value": tracker.get("certificate"),
            "flag": not tracker.get("certificate"),
        },
        {"label": "Calibration due", "value": due, "flag": not due or overdue(due, res) is not None},
        {"label": "MPE of a point", "value": mpe_text(tracker), "flag": not tracker.get("mpe")},
    ]


def signoff_warnings(res: CampaignResults) -> list[str]:
    """What the certificate lacks, one sentence each: the serial, the tracker's calibration."""
    cfg = res.config
    tracker = cfg.get("tracker") or {}
    found = [
        (not cfg.get("robot_serial"), NO_SERIAL),
        (not tracker.get("certificate"), NO_TRACKER_CERTIFICATE),
        (not tracker.get("calibration_due"), NO_CALIBRATION_DUE),
        (not tracker.get("mpe"), DEFAULT_MPE),
    ]
    late = overdue(tracker.get("calibration_due"), res)
    return [text for flagged, text in found if flagged] + ([late] if late else [])


def controller_files(paths: list[Path], geometric: list[Path] | None = None) -> list[dict[str, str]]:
    """The calibrated model's files as the report was given them: path (as the workflow names
    it), what it is, SHA-256 of its bytes; then the best-37 model file(s) ``geometric``."""
    roles = [(p, MODEL_FILE_ROLES.get(p.suffix.lower(), "a file of the calibrated model")) for p in paths]
    roles += [(p, GEOMETRIC_ROLE) for p in geometric or ()]
    return [
        {
            "path": artifact.input_name(p),
            "role": role,
            "sha256": artifact.file_sha256(p) if p.is_file() else "— (missing)",
        }
        for p, role in roles
    ]


def signoff_data(res: CampaignResults) -> dict[str, Any]:
    """What ``signoff.html.j2`` shows (a value None is a blank line to fill in by hand)."""
    cfg = res.config
    who = cfg.get("certificate") or {}
    v, limits = campaign_verdict(res)
    return {
        "people": [(label, who.get(key)) for key, label in PEOPLE],
        "tracker": tracker_rows(res),
        "rule": decision_rule(cfg, v.rule),
        "status": v.status,
        "conformity": conformity_statement(robot_name(cfg), v, limits),
        "files": controller_files(res.model_files, res.geometric_files),
        "program_expected": bool(cfg.get("iso")),
        "signers": [(label, who.get(key)) for key, label in SIGNERS],
        "warnings": signoff_warnings(res),
    }


def signoff_section(res: CampaignResults) -> Markup:
    """The certificate's particulars, the decision and the signature lines, as HTML."""
    return render("signoff.html.j2", signoff=signoff_data(res))
