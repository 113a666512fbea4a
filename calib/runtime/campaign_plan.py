"""How a run plans many campaigns: one job per campaign, which runs that campaign's stages in a
Snakemake run of its own (:mod:`calib.runtime.campaign_jobs`, ``workflow/rules/campaign.smk``).

Snakemake's cost per job and file would otherwise make the plan of 100 campaigns take 10 s.
Light on purpose: the workflow reads it at every parse.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from calib.store.paths import campaign_record, report_paths

__all__ = [
    "AUTO_CAMPAIGN_JOBS",
    "campaign_settings",
    "campaign_targets",
    "forget_incomplete_records",
    "use_campaign_jobs",
]

#: ``campaign_jobs: auto`` plans one job per campaign from this many campaigns on (docs/FLEET.md)
AUTO_CAMPAIGN_JOBS = 11


def use_campaign_jobs(config: Mapping[str, Any], n_campaigns: int) -> bool:
    """Whether this run plans one job per campaign: ``campaign_jobs: campaigns``, or ``auto``
    with :data:`AUTO_CAMPAIGN_JOBS` campaigns or more, never for ``--config campaign=<folder>``.

    >>> use_campaign_jobs({"campaign_jobs": "auto", "campaign": None}, 11)
    True
    >>> use_campaign_jobs({"campaign_jobs": "auto", "campaign": "raw/x"}, 11)
    False
    """
    mode = config["campaign_jobs"]
    if mode == "auto":
        return not config.get("campaign") and n_campaigns >= AUTO_CAMPAIGN_JOBS
    return mode == "campaigns"


def campaign_targets(c: str) -> list[str]:
    """What a campaign's own run makes: its results, report and recording (not the fleet's
    pages, which the fleet run makes from every campaign)."""
    return ["all_results", *report_paths(c).values()]


def campaign_settings(config: Mapping[str, Any]) -> dict[str, Any]:
    """The workflow settings a campaign's own run gets: all but which campaigns and how, and
    replace_results, which the fleet run has done at its parse."""
    return {k: v for k, v in config.items() if k not in ("campaign", "campaign_jobs", "replace_results")}


def forget_incomplete_records(campaigns: Iterable[str], outputs: Callable[[str], Iterable[str]]) -> None:
    """Remove the record of a campaign whose outputs are not all there (a report deleted,
    results removed as stale), so that its job runs again; a record is bookkeeping, never data."""
    for c in campaigns:
        record = Path(campaign_record(c))
        if record.is_file() and not all(os.path.exists(p) for p in outputs(c)):
            record.unlink()
