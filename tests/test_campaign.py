"""Tests of calib.campaign: reading a campaign folder (CAMPAIGN.md) into tables."""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from calib import campaign as cp
from calib.campaign import CampaignError
from tests.support.campaign_files import (
    ANGLE_COLUMNS,
    HOME,
    LENGTH_COLUMNS,
    NOMINAL_YAML,
    SESSIONS,
    SWEEP,
    SWEEP_HEADER,
    SWEEP_LOG,
    _append,
    _copy_line,
    _edit_config,
    _lines,
    _rename,
    _rewrite_columns,
    _set_field,
    make_campaign,
)


# A nominal model written out here, so that the tests depend on no file outside them.
@pytest.fixture
def folder(tmp_path: Path) -> Path:
    return make_campaign(tmp_path / "fixture")


# --------------------------------------------------------------------------------------
# Round trip
# --------------------------------------------------------------------------------------


def test_reads_every_session_with_the_contract_columns(folder: Path) -> None:
    campaign = cp.read_campaign(folder)
    assert campaign.name == "fixture"
    assert campaign.root == folder
    assert campaign.smr_radius == pytest.approx(19.05)
    assert campaign.nominal.home["q4"] == -20.0
    assert list(campaign.sessions) == sorted(SESSIONS)
    assert list(campaign.refs) == sorted(SESSIONS)
    for key, table in campaign.sessions.items():
        expected = cp.ISO_COLUMNS if key.startswith("iso/") else cp.COLUMNS
        assert tuple(table.columns) == expected, key
        assert set(table.columns) <= set(cp.UNITS)
        assert (table["session"] == key).all()
        assert table["pose"].dtype == np.int64 and table["line"].dtype == np.int64
        assert table["reference"].dtype == bool and not table["reference"].any()  # no reference shots here
        for column in ("x", "y", "z", "sigma", *cp.JOINTS):
            assert table[column].dtype == np.float64, (key, column)
        assert table[["pose", "line"]].equals(
            table.sort_values(["pose", "line"])[["pose", "line"]].reset_index(drop=True)
        )
    kinds = {key: ref.kind for key, ref in campaign.refs.items()}
    assert kinds == {
        "world/nests": "nests",
        "world/plate": "plate",
        "world/origin": "origin",
        "world/guide": "guide",
        "joints/m2_q4": "sweep",
        "links/m1": "link",
        "iso/nominal/s01": "iso",
    }
    sweep = campaign.refs["joints/m2_q4"]
    assert (sweep.mechanism, sweep.joint, sweep.model) == ("m2", "q4", None)
    assert campaign.refs["links/m1"].mechanism == "m1"
    assert campaign.refs["iso/nominal/s01"].model == "nominal"
    assert campaign.refs["world/nests"].robot_path is None
    assert cp.UNITS["q1"] == "mm" and cp.UNITS["q4"] == "deg" and cp.UNITS["cmd_z"] == "mm"


def test_column_layout() -> None:
    assert cp.COLUMNS == (
        "session",
        "kind",
        "pose",
        "target",
        "x",
        "y",
        "z",
        "sigma",
        "time",
        "line",
        "reference",
        "log_line",
        "q1",
        "q2",
        "q3",
        "q4",
        "q5",
        "q6",
    )
    assert cp.ISO_COLUMNS == (*cp.COLUMNS, "cycle", "point", "cmd_x", "cmd_y", "cmd_z")
    assert set(cp.UNITS) == set(cp.ISO_COLUMNS)
    assert cp.KINDS == ("nests", "plate", "origin", "guide", "sweep", "link", "tool", "iso", "validate")


def test_values_match_the_files(folder: Path) -> None:
    campaign = cp.read_campaign(folder)
    for key, (shots, log) in SESSIONS.items():
        table = campaign.sessions[key]
        want = pd.DataFrame(shots)
        assert table["target"].tolist() == want["target"].tolist()
        assert table["pose"].tolist() == want["pose"].tolist()
        assert table["time"].tolist() == want["time"].tolist()
        np.testing.assert_array_equal(table[["x", "y", "z", "sigma"]].to_numpy(), want[["x", "y", "z", "sigma"]])
        if log is None:
            assert table[list(cp.JOINTS)].isna().all().all()
        else:
            joined = want[["pose"]].merge(pd.DataFrame(log), on="pose")
            columns = [c for c in joined.columns if c != "pose"]
            for column in columns:
                assert table[column].tolist() == joined[column].tolist(), (key, column)
    # 2 comment lines, then the header on line 3; the iso file has a comment after its 2nd shot
    assert campaign.sessions["joints/m2_q4"]["line"].tolist() == list(range(4, 19))
    assert campaign.sessions["iso/nominal/s01"]["line"].tolist() == [4, 5, 7, 8]
    row = campaign.sessions["joints/m2_q4"].set_index("line").loc[17]
    assert (row["pose"], row["target"], row["q4"]) == (5, "N2", -12.0)


@pytest.mark.parametrize(
    ("length", "angle", "delimiter", "decimal"),
    [
        ("m", "rad", ",", "."),
        ("in", "deg", ",", "."),
        ("mm", "deg", ";", ","),
        ("m", "rad", ";", ","),
        ("mm", "deg", "\t", ","),
    ],
)
def test_units_and_export_format_give_the_same_tables(tmp_path: Path, length, angle, delimiter, decimal) -> None:
    reference = cp.read_campaign(make_campaign(tmp_path / "fixture"))
    other = cp.read_campaign(
        make_campaign(tmp_path / "other" / "fixture", length=length, angle=angle, delimiter=delimiter, decimal=decimal)
    )
    assert other.smr_radius == pytest.approx(reference.smr_radius, rel=1e-12)
    assert list(other.sessions) == list(reference.sessions)
    for key, table in reference.sessions.items():
        pd.testing.assert_frame_equal(other.sessions[key], table, check_exact=False, rtol=1e-12, atol=1e-12)


def test_rad_and_m_at_controller_precision_agree_to_the_logged_precision(tmp_path: Path) -> None:
    # A controller writes 6 decimals: 1e-6 rad ≈ 5.7e-5 deg, 1e-6 m = 1e-3 mm. Rounding to
    # that leaves at most half a unit of the last decimal; the reader must add nothing to it.
    reference = cp.read_campaign(make_campaign(tmp_path / "fixture"))
    folder = make_campaign(tmp_path / "controller" / "fixture", length="m", angle="rad", digits=6)
    log = _lines(folder / "joints/m2_q4.robot.csv")
    assert log[0] == "pose,q1,q2,q3,q4,q5,q6"
    assert log[1] == "1,0.000000,-0.349066,-0.785398,-0.349066,-0.785398,0.000000"  # home, in rad
    other = cp.read_campaign(folder)
    step = {"mm": 1e-6 * cp.LENGTH_TO_MM["m"], "deg": math.degrees(1e-6)}
    assert step["mm"] == pytest.approx(1e-3) and step["deg"] == pytest.approx(5.7e-5, rel=1e-2)
    rounded = False
    assert list(other.sessions) == list(reference.sessions)
    for key, table in reference.sessions.items():
        got = other.sessions[key]
        pd.testing.assert_frame_equal(
            got.drop(columns=[*LENGTH_COLUMNS & set(got), *ANGLE_COLUMNS]),
            table.drop(columns=[*LENGTH_COLUMNS & set(table), *ANGLE_COLUMNS]),
        )
        for column in sorted((LENGTH_COLUMNS | ANGLE_COLUMNS) & set(table)):
            want, have = table[column].to_numpy(), got[column].to_numpy()
            if np.isnan(want).all():  # joints of tracker-only sessions
                assert np.isnan(have).all(), (key, column)
                continue
            error = np.abs(have - want)
            bound = 0.5 * step[cp.UNITS[column]] * (1 + 1e-9) + 1e-12
            assert error.max() <= bound, (key, column, error.max())
            rounded |= bool(error.max() > 1e-9)
    assert rounded  # the files really were written at 6 decimals
    # the home pose is still recognisable (the identification allows 2e-3 per joint)
    home = other.sessions["joints/m2_q4"].query("pose == 1")[list(HOME)].iloc[0]
    np.testing.assert_allclose(home.to_numpy(float), list(HOME.values()), atol=0.5 * step["deg"] * (1 + 1e-9))


def test_semicolon_export_is_really_parsed_with_decimal_comma(tmp_path: Path) -> None:
    folder = make_campaign(tmp_path / "eu", delimiter=";", decimal=",")
    text = (folder / "world/nests.tracker.csv").read_text(encoding="utf-8").splitlines()
    assert ";" in text[3] and "," in text[3] and "." not in text[3].split(";")[2]  # the file really is European
    first = SESSIONS["world/nests"][0][0]
    row = cp.read_campaign(folder).sessions["world/nests"].iloc[0]
    assert (row["x"], row["y"], row["z"]) == (first["x"], first["y"], first["z"])


def test_config_defaults_are_filled(folder: Path) -> None:
    text = yaml.safe_load((folder / "campaign.yaml").read_text())
    for key in ("units", "tracker_export", "tracker"):
        del text[key]
    text["iso"] = {"centre": [0, 0, 100], "half_size": [10, 10, 10]}
    text["name"] = "march-campaign"
    (folder / "campaign.yaml").write_text(yaml.safe_dump(text))
    config = cp.load_config(folder)
    assert config["units"] == {"length": "mm", "angle": "deg"}
    assert config["tracker_export"] == {"delimiter": ",", "decimal": "."}
    assert config["iso"]["cycles"] == 30 and config["iso"]["gamma"] == 180.0
    assert config["name"] == "march-campaign"
    assert cp.read_campaign(folder).name == "march-campaign"


def test_partial_export_block_gets_the_missing_default(folder: Path) -> None:
    text = yaml.safe_load((folder / "campaign.yaml").read_text())
    text["tracker_export"] = {"delimiter": ";"}
    (folder / "campaign.yaml").write_text(yaml.safe_dump(text))
    assert cp.load_config(folder)["tracker_export"] == {"delimiter": ";", "decimal": "."}


def test_iso_box_is_in_mm(tmp_path: Path) -> None:
    folder = make_campaign(tmp_path / "m", length="m")
    iso = cp.iso_settings(cp.load_config(folder))
    np.testing.assert_allclose(iso["centre"], [15000.0, -3700.0, 106600.0])  # the file says metres
    np.testing.assert_allclose(iso["half_size"], [150000.0, 60000.0, 40000.0])
    assert (iso["cycles"], iso["gamma"]) == (30, 180.0)
    assert cp.smr_radius_mm(cp.load_config(folder)) == pytest.approx(19.05)  # written as 0.0381 m


def test_optional_columns_may_be_absent(folder: Path) -> None:
    _rewrite_columns(folder / "world/origin.tracker.csv", drop=("sigma", "time"))
    table = cp.read_campaign(folder).sessions["world/origin"]
    assert table["sigma"].isna().all()
    assert (table["time"] == "").all()


def test_readme_and_hidden_files_are_ignored(folder: Path) -> None:
    (folder / "joints/README.md").write_text("sweeps of 2025-03-01\n")
    (folder / "iso/.DS_Store").write_bytes(b"\0")
    (folder / "links/.m1.tracker.csv.swp").write_bytes(b"\0")
    assert [ref.key for ref in cp.discover_sessions(folder)] == sorted(SESSIONS)


def test_repeated_sessions_are_found(folder: Path) -> None:
    for suffix in ("tracker", "robot"):
        (folder / f"joints/m2_q4_b.{suffix}.csv").write_bytes((folder / f"joints/m2_q4.{suffix}.csv").read_bytes())
        (folder / f"iso/calibrated/s02.{suffix}.csv").parent.mkdir(exist_ok=True)
        (folder / f"iso/calibrated/s02.{suffix}.csv").write_bytes(
            (folder / f"iso/nominal/s01.{suffix}.csv").read_bytes()
        )
    refs = {ref.key: ref for ref in cp.discover_sessions(folder)}
    assert refs["joints/m2_q4_b"].joint == "q4" and refs["joints/m2_q4_b"].kind == "sweep"
    assert refs["iso/calibrated/s02"].model == "calibrated"
    tables = cp.read_campaign(folder).sessions
    assert (tables["joints/m2_q4_b"]["session"] == "joints/m2_q4_b").all()


def test_read_campaign_does_not_touch_the_folder(folder: Path) -> None:
    def snapshot() -> dict[str, str]:
        return {
            str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*"))
            if p.is_file()
        }

    before = snapshot()
    dirs_before = sorted(p for p in folder.rglob("*") if p.is_dir())
    cp.read_campaign(folder)
    assert snapshot() == before
    assert sorted(p for p in folder.rglob("*") if p.is_dir()) == dirs_before


def test_proximal_joints_come_from_the_kinematics() -> None:
    from calib.kinematics import PROXIMAL

    assert cp.PROXIMAL_JOINTS == {"m1": ("q2", "q3"), "m2": ("q4", "q5")}
    assert cp.PROXIMAL_JOINTS == {m: tuple(cp.JOINTS[i] for i in cols) for m, cols in PROXIMAL.items()}
    assert list(cp.PROXIMAL_JOINTS) == list(PROXIMAL)


@given(st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_decimal_comma_numbers_round_trip(value: float) -> None:
    text = repr(value).replace(".", ",")
    assert cp._parse_float(text, ",") == value
    assert cp._parse_float(repr(value), ".") == value


@pytest.mark.parametrize(
    "text", ["nan", "inf", "-Infinity", "1_000", "1.2.3", "", "12,5", "0x10", "1e", "1e999", "-1e400", "1e309"]
)
def test_not_numbers(text: str) -> None:
    assert cp._parse_float(text, ".") is None


@pytest.mark.parametrize("text", ["1e999", "-1e400", "1,5e999", "-2,0E+400"])
def test_overflowing_numbers_are_not_numbers_with_a_decimal_comma(text: str) -> None:
    assert cp._parse_float(text, ",") is None


def test_largest_finite_numbers_are_numbers() -> None:
    assert cp._parse_float("1.7976931348623157e308", ".") == 1.7976931348623157e308
    assert cp._parse_float("-1e308", ".") == -1e308
    assert cp._parse_float("1e-400", ".") == 0.0  # underflow is harmless: a tiny number is ~0


# --------------------------------------------------------------------------------------
# Bad input: every error names the file, the line and the problem
# --------------------------------------------------------------------------------------


BAD_INPUTS = {
    "missing column": (
        lambda f: _rewrite_columns(f / SWEEP, drop=("z",)),
        r"joints/m2_q4\.tracker\.csv line 3: missing column 'z'",
    ),
    "unknown column": (
        lambda f: _rewrite_columns(f / SWEEP, add={"temp": "20.1"}),
        r"joints/m2_q4\.tracker\.csv line 3: unknown column 'temp'",
    ),
    "missing log column": (
        lambda f: _rewrite_columns(f / "links/m1.robot.csv", drop=("q6",)),
        r"links/m1\.robot\.csv line 1: missing column 'q6'",
    ),
    "non-number": (
        lambda f: _set_field(f / SWEEP, 17, "x", "12.5abc"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'x': not a number: '12\.5abc'",
    ),
    "non-number in log": (
        lambda f: _set_field(f / SWEEP_LOG, 4, "q4", '"-16,0"'),
        r"joints/m2_q4\.robot\.csv line 4: column 'q4': not a number: '-16,0'",
    ),
    "decimal comma in log": (
        lambda f: _set_field(f / SWEEP_LOG, 4, "q4", "-16,0"),
        r"joints/m2_q4\.robot\.csv line 4: 8 fields, the header on line 1 has 7 \(controller logs use ',' "
        r"between fields and '\.' as decimal mark\)",
    ),
    "overflowing number": (
        lambda f: _set_field(f / SWEEP, 17, "x", "1e999"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'x': not a finite number: '1e999'",
    ),
    "overflowing negative number": (
        lambda f: _set_field(f / SWEEP, 17, "z", "-1e400"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'z': not a finite number: '-1e400'",
    ),
    "overflowing number in log": (
        lambda f: _set_field(f / SWEEP_LOG, 4, "q4", "1e999"),
        r"joints/m2_q4\.robot\.csv line 4: column 'q4': not a finite number: '1e999'",
    ),
    "overflowing negative number in log": (
        lambda f: _set_field(f / SWEEP_LOG, 4, "q1", "-1e400"),
        r"joints/m2_q4\.robot\.csv line 4: column 'q1': not a finite number: '-1e400'",
    ),
    "empty coordinate": (
        lambda f: _set_field(f / SWEEP, 17, "y", ""),
        r"joints/m2_q4\.tracker\.csv line 17: column 'y' is empty",
    ),
    "non-integer pose": (
        lambda f: _set_field(f / SWEEP, 17, "pose", "5.0"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'pose': not an integer: '5\.0'",
    ),
    "huge pose": (
        lambda f: _set_field(f / SWEEP, 17, "pose", "99999999999999999999"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'pose': integer too large: '99999999999999999999'",
    ),
    "huge iso cycle": (
        lambda f: _set_field(f / "iso/nominal/s01.robot.csv", 2, "cycle", "-99999999999999999999"),
        r"iso/nominal/s01\.robot\.csv line 2: column 'cycle': integer too large: '-99999999999999999999'",
    ),
    "bad time": (
        lambda f: _set_field(f / SWEEP, 17, "time", "yesterday"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'time': not an ISO 8601 time: 'yesterday'",
    ),
    "every time in another format": (  # the tracker software's locale: one problem, not one a line
        lambda f: _rewrite_columns(f / SWEEP, drop=("time",), add={"time": "03.11.2026 08:00:00"}),
        r"^joints/m2_q4\.tracker\.csv line 4: column 'time': none of its 15 values is an ISO 8601 time "
        r"\(this line's: '03\.11\.2026 08:00:00'\); export them as ISO 8601 \(2026-11-03T08:00:00\), or leave "
        r"the optional column out$",
    ),
    "negative sigma": (
        lambda f: _set_field(f / SWEEP, 17, "sigma", "-0.01"),
        r"joints/m2_q4\.tracker\.csv line 17: column 'sigma': must be ≥ 0, got '-0\.01'",
    ),
    "field count": (
        lambda f: _set_field(f / SWEEP, 17, "x", "1.0,2.0"),
        r"joints/m2_q4\.tracker\.csv line 17: 8 fields, the header on line 3 has 7",
    ),
    "pose in tracker not in log": (
        lambda f: _set_field(f / SWEEP, 17, "pose", "99"),
        r"joints/m2_q4\.tracker\.csv line 17: pose 99 is not in joints/m2_q4\.robot\.csv",
    ),
    "log pose never shot": (
        lambda f: _append(f / SWEEP_LOG, "6,0.0,-20.0,-45.0,-10.0,-45.0,0.0"),
        r"joints/m2_q4\.robot\.csv line 7: pose 6 was never shot \(not in joints/m2_q4\.tracker\.csv\)",
    ),
    "duplicate shot": (
        lambda f: _copy_line(f / SWEEP, 17),
        r"joints/m2_q4\.tracker\.csv line 19: duplicate shot of target 'N2' at pose 5 \(lines 17 and 19\)",
    ),
    "duplicate log pose": (
        lambda f: _copy_line(f / SWEEP_LOG, 3),
        r"joints/m2_q4\.robot\.csv line 7: duplicate pose 2 \(also on line 3\)",
    ),
    "unknown target": (
        lambda f: _set_field(f / SWEEP, 17, "target", "N11"),
        r"joints/m2_q4\.tracker\.csv line 17: unknown target 'N11' \(nests of m2: N1, N2, N3, N4,",
    ),
    "nest of the other mechanism": (
        lambda f: _set_field(f / "links/m1.tracker.csv", 5, "target", "N1"),
        r"links/m1\.tracker\.csv line 5: unknown target 'N1' \(nests of m1: M1N1,",
    ),
    "unknown world nest": (
        lambda f: _set_field(f / "world/nests.tracker.csv", 5, "target", "PW4"),
        r"world/nests\.tracker\.csv line 5: unknown target 'PW4' \(world nests are PW1, PW2, PW3\)",
    ),
    "plate spot not matching the glob": (
        lambda f: _set_field(f / "world/plate.tracker.csv", 6, "target", "PLAT03"),
        r"world/plate\.tracker\.csv line 6: unknown target 'PLAT03' \(plate spots match 'PLATE\*'\)",
    ),
    "iso shot of the wrong SMR": (
        lambda f: _set_field(f / "iso/nominal/s01.tracker.csv", 7, "target", "SMR_BASE"),
        r"iso/nominal/s01\.tracker\.csv line 7: unknown target 'SMR_BASE' \(.*targets\.tool = 'SMR_TOOL'\)",
    ),
    "world nest never shot": (
        lambda f: [_set_field(f / "world/nests.tracker.csv", n, "target", "PW1") for n in (5, 8, 11, 14, 17)],
        r"world/nests\.tracker\.csv: no shot of world nest 'PW2'",
    ),
    "bad iso point": (
        lambda f: _set_field(f / "iso/nominal/s01.robot.csv", 2, "point", "P10"),
        r"iso/nominal/s01\.robot\.csv line 2: column 'point': 'P10' is not an ISO point",
    ),
    "empty file": (
        lambda f: (f / "world/origin.tracker.csv").write_text("# FARO ION\n# nothing measured\n"),
        r"world/origin\.tracker\.csv: empty file \(no header row\)",
    ),
    "header only": (
        lambda f: (f / "world/origin.tracker.csv").write_text("# FARO ION\npose,target,x,y,z\n"),
        r"world/origin\.tracker\.csv line 2: empty file \(header but no data rows\)",
    ),
    "unknown campaign.yaml key": (
        lambda f: _edit_config(f, lambda c: c.update(trackr={"make": "Leica"})),
        r"campaign\.yaml: unknown key 'trackr' at top level \(did you mean 'tracker'\?\)",
    ),
    "unknown nested key": (
        lambda f: _edit_config(f, lambda c: c["tracker_export"].update(delim=";")),
        r"campaign\.yaml: unknown key 'delim' in tracker_export \(did you mean 'delimiter'\?\)",
    ),
    "unknown link": (
        lambda f: _edit_config(f, lambda c: c["nests"]["m2"].update(L15=["N11"])),
        r"campaign\.yaml: unknown key 'L15' in nests\.m2",
    ),
    "missing campaign.yaml key": (
        lambda f: _edit_config(f, lambda c: c.pop("smr_diameter")),
        r"campaign\.yaml: missing key 'smr_diameter' at top level",
    ),
    "missing nested key": (
        lambda f: _edit_config(f, lambda c: c["targets"].pop("tool")),
        r"campaign\.yaml: missing key 'tool' in targets",
    ),
    "wrong type": (
        lambda f: _edit_config(f, lambda c: c.update(smr_diameter="1.5 inch")),
        r"campaign\.yaml: smr_diameter: expected a number, got '1\.5 inch'",
    ),
    "numeric serial": (
        lambda f: _edit_config(f, lambda c: c["tracker"].update(serial=1234)),
        r"campaign\.yaml: tracker\.serial: expected text, got 1234 \(quote it to keep it as text\)",
    ),
    "bad unit": (
        lambda f: _edit_config(f, lambda c: c["units"].update(length="cm")),
        r"campaign\.yaml: units\.length: 'cm' is not one of mm, m, in",
    ),
    "two world nests": (
        lambda f: _edit_config(f, lambda c: c["targets"].update(world=["PW1", "PW2"])),
        r"campaign\.yaml: targets\.world: expected exactly 3 items, got 2",
    ),
    "nest on two links": (
        lambda f: _edit_config(f, lambda c: c["nests"]["m2"]["L24"].append("N1")),
        r"campaign\.yaml: nests\.m2\.L24: nest 'N1' is already listed under nests\.m2\.L21",
    ),
    "same delimiter and decimal": (
        lambda f: _edit_config(f, lambda c: c.update(tracker_export={"delimiter": ",", "decimal": ","})),
        r"campaign\.yaml: tracker_export: delimiter and decimal mark are both ','",
    ),
    "duplicate campaign.yaml key": (
        lambda f: _append(f / "campaign.yaml", "robot: MedRUE"),
        r"campaign\.yaml line \d+: duplicate key 'robot' \(first on line 1\)",
    ),
    "missing model file": (
        lambda f: (f / "nominal.yaml").unlink(),
        r"campaign\.yaml: model: file 'nominal\.yaml' not found",
    ),
    "invalid model file": (
        lambda f: (f / "nominal.yaml").write_text(NOMINAL_YAML.replace("robot: MedRUE\n", "")),
        r"campaign\.yaml: model 'nominal\.yaml': .*missing key 'robot'",
    ),
    "bad joint name in a sweep file name": (
        lambda f: _rename(f, "joints/m2_q4", "joints/m2_q2"),
        r"joints/m2_q2\.tracker\.csv and joints/m2_q2\.robot\.csv: 'q2' is not a proximal joint of m2 "
        r"\(expected joints/m2_<q>\[_<tag>\], q = q4 or q5\)",
    ),
    "unknown mechanism in a sweep file name": (
        lambda f: _rename(f, "joints/m2_q4", "joints/m3_q4"),
        r"joints/m3_q4\.tracker\.csv and joints/m3_q4\.robot\.csv: unknown mechanism 'm3'",
    ),
    "unknown mechanism in a link file name": (
        lambda f: _rename(f, "links/m1", "links/mech1"),
        r"links/mech1\.tracker\.csv and links/mech1\.robot\.csv: unknown mechanism 'mech1'",
    ),
    "missing world file": (lambda f: (f / "world/plate.tracker.csv").unlink(), r"world/plate\.tracker\.csv: missing"),
    "missing guide log": (
        lambda f: (f / "world/guide.robot.csv").unlink(),
        r"world/guide\.tracker\.csv: no matching world/guide\.robot\.csv",
    ),
    "tracker file without its log": (
        lambda f: (f / "links/m1.robot.csv").unlink(),
        r"links/m1\.tracker\.csv: no matching links/m1\.robot\.csv",
    ),
    "log without its tracker file": (
        lambda f: (f / "iso/nominal/s01.tracker.csv").unlink(),
        r"iso/nominal/s01\.robot\.csv: no matching iso/nominal/s01\.tracker\.csv",
    ),
    "robot log for a tracker-only session": (
        lambda f: (f / "world/origin.robot.csv").write_text("pose,q1\n"),
        r"world/origin\.robot\.csv: unexpected file: world/origin is tracker only",
    ),
    "stray file": (
        lambda f: (f / "joints/notes.txt").write_text("q4 sweep redone\n"),
        r"joints/notes\.txt: unknown file in joints/",
    ),
    "stray csv in world": (
        lambda f: (f / "world/extra.tracker.csv").write_text("pose,target,x,y,z\n"),
        r"world/extra\.tracker\.csv: unknown file in world/",
    ),
    "unknown iso model folder": (
        lambda f: (f / "iso/nominal").rename(f / "iso/before"),
        r"iso/before: unknown folder in iso/ \(expected folders nominal and calibrated\)",
    ),
    "file directly in iso": (
        lambda f: (f / "iso/s02.tracker.csv").write_text("pose,target,x,y,z\n"),
        r"iso/s02\.tracker\.csv: unknown file in iso/",
    ),
}


@pytest.mark.parametrize("mutate, message", BAD_INPUTS.values(), ids=BAD_INPUTS.keys())
def test_bad_input_is_an_error_naming_file_line_and_problem(folder: Path, mutate, message: str) -> None:
    mutate(folder)
    with pytest.raises(CampaignError, match=message):
        cp.read_campaign(folder)


@pytest.mark.parametrize("text", ["1e999", "-1e400"])
@pytest.mark.parametrize(("delimiter", "decimal"), [(",", "."), (";", ",")])
def test_overflowing_numbers_are_refused_with_the_exact_message(tmp_path: Path, text, delimiter, decimal) -> None:
    folder = make_campaign(tmp_path / "fixture", delimiter=delimiter, decimal=decimal)
    # (a session with a bad tracker file stops before its log, so the logs are other sessions')
    _set_field(folder / SWEEP_LOG, 4, "q4", text)
    _set_field(folder / "links/m1.tracker.csv", 5, "x", text, delimiter=delimiter)
    _set_field(folder / "world/guide.robot.csv", 3, "q1", text)
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems == [
        f"joints/m2_q4.robot.csv line 4: column 'q4': not a finite number: '{text}'",
        f"links/m1.tracker.csv line 5: column 'x': not a finite number: '{text}'",
        f"world/guide.robot.csv line 3: column 'q1': not a finite number: '{text}'",
    ]
    assert (info.value.file, info.value.line) == (SWEEP_LOG, 4)


SWEEP_MISSING = "missing columns 'pose', 'target', 'x', 'y', 'z'"


@pytest.mark.parametrize(
    ("written", "read", "snippet"),
    [
        ((";", ","), (",", "."), "{delimiter: ';', decimal: ','}"),
        ((";", "."), (",", "."), "{delimiter: ';', decimal: '.'}"),
        (("\t", ","), (",", "."), "{delimiter: \"\\t\", decimal: ','}"),
        ((",", "."), (";", ","), "{delimiter: ',', decimal: '.'}"),
    ],
    ids=["semicolon-comma", "semicolon-point", "tab-comma", "comma-point"],
)
def test_wrong_delimiter_says_which_one_the_file_uses(tmp_path: Path, written, read, snippet: str) -> None:
    folder = make_campaign(tmp_path / "fixture", delimiter=written[0], decimal=written[1])
    _edit_config(folder, lambda c: c.update(tracker_export={"delimiter": read[0], "decimal": read[1]}))
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    name = "tab" if written[0] == "\t" else repr(written[0])
    # messages write a tab as \t (calib.messages: no control character reaches a terminal)
    header = written[0].join(SWEEP_HEADER).replace("\t", "\\t")
    # one line per tracker file, and no "unknown column 'target;time;…'" besides
    assert len(info.value.problems) == 7
    assert [p for p in info.value.problems if p.startswith(SWEEP)] == [
        (
            f"joints/m2_q4.tracker.csv line 3: {SWEEP_MISSING} (header: {header}): "
            f"looks like {name}-delimited: set tracker_export: {snippet} in campaign.yaml"
        )
    ]
    assert all("looks like" in p and "unknown column" not in p for p in info.value.problems)
    # the advice is valid YAML, and following it reads the campaign
    advice = yaml.safe_load(snippet)
    assert advice == {"delimiter": written[0], "decimal": written[1]}
    _edit_config(folder, lambda c: c.update(tracker_export=advice))
    assert list(cp.read_campaign(folder).sessions) == sorted(SESSIONS)


def test_wrong_delimiter_in_a_controller_log_says_so(folder: Path) -> None:
    path = folder / SWEEP_LOG
    path.write_text(path.read_text(encoding="utf-8").replace(",", ";"), encoding="utf-8")
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems == [
        (
            "joints/m2_q4.robot.csv line 1: missing columns 'pose', 'q1', 'q2', 'q3', 'q4', 'q5', 'q6' "
            "(header: pose;q1;q2;q3;q4;q5;q6): looks like ';'-delimited: controller logs use ',' between fields "
            "and '.' as decimal mark"
        )
    ]


def test_no_delimiter_hint_when_the_other_split_lacks_columns_too(folder: Path) -> None:
    path = folder / "world/origin.tracker.csv"
    lines = _lines(path)
    lines[2] = "pose;target;x;y;sigma;time"  # no z either way
    path.write_text("\n".join(lines), encoding="utf-8")
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems == [
        (
            "world/origin.tracker.csv line 3: missing columns 'pose', 'target', 'x', 'y', 'z' "
            "(header: pose;target;x;y;sigma;time)"
        ),
        (
            "world/origin.tracker.csv line 3: unknown column 'pose;target;x;y;sigma;time' "
            "(expected pose, target, x, y, z, time, sigma)"
        ),
    ]


def _set_pose(path: Path, lines: Iterable[int], pose: int) -> None:
    for line in lines:
        _set_field(path, line, "pose", str(pose))


def test_pose_missing_from_the_log_is_reported_once_per_pose(folder: Path) -> None:
    _set_pose(folder / SWEEP, range(16, 19), 12)  # all 3 shots of pose 5 (lines 16–18)
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems == [
        "joints/m2_q4.tracker.csv line 16: pose 12 (3 shots, lines 16–18) is not in joints/m2_q4.robot.csv",
        "joints/m2_q4.robot.csv line 6: pose 5 was never shot (not in joints/m2_q4.tracker.csv)",
    ]
    assert (info.value.file, info.value.line) == (SWEEP, 16)


def test_pose_missing_from_the_log_with_shots_across_the_file(folder: Path) -> None:
    _set_pose(folder / SWEEP, (4, 11, 15), 99)  # N1 of pose 1, N2 of pose 3, N8 of pose 4
    _set_pose(folder / SWEEP, (5,), 98)
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems == [
        "joints/m2_q4.tracker.csv line 4: pose 99 (3 shots, lines 4, 11, 15) is not in joints/m2_q4.robot.csv",
        "joints/m2_q4.tracker.csv line 5: pose 98 is not in joints/m2_q4.robot.csv",
    ]


def test_shot_lines_across_a_comment_are_still_a_range(folder: Path) -> None:
    _set_pose(folder / SWEEP, range(16, 19), 12)
    lines = _lines(folder / SWEEP)
    lines.insert(16, "# tracker re-levelled")  # after line 16: the shots are now on lines 16, 18, 19
    (folder / SWEEP).write_text("\n".join(lines), encoding="utf-8")
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert info.value.problems[0] == (
        "joints/m2_q4.tracker.csv line 16: pose 12 (3 shots, lines 16–19) is not in joints/m2_q4.robot.csv"
    )


def test_many_poses_missing_from_the_log_keep_the_problem_cap(folder: Path) -> None:
    template = _lines(folder / SWEEP)[3].split(",")
    pose_index = SWEEP_HEADER.index("pose")
    target_index = SWEEP_HEADER.index("target")
    rows = []
    for pose in range(101, 131):  # 30 poses × 3 nests, none in the log
        for target in ("N1", "N2", "N8"):
            fields = list(template)
            fields[pose_index], fields[target_index] = str(pose), target
            rows.append(",".join(fields))
    _append(folder / SWEEP, "\n".join(rows))
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    problems = info.value.problems
    assert len(problems) == 30  # one per pose, not 90
    assert (
        problems[0]
        == "joints/m2_q4.tracker.csv line 19: pose 101 (3 shots, lines 19–21) is not in joints/m2_q4.robot.csv"
    )
    assert (
        problems[-1]
        == "joints/m2_q4.tracker.csv line 106: pose 130 (3 shots, lines 106–108) is not in joints/m2_q4.robot.csv"
    )
    shown = str(info.value).split("\n")
    assert len(shown) == 21 and shown[:20] == problems[:20]
    assert shown[-1] == "… and 10 more problems"


def test_error_carries_file_and_line(folder: Path) -> None:
    _set_field(folder / SWEEP, 17, "x", "abc")
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert (info.value.file, info.value.line) == (SWEEP, 17)
    assert isinstance(info.value, ValueError)


def test_all_problems_are_reported_at_once(folder: Path) -> None:
    _set_field(folder / SWEEP, 5, "x", "abc")
    _set_field(folder / SWEEP, 17, "pose", "x")
    _set_field(folder / "links/m1.tracker.csv", 5, "target", "NOPE")
    with pytest.raises(CampaignError) as info:
        cp.read_campaign(folder)
    assert len(info.value.problems) == 3
    assert re.search(r"joints/m2_q4\.tracker\.csv line 5: .*'abc'", str(info.value))
    assert re.search(r"joints/m2_q4\.tracker\.csv line 17: .*'pose'", str(info.value))
    assert re.search(r"links/m1\.tracker\.csv line 5: unknown target 'NOPE'", str(info.value))


def test_decimal_point_in_a_decimal_comma_export_is_refused(tmp_path: Path) -> None:
    folder = make_campaign(tmp_path / "eu", delimiter=";", decimal=",")
    _set_field(folder / SWEEP, 17, "x", "12.5", delimiter=";")
    with pytest.raises(CampaignError, match=r"joints/m2_q4\.tracker\.csv line 17: column 'x': not a number: '12\.5'"):
        cp.read_campaign(folder)


def test_read_session_on_a_vanished_file(folder: Path) -> None:
    config = cp.load_config(folder)
    ref = next(r for r in cp.discover_sessions(folder) if r.key == "links/m1")
    (folder / "links/m1.tracker.csv").unlink()
    with pytest.raises(CampaignError, match=r"links/m1\.tracker\.csv: missing file"):
        cp.read_session(ref, config)


def test_not_a_campaign_folder(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match=r"campaign\.yaml: not found in"):
        cp.load_config(tmp_path)


def test_schema_file_is_valid_draft_2020_12() -> None:
    import jsonschema

    schema = yaml.safe_load(cp.SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"].endswith("2020-12/schema")

    def walk(node, where="$"):
        if isinstance(node, dict):
            if node.get("type") == "object":
                assert node.get("additionalProperties") is False, where
            for key, value in node.items():
                walk(value, f"{where}.{key}")

    walk(schema)
