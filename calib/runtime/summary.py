"""The lines a run ends with: per campaign, its outcome, before → after, the verdict, where to look.

Printed by the Snakefile's ``onsuccess`` and ``onerror`` handlers (so by every run that did
something, a ``--config campaign=`` run included, and by a run in which a job failed: with
``--keep-going`` the other campaigns go on and the summary says how each ended) from the
artifacts the run left, e.g.::

    3 campaigns: 2 done, 1 failed
    fixture: PASS  max APA 31.905 → 0.004 mm, RPA 8.101 → 0.003 mm, RP 0.026 → 0.026 mm
      report     reports/fixture/report.html
      recording  reports/fixture/campaign.rrd
    broken: FAILED at ingest (joints/m1_q2)
      log        logs/broken/ingest/joints/m1_q2.log
    other: not run (stopped before its report; run again to finish it)

A campaign is *failed* when one of its jobs failed in this run, *done* when its report is
there (after a failed run, the Snakefile's ``onerror`` first removes every output whose
inputs changed, so a report still there is current), and *not run* otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from calib.artifact import read_table
from calib.campaign.layout import ISO_MODELS
from calib.iso.acceptance import (
    FAIL,
    INCONCLUSIVE,
    METRICS,
    Verdict,
    acceptance_limits,
    acceptance_rule,
    verdict,
    worst,
)
from calib.runtime.campaign_jobs import inner_failures
from calib.store.paths import in_results, iso_path, verdict_path

__all__ = ["DONE", "FAILED", "NOT_RUN", "Failure", "campaign_summary", "failures", "fleet_summary", "format_change"]

#: a campaign's outcome in a run
DONE, FAILED, NOT_RUN = "done", "failed", "not run"


@dataclass(frozen=True)
class Failure:
    """A job that failed: its campaign, its stage (the rule), what it was for, its log file.

    Attributes
    ----------
    campaign : the campaign's name (the ``c`` wildcard).
    stage : the rule's name (ingest, world, axes, …).
    detail : the job's other wildcards (the session key, mechanism or ISO model), or "".
    log : its log file, or None for a rule without one.
    """

    campaign: str
    stage: str
    detail: str
    log: str | None


def failures(jobs: Iterable[tuple[str, Mapping[str, str], Iterable[str]]]) -> list[Failure]:
    """:class:`Failure` of each failed job given as ``(rule, wildcards, log files)``; a job of no
    campaign (no ``c`` wildcard: a robot's history, the index) has campaign "".

    >>> failures([("ingest", {"c": "b", "key": "joints/m1_q2"}, ["logs/b/ingest/joints/m1_q2.log"])])
    [Failure(campaign='b', stage='ingest', detail='joints/m1_q2', log='logs/b/ingest/joints/m1_q2.log')]
    """
    out = []
    for rule, wildcards, logs in jobs:
        if rule == "all":
            continue
        detail = ", ".join(str(v) for k, v in sorted(wildcards.items()) if k != "c")
        log = next(iter(logs), None)
        campaign = str(wildcards.get("c", ""))
        if rule == CAMPAIGN_RULE and log is not None:
            # a campaign's own run (calib.runtime.campaign_jobs): its failed stages, as its log sums them up
            inner = [
                Failure(campaign, *_stage_and_detail(stage), stage_log) for stage, stage_log in inner_failures(log)
            ]
            if inner:
                out += inner
                continue
        out.append(Failure(campaign, str(rule), detail, None if log is None else str(log)))
    return sorted(out, key=lambda f: (f.campaign, f.stage, f.detail))


#: the rule of a campaign run as one job (workflow/rules/campaign.smk)
CAMPAIGN_RULE = "campaign_run"


def _stage_and_detail(text: str) -> tuple[str, str]:
    """``"ingest (joints/m1_q2)"`` -> ``("ingest", "joints/m1_q2")``."""
    stage, _, rest = text.partition(" (")
    return stage, rest[:-1] if rest.endswith(")") else rest


def format_change(before: float, after: float) -> str:
    """``31.905 → 0.004 mm``; ``—`` for a figure not measured.

    >>> format_change(31.9049, 0.00412)
    '31.905 → 0.004 mm'
    >>> format_change(float("nan"), 0.004)
    '— → 0.004 mm'
    """
    return f"{_mm(before)} → {_mm(after)} mm"


def _mm(value: float) -> str:
    return "—" if not math.isfinite(value) else f"{value:.3f}"


def campaign_summary(name: str, results: Path, reports: Path, acceptance: Mapping[str, float] | None) -> list[str]:
    """The summary lines of campaign ``name`` from ``results/<name>`` and ``reports/<name>``.

    Parameters
    ----------
    name : the campaign's name.
    results, reports : the ``results/`` and ``reports/`` folders of the project.
    acceptance : campaign.yaml's ``acceptance`` (None: the defaults).
    """
    found = {m: Path(in_results(results, iso_path(name, m))) for m in ISO_MODELS}
    tables = {m: read_table(p) for m, p in found.items() if p.is_file()}
    before, after = (worst(tables[m]) if m in tables else None for m in ISO_MODELS)
    path = Path(in_results(results, verdict_path(name)))
    if path.is_file():  # the verdict stage's: the rule, U, and whether the run is of the current program
        result = Verdict.from_table(read_table(path, "verdict"))
    else:
        result = verdict(tables.get("calibrated"), acceptance_limits(acceptance), acceptance_rule(acceptance))
    nan = dict.fromkeys(METRICS, float("nan"))
    b, a = before or nan, after or nan
    figures = ", ".join(f"{m} {format_change(b[m], a[m])}" for m in METRICS)
    lines = [f"{name}: {result.status}  max {figures}"]
    if after is None:
        lines.append("  the after-calibration ISO run (iso/calibrated/) is still to be measured")
    elif result.reason:
        lines.append(f"  {result.reason}")
    else:
        over = [f"{c.metric} {c.value:.3f} − U {c.U:.3f} > {c.limit:g} mm" for c in result.checks if c.state == FAIL]
        unsure = [
            f"{c.metric} {c.value:.3f} ± {c.U:.3f} against {c.limit:g} mm"
            for c in result.checks
            if c.state == INCONCLUSIVE
        ]
        if over:
            lines.append("  over the acceptance limits: " + ", ".join(over))
        if unsure:
            lines.append(f"  cannot be told within U ({result.rule} rule): " + ", ".join(unsure))
    for label, path in (("report", reports / name / "report.html"), ("recording", reports / name / "campaign.rrd")):
        if path.is_file():
            lines.append(f"  {label:<10} {path.as_posix()}")
    return lines


def outcome(name: str, reports: Path, failed: Iterable[Failure]) -> str:
    """:data:`FAILED` if a job of ``name`` is in ``failed``, :data:`DONE` if its report is
    there, else :data:`NOT_RUN`."""
    if any(f.campaign == name for f in failed):
        return FAILED
    return DONE if (reports / name / "report.html").is_file() else NOT_RUN


def fleet_summary(
    campaigns: Mapping[str, Mapping[str, float] | None],
    results: Path,
    reports: Path,
    failed: Iterable[Failure] = (),
) -> list[str]:
    """The summary of a run over ``campaigns`` (name → campaign.yaml's ``acceptance``).

    A count line (only for more than one campaign or any not done), then per campaign, by
    name: a done one's :func:`campaign_summary`; a failed one's stage and what it was for,
    and the log of each failed job; a campaign not run, one line. Then each failed job of no
    campaign (a robot's history, the index) and the fleet's index (``reports/index.html``) if
    it is there.
    """
    failed = list(failed)
    outcomes = {name: outcome(name, reports, failed) for name in sorted(campaigns)}
    counts = {o: sum(1 for v in outcomes.values() if v == o) for o in (DONE, FAILED, NOT_RUN)}
    lines = []
    if len(outcomes) > 1 or counts[DONE] != len(outcomes):
        shown = ", ".join(f"{n} {o}" for o, n in counts.items() if n)
        noun = "campaign" if len(outcomes) == 1 else "campaigns"
        lines.append(f"{len(outcomes)} {noun}: {shown}")
    for name, result in outcomes.items():
        if result == DONE:
            lines += campaign_summary(name, results, reports, campaigns[name])
        elif result == FAILED:
            mine = [f for f in failed if f.campaign == name]
            stages = "; ".join(f"{f.stage} ({f.detail})" if f.detail else f.stage for f in mine)
            lines.append(f"{name}: FAILED at {stages}")
            lines += [f"  {'log':<10} {f.log}" for f in mine if f.log]
        else:
            lines.append(f"{name}: not run (stopped before its report; run again to finish it)")
    for f in failed:
        if not f.campaign:  # a robot's history or the index
            lines.append(f"{f.stage} ({f.detail}): FAILED" if f.detail else f"{f.stage}: FAILED")
            if f.log:
                lines.append(f"  {'log':<10} {f.log}")
    index = reports / "index.html"
    if index.is_file():
        lines.append(f"{'index':<12}{index.as_posix()}")
    return lines
