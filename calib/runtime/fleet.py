"""The fleet's pages: which robots there are, and which campaigns' results are here besides
this run's (docs/FLEET.md). Read by ``workflow/rules/common.smk`` at every parse."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from pathlib import Path

from snakemake.exceptions import WorkflowError

from calib.messages import clean, quote
from calib.runtime.campaigns import CampaignInfo
from calib.runtime.inputs import plain_files
from calib.store.paths import INDEX, RESERVED_NAMES, RESULTS, serial_slug
from calib.store.records import CAMPAIGN_RECORD, recorded_campaign

__all__ = ["find_robots", "fleet_templates", "other_campaigns"]


def find_robots(campaigns: Mapping[str, CampaignInfo]) -> dict[str, tuple[str, list[str]]]:
    """slug -> (robot_serial, [campaign names]) of the campaigns that give a serial.

    Stops before any job if a campaign's name is reserved for the fleet's outputs, or if two
    different serials would share a file name."""
    robots: dict[str, tuple[str, list[str]]] = {}
    for name, info in campaigns.items():
        if name in RESERVED_NAMES:
            raise WorkflowError(
                f"{clean(info.campaign_yaml, newlines=False)}: name {quote(name)} is reserved "
                f"(results/fleet/, reports/robots/, {INDEX} and logs/index.log belong to the fleet's outputs); "
                "set another `name:`"
            )
        serial = info.config.get("robot_serial")
        if serial is None:
            continue
        slug = serial_slug(serial)
        known, members = robots.setdefault(slug, (serial, []))
        if known != serial:
            raise WorkflowError(
                f"robot serials {quote(known)} and {quote(serial)} both give the file name {slug!r}: change one of them"
            )
        members.append(name)
    return dict(sorted(robots.items()))


def other_campaigns(
    processed: Mapping[str, CampaignInfo], load: Callable[[str], CampaignInfo]
) -> dict[str, CampaignInfo]:
    """name -> CampaignInfo of the campaigns this run does not process (``processed``) whose
    results are here and whole: results/<name>/ records a campaign folder that is still there
    and readable (by ``load``), and every file the fleet's pages read of it exists. The fleet's
    pages are made from these and this run's campaigns, so that a run of one campaign keeps
    its robot's history and the index whole (docs/FLEET.md). Their files are sources here (the
    wildcard c allows only this run's campaigns): nothing of theirs is re-made."""
    others = {}
    for record in sorted(Path(RESULTS).glob(f"*/{CAMPAIGN_RECORD}")):
        name = record.parent.name
        folder = recorded_campaign(record.parent)
        if name in processed or name in RESERVED_NAMES or folder is None or not Path(folder).is_dir():
            continue
        try:
            info = load(folder)
        except WorkflowError:
            continue
        if info.name == name and all(Path(f).is_file() for f in plain_files(name, info)):
            others[name] = info
    return others


def fleet_templates(calib: Path) -> str:
    """The version of the fleet pages' templates: history*.j2 and index*.j2 of the package's
    report/templates and the files they include (macros.html.j2, report.css). The stage_code of
    these rules does not cover them (calib.runtime.codehash gives the templates folder to the campaign
    report's module only), so it is a setting of its own."""
    folder = Path(calib) / "report" / "templates"
    files = sorted(
        {*folder.glob("history*.j2"), *folder.glob("index*.j2"), folder / "macros.html.j2", folder / "report.css"}
    )
    digest = hashlib.sha256()
    for f in files:
        digest.update(b"\0".join([f.name.encode(), f.read_bytes(), b""]))
    return digest.hexdigest()[:16]
