"""Write simulated sessions as a docs/CAMPAIGN.md folder, byte-stable for a given input."""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path

import pandas as pd

from calib.plan.programs import LOG_DECIMALS
from calib.simulate.scenario import Scenario
from calib.simulate.sessions import SessionData

#: decimals per column in the exports (0.1 μm for positions, 1e-6 deg/mm for joints)
DECIMALS = {
    "x": 4,
    "y": 4,
    "z": 4,
    "sigma": 4,
    "cmd_x": 4,
    "cmd_y": 4,
    "cmd_z": 4,
    **{f"q{k}": LOG_DECIMALS for k in range(1, 7)},
}
TRACKER_HEADER = (
    "# Laser tracker export (simulated campaign)\n"
    "# instrument: FARO ION\n# units: mm\n# air temperature 20.0 C, pressure 1013 hPa\n"
)


def format_table(df: pd.DataFrame) -> str:
    """CSV text with a fixed number of decimals per column and ``\\n`` line ends.

    A missing value outside the decimal columns (the ``pose`` of a reference shot) is an empty cell.
    """
    cols = []
    for name in df.columns:
        values = df[name]
        if name in DECIMALS:
            cols.append([f"{v:.{DECIMALS[name]}f}" for v in values.to_numpy(dtype=float)])
        else:
            cols.append(["" if pd.isna(v) else str(v) for v in values])
    lines = [",".join(df.columns)] + [",".join(row) for row in zip(*cols)]
    return "\n".join(lines) + "\n"


def write_session(folder: Path, session: SessionData) -> list[Path]:
    """Write ``<key>.tracker.csv`` (and ``<key>.robot.csv``) under ``folder``."""
    stem = folder / session.key
    stem.parent.mkdir(parents=True, exist_ok=True)
    tracker = stem.with_name(stem.name + ".tracker.csv")
    tracker.write_text(TRACKER_HEADER + format_table(session.tracker))
    written = [tracker]
    if session.robot is not None:
        robot = stem.with_name(stem.name + ".robot.csv")
        robot.write_text(format_table(session.robot))
        written.append(robot)
    return written


def campaign_yaml(scenario: Scenario, name: str) -> str:
    """campaign.yaml text for a simulated campaign (docs/CAMPAIGN.md layout)."""

    def seq(values: Iterable[object]) -> str:
        return "[" + ", ".join(str(v) for v in values) + "]"

    nests = "\n".join(
        f"  {m}: {{" + ", ".join(f"{link}: {seq(names)}" for link, names in links.items()) + "}"
        for m, links in scenario.layout.items()
    )
    t: Mapping[str, object] = scenario.targets
    iso: Mapping[str, object] = scenario.iso
    return (
        f"name: {name}\nrobot: MedRUE\nmodel: nominal.yaml\nunits: {{length: mm, angle: deg}}\n"
        f"smr_diameter: {scenario.smr_diameter}\n"
        'tracker: {make: FARO, model: ION, serial: "SIM-0001"}\n'
        'tracker_export: {delimiter: ",", decimal: "."}\n'
        f'targets: {{world: {seq(t["world"])}, plate: "{t["plate"]}", origin: {t["origin"]}, '  # type: ignore[arg-type]
        f"base: {t['base']}, tool: {t['tool']}}}\n"
        f"nests:\n{nests}\n"
        f"iso:\n  centre: {seq(iso['centre'])}\n  half_size: {seq(iso['half_size'])}\n"  # type: ignore[arg-type]
        f"  cycles: {iso['cycles']}\n  gamma: {iso['gamma']}\n"
    )


def write_campaign(
    folder: Path, scenario: Scenario, sessions: Iterable[SessionData], nominal_path: Path, name: str | None = None
) -> None:
    """Write a whole campaign folder: campaign.yaml, a copy of the nominal model, the sessions."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "campaign.yaml").write_text(campaign_yaml(scenario, name or folder.name))
    shutil.copyfile(nominal_path, folder / "nominal.yaml")
    for session in sessions:
        write_session(folder, session)
