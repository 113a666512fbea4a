"""Which campaign folder a ``results/<name>/`` folder was made from: its record
(:data:`calib.store.paths.CAMPAIGN_RECORD`), written once, read at every run so that two folders
with the same ``name:`` never share results."""

from __future__ import annotations

from pathlib import Path

from calib.store.paths import CAMPAIGN_RECORD

__all__ = ["CAMPAIGN_RECORD", "campaign_key", "record_campaign", "recorded_campaign"]


def campaign_key(folder: Path | str) -> str:
    """The campaign folder as ``results/<name>/`` records it: resolved, and relative to the
    (resolved) working directory if it is below it, else absolute. So a project copied or moved
    as a whole, its campaign folders inside, keeps its record; a campaign folder moved on its
    own does not."""
    path, cwd = Path(folder).resolve(), Path.cwd().resolve()
    return (path.relative_to(cwd) if path.is_relative_to(cwd) else path).as_posix()


def recorded_campaign(results: Path | str) -> str | None:
    """The campaign folder (a :func:`campaign_key`) ``results`` (a ``results/<name>/`` folder)
    was made from, or None if it records none (new, or made before the record existed)."""
    try:
        text = (Path(results) / CAMPAIGN_RECORD).read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    text = text.removesuffix("\n")  # (only the newline record_campaign adds: a path may end in spaces)
    return text or None


def record_campaign(results: Path | str, folder: Path | str) -> Path:
    """Record in ``results`` that it is made from the campaign folder ``folder`` (atomically)."""
    from calib.files import write_text

    return write_text(f"{campaign_key(folder)}\n", Path(results) / CAMPAIGN_RECORD)
