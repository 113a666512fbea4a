"""The verdict's decision rule and the statement of conformity: the one place of their words.

The verdict is the verdict stage's (``results/<c>/verdict.parquet``: :mod:`calib.iso.acceptance`
decided it, with the rule campaign.yaml's ``acceptance.rule`` names); this module says which
rule it applied and what the verdict states. Every page that names the rule (the summary, the
certificate, the method) shows :func:`decision_rule` through the one template block
``rule.html.j2``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from calib.iso.acceptance import (
    FAIL,
    INCONCLUSIVE,
    METRICS,
    PASS,
    Verdict,
    acceptance_limits,
    acceptance_rule,
    verdict,
)
from calib.report import CampaignResults
from calib.report.formatting import fmt, fmt_limit

#: each rule's name and what it means, in words
RULE_WORDS = {
    "guarded": (
        "guarded acceptance (ILAC-G8, a guard band of U)",
        "a metric passes only where its value plus its expanded uncertainty U (k = 2) is within the limit at "
        "every ISO 9283 point P1…P9, fails where its value minus U is over the limit at one of them, and is "
        "otherwise inconclusive: the measurement cannot tell",
    ),
    "simple": (
        "simple acceptance (ILAC-G8, no guard band)",
        "a metric passes when its largest value over the ISO 9283 points P1…P9 is at most its limit; the "
        "uncertainty of the value is not taken into account (campaign.yaml's acceptance.rule: simple)",
    ),
}


def campaign_verdict(res: CampaignResults) -> tuple[Verdict, dict[str, float]]:
    """The verdict stage's verdict on the after-calibration ISO run, and its limits. Without the
    verdict stage's table the report states none (PENDING): it never judges the figures itself."""
    acceptance = res.config.get("acceptance")
    limits = acceptance_limits(acceptance)
    if res.verdict is not None:
        return res.verdict, limits
    return verdict(None, limits, acceptance_rule(acceptance)), limits


def decision_rule(config: Mapping[str, Any], applied: str | None = None) -> dict[str, Any]:
    """The rule the verdict applied (``applied``, else campaign.yaml's), in words."""
    key = applied or acceptance_rule(config.get("acceptance"))
    name, text = RULE_WORDS[key]
    return {"key": key, "name": name, "text": text, "note": None}


def limits_text(limits: Mapping[str, float]) -> str:
    """``max APA ≤ 0.05 mm, max RPA ≤ 0.05 mm and max RP ≤ 0.05 mm``."""
    parts = [f"max {m} ≤ {fmt_limit(limits[f'max_{m}'])} mm" for m in METRICS]
    return ", ".join(parts[:-1]) + " and " + parts[-1]


def _with_u(c) -> str:
    return f"max {c.metric} is {fmt(c.value)} ± {fmt(c.U)} mm (at {c.point})"


def conformity_statement(robot: str, v: Verdict, limits: Mapping[str, float]) -> str:
    """What the verdict states about ``robot`` (its name and serial), in one sentence."""
    judged = f"the acceptance limits {limits_text(limits)} (ISO 9283, after calibration)"
    if v.status == PASS:
        return f"{robot} conforms to {judged}."
    if v.status == FAIL:
        over = "; ".join(f"{_with_u(c)}, over its limit {fmt_limit(c.limit)} mm" for c in v.checks if c.state == FAIL)
        return f"{robot} does not conform to {judged}: {over}."
    if v.status == INCONCLUSIVE:
        unsure = "; ".join(
            f"{_with_u(c)} against its limit {fmt_limit(c.limit)} mm" for c in v.checks if c.state == INCONCLUSIVE
        )
        return (
            f"No statement of conformity can be made for {robot} against {judged}: {unsure}, so the measurement "
            "cannot tell (a tracker of smaller uncertainty, or more cycles, would)."
        )
    why = v.reason or "the after-calibration ISO 9283 run is still to be measured"
    return f"No statement of conformity yet for {judged}: {why}."
