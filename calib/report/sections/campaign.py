"""The campaign's facts and its sessions (``campaign.html.j2``): shots, poses, tracker
stations, dates."""

from __future__ import annotations

from typing import Any

import pandas as pd
from markupsafe import Markup

from calib.campaign import LENGTH_TO_MM, key_folder, pose_rows
from calib.report import CampaignResults
from calib.report.formatting import finite, fmt, render

#: how a session's tracker station reads in the report
STATION_WORDS = {
    "defines": "defines the world frame",
    "same": "same station",
    "registered": "registered",
    "assumed": "assumed unmoved",
}


def _times(df: pd.DataFrame, utc: bool = False) -> pd.Series:
    """The session's shot times (``time`` column, ISO 8601), unparsable and empty ones left out."""
    if "time" not in df.columns:
        return pd.Series([], dtype="datetime64[ns]")
    t = df["time"].astype(object)
    t = t[t.notna()].astype(str).str.strip()
    t = t[t != ""]
    try:
        parsed = pd.to_datetime(t, errors="coerce", format="ISO8601", utc=utc)
    except (ValueError, TypeError):  # mixed UTC offsets
        parsed = pd.to_datetime(t, errors="coerce", format="ISO8601", utc=True)
    return parsed.dropna()


def session_times(res: CampaignResults) -> dict[str, pd.Series]:
    """Shot times per session; all in UTC as soon as one session's times carry an offset."""
    times = {k: _times(df) for k, df in res.sessions.items()}
    if any(getattr(t.dt, "tz", None) is not None for t in times.values() if len(t)):
        times = {k: _times(df, utc=True) for k, df in res.sessions.items()}
    return times


def shot_times(res: CampaignResults) -> pd.Series:
    """Every shot's time over the sessions (:func:`session_times`), empty when none has one."""
    times = [t for t in session_times(res).values() if not t.empty]
    return pd.concat(times) if times else pd.Series([], dtype="datetime64[ns]")


def first_and_last(t: pd.Series) -> tuple[str, str]:
    """The first and last time, "—" for none."""
    if t.empty:
        return "—", "—"
    zone = " UTC" if getattr(t.dt, "tz", None) is not None else ""
    return t.min().strftime("%Y-%m-%d %H:%M:%S") + zone, t.max().strftime("%Y-%m-%d %H:%M:%S") + zone


def campaign_facts(res: CampaignResults) -> list[tuple[str, str, bool]]:
    """The facts table: (label, value, shown as code?) per row."""
    cfg = res.config
    tracker = cfg.get("tracker", {}) or {}
    units = cfg.get("units", {}) or {}
    length = str(units.get("length", "mm"))
    first, last = first_and_last(shot_times(res))
    smr = cfg.get("smr_diameter")
    smr_text = f"{smr} {length}" if smr is not None else "—"
    if finite(smr) and length != "mm" and length in LENGTH_TO_MM:
        smr_text += f" ({fmt(float(smr) * LENGTH_TO_MM[length], 3)} mm)"  # type: ignore[arg-type]
    n_shots = sum(len(df) for df in res.sessions.values())
    angle = str(units.get("angle", "deg"))
    return [
        ("Campaign", res.name, False),
        ("Robot", str(cfg.get("robot", "")), False),
        ("Laser tracker", " ".join(str(tracker.get(k, "")) for k in ("make", "model")).strip() or "—", False),
        ("Tracker serial", str(tracker.get("serial", "")) or "—", False),
        ("SMR diameter", smr_text, False),
        ("Units of the raw files", f"length {length}, angle {angle} (all tables below: mm and degrees)", False),
        ("Nominal model", str(cfg.get("model", "")), True),
        ("Measured", f"{first} → {last}", False),
        ("Sessions / shots", f"{len(res.sessions)} sessions, {n_shots} shots", False),
        ("Campaign folder", str(res.root), True),
    ]


def session_rows(res: CampaignResults) -> list[dict[str, Any]]:
    """One row per session: shots, poses, targets, reference shots, tracker station, dates."""
    times = session_times(res)
    rows = []
    for key, df in res.sessions.items():
        at_poses = pose_rows(df)  # reference shots (world nests, no robot pose) counted apart
        station = res.stations.get(key)
        first, last = first_and_last(times[key])
        rows.append(
            {
                "key": key,
                "kind": str(df["kind"].iloc[0]) if "kind" in df.columns and len(df) else key_folder(key),
                "shots": len(df),
                "poses": at_poses["pose"].nunique() if "pose" in df.columns else 0,
                "targets": at_poses["target"].nunique() if "target" in df.columns else 0,
                "reference": len(df) - len(at_poses),
                "station": STATION_WORDS.get(station.status, station.status) if station is not None else "—",
                "moved": fmt(station.offset, 3) if station is not None and station.registered else "—",
                "first": first,
                "last": last,
            }
        )
    return rows


def campaign_data(res: CampaignResults) -> dict[str, Any]:
    """What ``campaign.html.j2`` shows: facts, sessions, the sessions whose station is assumed."""
    return {
        "facts": campaign_facts(res),
        "sessions": session_rows(res),
        "assumed": [k for k, st in res.stations.items() if st.status == "assumed"],
    }


def facts_section(res: CampaignResults) -> Markup:
    """The campaign's facts and its sessions (shots, poses, dates), as HTML."""
    return render("campaign.html.j2", campaign=campaign_data(res))
