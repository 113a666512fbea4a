"""Tests of calib.campaign: end-effector (``tool/``) sessions, reference shots, the top-level
layout of a campaign folder and ``robot_serial``.

Every input is built here from scratch (test_campaign.make_campaign plus what each test adds),
so nothing depends on what raw/fixture holds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib import campaign as cp
from calib.campaign import CampaignError
from tests.support.campaign_files import (
    SESSIONS,
    SWEEP,
    TRACKER_HEADER,
    _edit_config,
    _lines,
    _log,
    _set_field,
    _shots,
    _write_csv,
    make_campaign,
)

WORLD = ("PW1", "PW2", "PW3")
NESTS = "N1, N2, N3, N4, N5, N6, N7, N8, N9, N10"  # campaign.yaml's nests of m2, in order
TOOL = "tool/ee1.tracker.csv"
TOOL_LOG = "tool/ee1.robot.csv"
TOOL_POSES = 4


def _add_tool_session(folder: Path, stem: str = "ee1") -> Path:
    """Write ``tool/<stem>``: home, then poses over the volume, one tool-SMR shot per pose.

    Two comment lines, the header on line 3: the shot of pose p is on line 3 + p.
    """
    shots = _shots([["SMR_TOOL"]] * TOOL_POSES, 8)
    log = _log(
        TOOL_POSES,
        q1=lambda p: 0.0 if p == 1 else 120.0 * (-1) ** p,
        q2=lambda p: -20.0 + 1.5 * (p - 1),
        q6=lambda p: 0.0 if p == 1 else 140.0 + 20.0 * p,
    )
    _write_csv(folder / f"tool/{stem}.tracker.csv", TRACKER_HEADER, shots, comments=["FARO ION IO-1234", "ee"])
    _write_csv(folder / f"tool/{stem}.robot.csv", list(log[0]), log, comments=[])
    return folder


def _reference_shot(target: str, k: int, header: list[str], delimiter: str, decimal: str) -> str:
    """One reference-shot row (empty pose) in the file's column order."""
    numbers = {"x": 1000.0 + k, "y": -500.0 - k, "z": 25.0 + 0.5 * k, "sigma": 0.008}
    cells = {
        "pose": "",
        "target": target,
        "time": f"2025-03-01T09:00:{k:02d}",
        **{c: repr(v).replace(".", decimal) for c, v in numbers.items()},
    }
    return delimiter.join(cells[c] for c in header)


def _add_reference_shots(path: Path, delimiter: str = ",", decimal: str = ".") -> list[int]:
    """Shoot PW1, PW2, PW3 twice each right after the header and again at the end of ``path``.

    Returns the physical lines of the twelve reference shots, in file order.
    """
    lines = _lines(path)
    if lines[-1] == "":
        lines.pop()  # the final newline
    at = next(i for i, text in enumerate(lines) if not text.startswith("#"))
    header = lines[at].split(delimiter)
    nests = sorted(WORLD * 2)
    start = [_reference_shot(t, k, header, delimiter, decimal) for k, t in enumerate(nests)]
    end = [_reference_shot(t, 6 + k, header, delimiter, decimal) for k, t in enumerate(nests)]
    lines = lines[: at + 1] + start + lines[at + 1 :] + end
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [
        n
        for n, text in enumerate(lines, start=1)
        if not text.startswith("#") and text.split(delimiter)[header.index("pose")] == ""
    ]


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A valid campaign with every session kind, ``tool/ee1`` included, no reference shots."""
    return _add_tool_session(make_campaign(tmp_path / "fixture"))


def _read(folder: Path, key: str) -> pd.DataFrame:
    ref = next(r for r in cp.discover_sessions(folder) if r.key == key)
    return cp.read_session(ref, cp.load_config(folder))


def _problems(folder: Path) -> list[str]:
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    return info.value.problems


# --------------------------------------------------------------------------------------
# tool/ sessions
# --------------------------------------------------------------------------------------


def test_tool_session_is_discovered_and_read(folder: Path) -> None:
    refs = {ref.key: ref for ref in cp.discover_sessions(folder)}
    ref = refs["tool/ee1"]
    assert (ref.kind, ref.mechanism, ref.joint, ref.model) == ("tool", None, None, None)
    assert (ref.tracker_path, ref.robot_path) == (folder / TOOL, folder / TOOL_LOG)
    assert "tool" in cp.KINDS
    campaign = cp.read_campaign(folder)
    assert list(campaign.sessions) == sorted([*SESSIONS, "tool/ee1"])
    table = campaign.sessions["tool/ee1"]
    assert tuple(table.columns) == cp.COLUMNS  # the plain log columns, no ISO extras
    assert table["pose"].tolist() == [1, 2, 3, 4]
    assert table["line"].tolist() == [4, 5, 6, 7]
    assert (table["target"] == "SMR_TOOL").all() and not table["reference"].any()
    log = pd.read_csv(folder / TOOL_LOG)
    np.testing.assert_array_equal(table[list(cp.JOINTS)].to_numpy(), log[list(cp.JOINTS)].to_numpy())
    assert table.loc[0, list(cp.JOINTS)].tolist() == [0.0, -20.0, -45.0, -20.0, -45.0, 0.0]  # home first
    assert table.loc[1, ["q1", "q2", "q6"]].tolist() == [120.0, -18.5, 180.0]


def test_any_tool_session_name_is_a_session(folder: Path) -> None:
    _add_tool_session(folder, "ee_2025-03-02")
    assert [r.key for r in cp.discover_sessions(folder) if r.kind == "tool"] == ["tool/ee1", "tool/ee_2025-03-02"]


def test_a_campaign_without_tool_folder_has_no_tool_session(tmp_path: Path) -> None:
    folder = make_campaign(tmp_path / "old")
    assert [r.key for r in cp.discover_sessions(folder)] == sorted(SESSIONS)


BAD_TOOL = {
    "wrong target": (
        lambda f: _set_field(f / TOOL, 5, "target", "SMR_BASE"),
        ["tool/ee1.tracker.csv line 5: unknown target 'SMR_BASE' (a tool session shoots targets.tool = 'SMR_TOOL')"],
    ),
    "nest in a tool session": (
        lambda f: _set_field(f / TOOL, 6, "target", "N1"),
        ["tool/ee1.tracker.csv line 6: unknown target 'N1' (a tool session shoots targets.tool = 'SMR_TOOL')"],
    ),
    "world nest shot at a pose": (
        lambda f: _set_field(f / TOOL, 6, "target", "PW2"),
        [
            "tool/ee1.tracker.csv line 6: unknown target 'PW2' (a tool session shoots targets.tool = 'SMR_TOOL'; "
            "a reference shot of a world nest leaves 'pose' empty)"
        ],
    ),
    "tracker file without its log": (
        lambda f: (f / TOOL_LOG).unlink(),
        ["tool/ee1.tracker.csv: no matching tool/ee1.robot.csv (both are needed)"],
    ),
    "log without its tracker file": (
        lambda f: (f / TOOL).unlink(),
        ["tool/ee1.robot.csv: no matching tool/ee1.tracker.csv (both are needed)"],
    ),
    "sub-folder": (lambda f: (f / "tool/old").mkdir(), ["tool/old: unexpected folder in tool/"]),
    "unknown file": (
        lambda f: (f / "tool/ee1.csv").write_text("pose,target,x,y,z\n"),
        ["tool/ee1.csv: unknown file in tool/ (expected <name>.tracker.csv / <name>.robot.csv)"],
    ),
    "tool/ is a file": (
        lambda f: [p.unlink() for p in (f / TOOL, f / TOOL_LOG)] + [(f / "tool").rmdir(), (f / "tool").write_text("")],
        ["tool: expected a folder, found a file"],
    ),
    "pose missing from the log": (
        lambda f: _set_field(f / TOOL, 7, "pose", "9"),
        [
            "tool/ee1.tracker.csv line 7: pose 9 is not in tool/ee1.robot.csv",
            "tool/ee1.robot.csv line 5: pose 4 was never shot (not in tool/ee1.tracker.csv)",
        ],
    ),
    "tool log with the ISO columns": (
        lambda f: (f / TOOL_LOG).write_text("pose,q1,q2,q3,q4,q5,q6,cycle,point\n1,0,-20,-45,-20,-45,0,1,P1\n"),
        ["tool/ee1.robot.csv line 1: unknown columns 'cycle', 'point' (expected pose, q1, q2, q3, q4, q5, q6)"],
    ),
}


@pytest.mark.parametrize("mutate, problems", BAD_TOOL.values(), ids=BAD_TOOL.keys())
def test_bad_tool_session_is_an_error_naming_file_and_line(folder: Path, mutate, problems: list[str]) -> None:
    mutate(folder)
    assert _problems(folder) == problems


# --------------------------------------------------------------------------------------
# The top level of the campaign folder
# --------------------------------------------------------------------------------------


BAD_TOP_LEVEL = {
    "unknown folder": (
        lambda f: (f / "extra").mkdir(),
        ["extra: unknown folder in the campaign folder (known folders: world, joints, links, tool, iso, validate)"],
    ),
    "misspelt session folder": (
        lambda f: (f / "joints").rename(f / "joint"),
        ["joint: unknown folder in the campaign folder (known folders: world, joints, links, tool, iso, validate)"],
    ),
    "tracker file at the top level": (
        lambda f: (f / "stray.tracker.csv").write_text("pose,target,x,y,z\n"),
        [
            "stray.tracker.csv: data file outside the session folders "
            "(session files belong in world/, joints/, links/, tool/, iso/ or validate/)"
        ],
    ),
    "any csv at the top level": (
        lambda f: (f / "Export.CSV").write_text("x\n"),
        [
            "Export.CSV: data file outside the session folders "
            "(session files belong in world/, joints/, links/, tool/, iso/ or validate/)"
        ],
    ),
}


@pytest.mark.parametrize("mutate, problems", BAD_TOP_LEVEL.values(), ids=BAD_TOP_LEVEL.keys())
def test_unknown_top_level_folder_or_csv_is_an_error(folder: Path, mutate, problems: list[str]) -> None:
    mutate(folder)
    with pytest.raises(CampaignError) as info:
        cp.discover_sessions(folder)
    assert info.value.problems == problems
    assert (info.value.file, info.value.line) == (problems[0].partition(":")[0], None)


def test_notes_hidden_entries_and_readme_at_the_top_level_are_fine(folder: Path) -> None:
    (folder / "README.md").write_text("campaign of 2025-03-01\n")
    (folder / "notes.txt").write_text("tracker moved once\n")
    (folder / "setup.jpg").write_bytes(b"\xff\xd8")
    (folder / "extra.yaml").write_text("a: 1\n")
    (folder / ".git").mkdir()
    (folder / ".hidden.tracker.csv").write_text("")
    (folder / "README_photos").mkdir()
    assert [r.key for r in cp.discover_sessions(folder)] == sorted([*SESSIONS, "tool/ee1"])


# --------------------------------------------------------------------------------------
# Reference shots
# --------------------------------------------------------------------------------------


REFERENCE_SESSIONS = [
    "joints/m2_q4",
    "links/m1",
    "world/guide",
    "world/plate",
    "world/origin",
    "tool/ee1",
    "iso/nominal/s01",
]


@pytest.mark.parametrize("key", REFERENCE_SESSIONS)
def test_reference_shots_are_kept_apart_from_the_poses(folder: Path, key: str) -> None:
    before = _read(folder, key)
    lines = _add_reference_shots(folder / f"{key}.tracker.csv")
    table = _read(folder, key)
    assert tuple(table.columns) == (cp.ISO_COLUMNS if key.startswith("iso/") else cp.COLUMNS)
    assert table["reference"].dtype == bool and table["pose"].dtype == np.int64
    # the pose rows are the table read without them (their lines moved by the six shots on top)
    poses = cp.pose_rows(table)
    assert poses["line"].tolist() == [n + 6 for n in before["line"]]
    pd.testing.assert_frame_equal(poses.drop(columns="line"), before.drop(columns="line"))
    # the reference shots: all twelve, in file order, read like any shot but at no pose
    references = cp.reference_rows(table)
    assert references["line"].tolist() == lines
    assert references["target"].tolist() == ["PW1", "PW1", "PW2", "PW2", "PW3", "PW3"] * 2
    assert references["reference"].all() and (references["pose"] == -1).all()
    assert references["x"].tolist() == [1000.0 + k for k in range(12)]
    assert references["z"].tolist() == [25.0 + 0.5 * k for k in range(12)]
    assert (references["sigma"] == 0.008).all() and references["time"].iloc[-1] == "2025-03-01T09:00:11"
    assert references[list(cp.JOINTS)].isna().all().all()
    assert (references["session"] == key).all()
    # the pose rows first, then the reference shots
    assert table["reference"].tolist() == [False] * len(before) + [True] * 12


def test_iso_reference_shots_have_no_cycle_point_or_command(folder: Path) -> None:
    _add_reference_shots(folder / "iso/nominal/s01.tracker.csv")
    references = cp.reference_rows(_read(folder, "iso/nominal/s01"))
    assert references["cycle"].dtype == np.int64 and (references["cycle"] == 0).all()
    assert (references["point"] == "").all()
    assert references[["cmd_x", "cmd_y", "cmd_z"]].isna().all().all()


def test_reference_shots_in_a_decimal_comma_export(tmp_path: Path) -> None:
    folder = make_campaign(tmp_path / "eu", delimiter=";", decimal=",")
    path = folder / "links/m1.tracker.csv"
    _add_reference_shots(path, delimiter=";", decimal=",")
    assert _lines(path)[3] == ";PW1;1000,0;-500,0;25,0;0,008;2025-03-01T09:00:00"
    references = cp.reference_rows(cp.read_campaign(folder).sessions["links/m1"])
    assert references["x"].tolist() == [1000.0 + k for k in range(12)]
    assert (references["sigma"] == 0.008).all()


def test_tables_without_reference_shots_have_the_column_all_false(folder: Path) -> None:
    for key, table in cp.read_campaign(folder).sessions.items():
        assert table["reference"].dtype == bool, key
        assert not table["reference"].any(), key
        assert list(table.columns).index("reference") == list(table.columns).index("line") + 1
        pd.testing.assert_frame_equal(cp.pose_rows(table), table)
        assert cp.reference_rows(table).empty and list(cp.reference_rows(table).columns) == list(table.columns)
    assert cp.UNITS["reference"] == ""


def test_helpers_on_a_table_without_the_reference_column(folder: Path) -> None:
    _add_reference_shots(folder / SWEEP)
    old = _read(folder, "joints/m2_q4").drop(columns="reference")  # as an older artifact has it
    old.index = range(10, 10 + len(old))
    pd.testing.assert_frame_equal(cp.pose_rows(old), old.reset_index(drop=True))
    assert cp.reference_rows(old).empty and list(cp.reference_rows(old).columns) == list(old.columns)


def test_reference_shots_are_read_by_read_campaign_everywhere(folder: Path) -> None:
    for key in REFERENCE_SESSIONS:
        _add_reference_shots(folder / f"{key}.tracker.csv")
    campaign = cp.read_campaign(folder)
    for key, table in campaign.sessions.items():
        assert table["reference"].sum() == (12 if key in REFERENCE_SESSIONS else 0), key
    assert not campaign.sessions["world/nests"]["reference"].any()


# The sweep's header is target,time,z,pose,sigma,x,y: 2 comment lines, the header on line 3,
# poses 1 … 5 × N1, N2, N8 on lines 4 … 18.
BAD_REFERENCE = {
    "empty pose of a nest": (
        lambda f: _set_field(f / SWEEP, 17, "pose", ""),
        [
            "joints/m2_q4.tracker.csv line 17: column 'pose' is empty "
            "(only reference shots of the world nests PW1, PW2, PW3 may leave it empty)"
        ],
    ),
    "empty pose of the tool SMR": (
        lambda f: _set_field(f / TOOL, 5, "pose", ""),
        [
            "tool/ee1.tracker.csv line 5: column 'pose' is empty "
            "(only reference shots of the world nests PW1, PW2, PW3 may leave it empty)"
        ],
    ),
    "empty pose of a plate spot": (
        lambda f: _set_field(f / "world/plate.tracker.csv", 6, "pose", ""),
        [
            "world/plate.tracker.csv line 6: column 'pose' is empty "
            "(only reference shots of the world nests PW1, PW2, PW3 may leave it empty)"
        ],
    ),
    "empty pose in world/nests": (
        lambda f: _set_field(f / "world/nests.tracker.csv", 5, "pose", ""),
        [
            "world/nests.tracker.csv line 5: column 'pose' is empty (world/nests shots need a pose counter: "
            "this session defines the world frame; reference shots belong to the other sessions)"
        ],
    ),
    "reference shot of an unknown nest": (
        lambda f: [_add_reference_shots(f / SWEEP), _set_field(f / SWEEP, 5, "target", "PW4")],
        [
            "joints/m2_q4.tracker.csv line 5: column 'pose' is empty "
            "(only reference shots of the world nests PW1, PW2, PW3 may leave it empty)"
        ],
    ),
    "bad coordinate in a reference shot": (
        lambda f: [_add_reference_shots(f / SWEEP), _set_field(f / SWEEP, 6, "x", "1.0.0")],
        ["joints/m2_q4.tracker.csv line 6: column 'x': not a number: '1.0.0'"],
    ),
    "empty coordinate in a reference shot": (
        lambda f: [_add_reference_shots(f / SWEEP), _set_field(f / SWEEP, 25, "z", "")],
        ["joints/m2_q4.tracker.csv line 25: column 'z' is empty"],
    ),
    "negative sigma in a reference shot": (
        lambda f: [_add_reference_shots(f / SWEEP), _set_field(f / SWEEP, 4, "sigma", "-0.01")],
        ["joints/m2_q4.tracker.csv line 4: column 'sigma': must be ≥ 0, got '-0.01'"],
    ),
    "bad time in a reference shot": (
        lambda f: [_add_reference_shots(f / SWEEP), _set_field(f / SWEEP, 29, "time", "noon")],
        ["joints/m2_q4.tracker.csv line 29: column 'time': not an ISO 8601 time: 'noon'"],
    ),
    "only reference shots in a sweep": (
        lambda f: _only_reference_shots(f / SWEEP),
        [f"joints/m2_q4.tracker.csv: no shots besides reference shots (nests of m2: {NESTS})"],
    ),
    "only reference shots in a tracker-only session": (
        lambda f: _only_reference_shots(f / "world/origin.tracker.csv"),
        [
            "world/origin.tracker.csv: no shots besides reference shots "
            "(an origin session shoots targets.origin = 'ORIGIN')"
        ],
    ),
    "only reference shots in a tool session": (
        lambda f: _only_reference_shots(f / TOOL),
        ["tool/ee1.tracker.csv: no shots besides reference shots (a tool session shoots targets.tool = 'SMR_TOOL')"],
    ),
}


def _only_reference_shots(path: Path) -> None:
    """Keep the comments and the header of ``path``, replace its shots by reference shots."""
    lines = _lines(path)
    at = next(i for i, text in enumerate(lines) if not text.startswith("#"))
    path.write_text("\n".join(lines[: at + 1]) + "\n", encoding="utf-8")
    _add_reference_shots(path)


@pytest.mark.parametrize("mutate, problems", BAD_REFERENCE.values(), ids=BAD_REFERENCE.keys())
def test_bad_reference_shots_are_errors_naming_file_and_line(folder: Path, mutate, problems: list[str]) -> None:
    mutate(folder)
    assert _problems(folder) == problems


def test_reference_shots_need_no_log_row_and_may_repeat(folder: Path) -> None:
    # twelve shots of three nests, and the log has none of them: no duplicate, no missing pose
    _add_reference_shots(folder / SWEEP)
    assert len(_lines(folder / "joints/m2_q4.robot.csv")) == 7  # header, poses 1 … 5, final newline
    table = cp.read_campaign(folder).sessions["joints/m2_q4"]
    assert table["reference"].sum() == 12 and len(cp.pose_rows(table)) == 15


# --------------------------------------------------------------------------------------
# campaign.yaml: robot_serial
# --------------------------------------------------------------------------------------


def test_robot_serial_is_optional_text(folder: Path) -> None:
    assert "robot_serial" not in cp.load_config(folder)  # no default
    _edit_config(folder, lambda c: c.update(robot_serial="MR-0001"))
    assert cp.load_config(folder)["robot_serial"] == "MR-0001"
    assert cp.read_campaign(folder).config["robot_serial"] == "MR-0001"


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (1234, "robot_serial: expected text, got 1234 (quote it to keep it as text)"),
        (12.5, "robot_serial: expected text, got 12.5 (quote it to keep it as text)"),
        ("", "robot_serial: must not be empty"),
        (None, "robot_serial: expected text, got None (quote it to keep it as text)"),
    ],
)
def test_robot_serial_must_be_text(folder: Path, value, problem: str) -> None:
    _edit_config(folder, lambda c: c.update(robot_serial=value))
    with pytest.raises(CampaignError) as info:
        cp.load_config(folder)
    assert info.value.problems == [f"campaign.yaml: {problem}"]
