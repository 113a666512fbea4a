"""Values no laser tracker or MedRUE can give stop the reader, naming the file, the line and the
likely cause: a coordinate beyond any tracker's range (an offset added, the wrong units.length),
a joint beyond a turn (units.angle not the log's unit). Issue 16's unclear messages."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from calib.campaign import CampaignError, read_campaign
from calib.campaign.ranges import JOINT_RANGE, TRACKER_RANGE
from tests.support.paths import FIXTURE


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    dest = tmp_path / "fixture"
    shutil.copytree(FIXTURE, dest, ignore=shutil.ignore_patterns("iso", "validate"))
    return dest


def _add_to_column(path: Path, column: str, offset: float) -> int:
    """Add ``offset`` to ``column`` on every data row; the first data row's line number."""
    lines = path.read_text().splitlines()
    header_at = next(i for i, x in enumerate(lines) if x and not x.startswith("#"))
    k = lines[header_at].split(",").index(column)
    for i in range(header_at + 1, len(lines)):
        fields = lines[i].split(",")
        fields[k] = f"{float(fields[k]) + offset:.4f}"
        lines[i] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    return header_at + 2


def test_the_limits_are_what_the_instruments_allow() -> None:
    assert TRACKER_RANGE == 200_000.0 and JOINT_RANGE == 360.0


def test_an_offset_of_a_million_names_the_file_and_line(folder: Path) -> None:
    line = _add_to_column(folder / "joints" / "m2_q4.tracker.csv", "x", 1e6)
    with pytest.raises(CampaignError) as info:
        read_campaign(folder)
    (problem,) = [p for p in info.value.problems if "m2_q4.tracker.csv" in p]
    assert re.fullmatch(
        rf".*joints/m2_q4\.tracker\.csv line {line}: x = 9\d{{5}} mm is further from the tracker than any "
        r"laser tracker measures \(200 m; \d+ of \d+ shots\): an offset added to the coordinates, or units\.length "
        r"\('mm' in campaign\.yaml\) not the export's\?",
        problem,
    ), problem


def test_degrees_declared_as_radians_name_units_angle(folder: Path) -> None:
    config = folder / "campaign.yaml"
    config.write_text(config.read_text().replace("angle: deg", "angle: rad"))
    with pytest.raises(CampaignError) as info:
        read_campaign(folder)
    problems = [p for p in info.value.problems if "joints/m2_q4.robot.csv" in p]
    assert len(problems) == 1, info.value.problems
    assert re.fullmatch(
        r".*joints/m2_q4\.robot\.csv line \d+: q\d = -?\d+(\.\d+)?° after converting from rad \(units\.angle: rad "
        r"in campaign\.yaml\) is beyond a turn \(\d+ of \d+ poses\): is the log written in degrees\? Set "
        r"units\.angle to the log's unit",
        problems[0],
    ), problems[0]


def test_a_campaign_in_range_reads(folder: Path) -> None:
    campaign = read_campaign(folder)
    assert len(campaign.sessions) == 11  # world 4, joints 4, links 2, tool 1
