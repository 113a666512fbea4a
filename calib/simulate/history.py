"""A robot's history: several campaigns of one physical robot, months apart, with planted drifts.

Every campaign of a history shares the robot (one true model, one serial) and the lab's set-up
(the tracker station, the nests on the links, the plate spots: the scenario's geometry is drawn
once from the history's seed); each campaign draws fresh measurement noise (its own seed,
:func:`campaign_seed`) and is dated :data:`INTERVAL_DAYS` after the one before.

A drift ``NAME=DELTA`` (in the parameter's unit, mm or deg) is added to the true model:

* ``step`` (the default): campaigns before ``step_at`` have the base truth, campaigns from
  ``step_at`` on have ``truth + DELTA`` (a knock, a part replaced);
* ``linear``: campaign ``i`` of ``n`` (0-based) has ``truth + DELTA · i / (n - 1)`` (wear), so
  the first campaign has none of it and the last all of it.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Mapping, Sequence
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from calib.iso.program import iso_program
from calib.model import Model
from calib.params import BY_NAME
from calib.simulate.scenario import DEFAULT_ISO, Scenario, make_scenario
from calib.simulate.sessions import START, SessionData, simulate_campaign, simulate_program
from calib.simulate.writer import write_campaign, write_session

__all__ = [
    "DRIFT_MODES",
    "INTERVAL_DAYS",
    "campaign_seed",
    "campaign_truths",
    "folder_name",
    "parse_drift",
    "write_history",
]

#: how the planted drifts enter the campaigns (module docstring)
DRIFT_MODES = ("step", "linear")
#: days between two campaigns of a history (about three months: a quarterly check)
INTERVAL_DAYS = 91
#: the calibrated ISO run is measured this long after its campaign's first shot
CALIBRATED_DELAY = timedelta(days=1)
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def parse_drift(text: str) -> tuple[str, float]:
    """``"l_12=0.1"`` → ``("l_12", 0.1)``; the name must be a model parameter.

    >>> parse_drift("l_12=0.1")
    ('l_12', 0.1)
    """
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep:
        raise ValueError(f"drift {text!r}: expected NAME=DELTA, e.g. l_12=0.1")
    if name not in BY_NAME:
        raise ValueError(f"drift {text!r}: no model parameter {name!r}")
    try:
        delta = float(value)
    except ValueError:
        raise ValueError(f"drift {text!r}: {value.strip()!r} is not a number") from None
    if not np.isfinite(delta):
        raise ValueError(f"drift {text!r}: the change must be finite")
    return name, delta


def campaign_seed(seed: int, index: int) -> int:
    """The noise seed of campaign ``index`` (0-based) of the history of ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def drift_fractions(n: int, mode: str, step_at: int) -> list[float]:
    """The share of each planted drift in campaigns ``0 … n-1`` (``step_at`` is 1-based).

    >>> drift_fractions(4, "step", 3)
    [0.0, 0.0, 1.0, 1.0]
    >>> drift_fractions(3, "linear", 2)
    [0.0, 0.5, 1.0]
    """
    if n < 1:
        raise ValueError(f"a history needs at least one campaign, got {n}")
    if mode == "step":
        if not 1 <= step_at <= n:
            raise ValueError(f"step at campaign {step_at}: must be between 1 and {n}")
        return [0.0 if i + 1 < step_at else 1.0 for i in range(n)]
    if mode == "linear":
        return [i / (n - 1) if n > 1 else 0.0 for i in range(n)]
    raise ValueError(f"drift mode {mode!r}: expected one of {', '.join(DRIFT_MODES)}")


def campaign_truths(
    truth: Model, drifts: Mapping[str, float], n: int, mode: str = "step", step_at: int | None = None
) -> list[Model]:
    """The true model of each of ``n`` campaigns: ``truth`` plus each drift's share.

    ``step_at`` (1-based) defaults to the campaign after the middle one (3 of 4).
    """
    at = n // 2 + 1 if step_at is None else step_at
    return [
        truth.replace(**{name: truth[name] + f * delta for name, delta in drifts.items()})
        for f in drift_fractions(n, mode, at)
    ]


def folder_name(serial: str, index: int) -> str:
    """The folder (and campaign name) of campaign ``index`` (0-based): ``<serial>-c01`` …,
    the serial with every run of characters other than letters, digits, ``.``, ``_``, ``-``
    replaced by ``_``."""
    safe = _UNSAFE.sub("_", serial).strip("._-") or "robot"
    return f"{safe}-c{index + 1:02d}"


def _shifted(session: SessionData, delta: timedelta) -> SessionData:
    """``session`` with every shot's time moved by ``delta`` (ISO 8601 text, empty kept empty)."""
    times = [(datetime.fromisoformat(t) + delta).isoformat() if t else t for t in session.tracker["time"]]
    return dataclasses.replace(session, tracker=session.tracker.assign(time=times))


def _calibrated_run(folder: Path, scenario: Scenario, start: datetime) -> None:
    """Identify ``folder`` as the pipeline does and run its calibrated ISO program on the truth."""
    from calib.campaign import read_campaign
    from calib.identify import identify

    campaign = read_campaign(folder)
    ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    program = iso_program(ident.calibrated, campaign.iso or {})
    write_session(folder, simulate_program(scenario, program, "iso/calibrated/s01", start=start))


def write_history(
    out: Path,
    serial: str,
    truth: Model,
    nominal: Model,
    nominal_path: Path,
    seed: int,
    n: int,
    drifts: Mapping[str, float] | Sequence[tuple[str, float]] = (),
    *,
    mode: str = "step",
    step_at: int | None = None,
    iso_cycles: int | None = None,
    calibrated: bool = True,
    interval_days: int = INTERVAL_DAYS,
) -> list[Path]:
    """Write ``n`` campaign folders of robot ``serial`` under ``out`` (``<serial>-c01`` …).

    Parameters
    ----------
    truth : the robot's true model before any drift.
    nominal, nominal_path : the nominal model the controller commands with, and its file
        (copied into every folder).
    seed : the history's seed (the lab's geometry; each campaign's noise from :func:`campaign_seed`).
    drifts : parameter name → total change (mm or deg), as :func:`campaign_truths` applies it.
    iso_cycles : cycles of every ISO run (None: the reference design's 30).
    calibrated : also measure the calibrated model's ISO run (``iso/calibrated/s01``), a day
        after each campaign, so that each campaign has an acceptance verdict.

    Returns
    -------
    list of Path
        The campaign folders, oldest first.
    """
    drifts = dict(drifts)
    iso = dict(DEFAULT_ISO) if iso_cycles is None else {**DEFAULT_ISO, "cycles": int(iso_cycles)}
    base = make_scenario(truth, seed, iso=iso)
    folders = []
    for i, true in enumerate(campaign_truths(truth, drifts, n, mode, step_at)):
        scenario = dataclasses.replace(base, truth=true, seed=campaign_seed(seed, i))
        delta = timedelta(days=interval_days * i)
        sessions = [_shifted(s, delta) for s in simulate_campaign(scenario, nominal)]
        folder = Path(out) / folder_name(serial, i)
        write_campaign(folder, scenario, sessions, nominal_path)
        # a JSON string is a YAML double-quoted scalar: the serial stays text whatever it holds
        with (folder / "campaign.yaml").open("a", encoding="utf-8") as f:
            f.write(f"robot_serial: {json.dumps(serial)}\n")
        if calibrated:
            _calibrated_run(folder, scenario, START + delta + CALIBRATED_DELAY)
        folders.append(folder)
    return folders
