"""The verdict's decision rule and the statement of conformity: the one place of their words.

:mod:`calib.iso.acceptance` decides (today by simple acceptance: no guard band); this module says
which rule it applied and what the verdict states. Every page that names the rule (the
summary, the certificate, the method) shows :func:`decision_rule` through the one template
block ``rule.html.j2``: when :mod:`calib.iso.acceptance` gets another rule (campaign.yaml's
``acceptance.rule``), these two change and nothing else.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from calib.iso.acceptance import METRICS, Verdict, acceptance_limits, verdict
from calib.report import CampaignResults
from calib.report.formatting import fmt, fmt_limit

#: the rule calib.iso.acceptance applies (its module docstring): the value alone against the limit
APPLIED_RULE = "simple"


def campaign_verdict(res: CampaignResults) -> tuple[Verdict, dict[str, float]]:
    """The verdict on the after-calibration ISO run and the limits it was judged against."""
    limits = acceptance_limits(res.config.get("acceptance"))
    return verdict(res.iso.get("calibrated"), limits), limits


def decision_rule(config: Mapping[str, Any]) -> dict[str, Any]:
    """The rule the verdict applied, in words; ``note`` says when campaign.yaml asked for
    another (``acceptance.rule``) that :mod:`calib.iso.acceptance` does not apply yet."""
    requested = (config.get("acceptance") or {}).get("rule")
    note = None
    if requested is not None and requested != APPLIED_RULE:
        note = (
            f"campaign.yaml asks for the {requested} rule (acceptance.rule); this verdict applies "
            f"{APPLIED_RULE} acceptance, the rule of this version of the pipeline"
        )
    return {
        "key": APPLIED_RULE,
        "name": "simple acceptance (ILAC-G8, no guard band)",
        "text": "a metric passes when its largest value over the ISO 9283 points P1…P9 is at most its limit; "
        "the uncertainty of the value is not taken into account",
        "note": note,
    }


def limits_text(limits: Mapping[str, float]) -> str:
    """``max APA ≤ 0.05 mm, max RPA ≤ 0.05 mm and max RP ≤ 0.05 mm``."""
    parts = [f"max {m} ≤ {fmt_limit(limits[f'max_{m}'])} mm" for m in METRICS]
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def conformity_statement(robot: str, v: Verdict, limits: Mapping[str, float]) -> str:
    """What the verdict states about ``robot`` (its name and serial), in one sentence."""
    judged = f"the acceptance limits {limits_text(limits)} (ISO 9283, after calibration)"
    if v.status == "PASS":
        return f"{robot} conforms to {judged}."
    if v.status == "FAIL":
        over = "; ".join(
            f"max {c.metric} is {fmt(c.value)} mm, over its limit {fmt_limit(c.limit)} mm"
            for c in v.checks
            if c.ok is False
        )
        return f"{robot} does not conform to {judged}: {over}."
    missing = ", ".join(c.metric for c in v.checks if c.ok is None) or "the after-calibration ISO 9283 run"
    return f"No statement of conformity yet: {missing} still to be measured, for {judged}."
