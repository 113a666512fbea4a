"""Outputs made from data that has since changed: found by their provenance, and removed.

Every Parquet artifact records the SHA-256 of the files it was made from. An artifact is
stale when one of those files has changed, is gone, or is itself stale; the model file, the
ISO program, the report and the recording are stale with the artifacts they come from. A
temporary file whose writer was killed before its rename (:func:`calib.files.leftover`) is
never current.
When a run fails half-way, snakemake leaves the outputs it did not get to as they were:
next to changed inputs they would look current. :func:`remove_stale` takes them away, so that
what is left is either current or absent. The workflow calls it when a run fails (and when a
campaign folder cannot even be read); ``python -m calib.runtime.stale`` runs it by hand.
"""

from __future__ import annotations

import argparse
import functools
import os
from collections.abc import Iterable
from pathlib import Path

from calib import artifact
from calib.files import TEMPORARY, leftover
from calib.runtime.campaign_jobs import RECORD as RUN_RECORD
from calib.store.paths import CAMPAIGN_RECORD, REPORTS, RESULTS, below_campaign, model_paths, program_path

#: outputs without provenance of their own -> the artifact (relative to results/<c>/) they follow
_FOLLOWERS = {
    below_campaign(model_paths("c")["model"]): below_campaign(model_paths("c")["parameters"]),
    below_campaign(program_path("c")): below_campaign(model_paths("c")["parameters"]),
    below_campaign(model_paths("c")["geometric"]): below_campaign(model_paths("c")["parameters"]),
}


@functools.cache
def _digest(path: str) -> str | None:
    try:
        return artifact.file_sha256(path)
    except OSError:
        return None


def _record(path: Path) -> dict | None:
    try:
        return artifact.read_provenance(path)
    except (OSError, ValueError):  # unreadable or not an artifact: cannot vouch for it
        return None


def stale_outputs(project: Path | str = ".", campaigns: Iterable[str] | None = None) -> list[Path]:
    """Every output under ``results/`` and ``reports/`` of ``project`` that is not current.

    Input paths in the provenance are relative to the project (the workflow's working
    directory) or absolute. ``campaigns`` limits the search to ``results/<name>/`` and
    ``reports/<name>/`` of those names (a run of one campaign: others may be being made at the
    same time by runs of their own, calib.runtime.campaign_jobs); None: every campaign.
    """
    project = Path(project)
    _digest.cache_clear()
    if campaigns is None:
        found = (project / RESULTS).rglob("*.parquet")
    else:
        found = (p for name in campaigns for p in (project / RESULTS / name).rglob("*.parquet"))
    # a temporary file is a write in progress, or (its writer gone) a leftover: below
    artifacts = sorted(p for p in found if not TEMPORARY.match(p.name))
    records = {p: _record(p) for p in artifacts}
    stale: set[Path] = {p for p, r in records.items() if r is None}
    stale_resolved = {p.resolve() for p in stale}
    changed = True
    while changed:  # an artifact made from a stale one is stale: iterate to the fixed point
        changed = False
        for path, record in records.items():
            if path in stale or record is None:
                continue
            for name, digest in record["inputs"].items():
                source = Path(name) if Path(name).is_absolute() else project / name
                if source.resolve() in stale_resolved or _digest(str(source)) != digest:
                    stale.add(path)
                    stale_resolved.add(path.resolve())
                    changed = True
                    break
    out = set(stale)
    folders = (project / RESULTS).glob("*") if campaigns is None else (project / RESULTS / n for n in campaigns)
    for campaign in sorted(p for p in folders if p.is_dir()):
        # a write cut short (kill -9) leaves its hidden temporary file: never current
        reports = project / REPORTS / campaign.name
        out.update(p for top in (campaign, reports) if top.is_dir() for p in top.rglob(".*") if leftover(p))
        for follower, leader in _FOLLOWERS.items():
            f, lead = campaign / follower, campaign / leader
            if f.exists() and (not lead.exists() or lead in stale or f.stat().st_mtime < lead.stat().st_mtime - 1):
                out.add(f)
        if reports.is_dir():
            # (the record of the campaign folder is written once, not made from data)
            # (nor is the record of a campaign's job, written after its report: calib.runtime.campaign_jobs)
            made = [
                p
                for p in campaign.rglob("*")
                if p.is_file() and p.name not in (CAMPAIGN_RECORD, RUN_RECORD) and not TEMPORARY.match(p.name)
            ]
            bad = any(p in out for p in made) or not made
            for report in (p for p in reports.iterdir() if p.is_file() and not TEMPORARY.match(p.name)):
                if bad or any(p.stat().st_mtime > report.stat().st_mtime + 1 for p in made):
                    out.add(report)
    return sorted(out)


def remove_stale(project: Path | str = ".", campaigns: Iterable[str] | None = None) -> list[Path]:
    """Delete :func:`stale_outputs` (of ``campaigns``, None: all); returns what was removed."""
    removed = []
    for path in stale_outputs(project, campaigns):
        try:
            os.unlink(path)
            removed.append(path)
        except FileNotFoundError:
            pass
    return removed


def describe(removed: Iterable[Path], project: Path | str = ".") -> str:
    names = [os.path.relpath(p, project) for p in removed]
    if not names:
        return ""
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return (
        f"removed {len(names)} output(s) made from data that has changed since, which this run did not get to "
        f"remake: {shown}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m calib.runtime.stale", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("project", nargs="?", default=".", help="the project folder (default: .)")
    parser.add_argument("--dry-run", action="store_true", help="list them, remove nothing")
    args = parser.parse_args(argv)
    if args.dry_run:
        for p in stale_outputs(args.project):
            print(os.path.relpath(p, args.project))
        return 0
    print(describe(remove_stale(args.project), args.project) or "nothing stale")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
