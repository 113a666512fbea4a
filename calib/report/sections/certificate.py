"""The report's identity: its ID, the raw input files with their SHA-256, the air's conditions.

Read from the provenance records of the artifacts the report was given
(:func:`calib.artifact.read_provenance`); nothing here is computed again.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from calib import artifact
from calib.conditions import Conditions
from calib.conditions import combine as combine_conditions
from calib.report import CampaignResults

#: hex digits of the report ID (a SHA-256 prefix: 48 bits, no collision between one lab's reports)
REPORT_ID_DIGITS = 12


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
