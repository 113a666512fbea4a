"""The report's end-effector parts (groups 5 and 6), on the fixture's tool/ee1 session, and the
report of a campaign without a tool/ session."""

from __future__ import annotations

import dataclasses
import re
from html import unescape
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.identify import identify
from calib.identify.tool_names import CONVENTION
from calib.params import END_EFFECTOR_GROUPS
from calib.report import load_results
from calib.report.html import endeffector_section, render_report, write_report
from tests.support.results import _cells, _plot, _rows, _values, _without_scripts, write_results


@pytest.fixture(scope="module")
def results(tmp_path_factory, fixture_result) -> dict:
    return write_results(fixture_result, tmp_path_factory.mktemp("results") / "fixture")


@pytest.fixture(scope="module")
def tables(results) -> dict[str, pd.DataFrame]:
    """The end-effector artifacts the report was given, read back."""
    return {Path(p).stem: pd.read_parquet(p) for p in results["endeffector"]}


@pytest.fixture(scope="module")
def text(tmp_path_factory, fixture_result, results) -> str:
    out = tmp_path_factory.mktemp("reports") / "fixture" / "report.html"
    write_report(out, fixture_result.campaign.root, results)
    return out.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def no_tool(tmp_path_factory, fixture_result) -> tuple[str, str]:
    """The fixture without its tool/ session: groups 1–4 by direct measurement, groups 5 and 6
    nominal. Returns (the reason the parameter table gives, the report)."""
    c = fixture_result.campaign
    sessions = {k: v for k, v in c.sessions.items() if not k.startswith("tool/")}
    ident = identify(sessions, c.config, c.nominal, c.smr_radius)
    assert ident.end_effector is None
    why = ident.parameters.loc[ident.parameters["group"].isin(END_EFFECTOR_GROUPS), "method"].unique()
    assert len(why) == 1 and why[0].startswith("nominal: the campaign has no tool/ session")
    sim = dataclasses.replace(fixture_result, campaign=dataclasses.replace(c, sessions=sessions), ident=ident)
    root = tmp_path_factory.mktemp("results-no-tool") / "fixture"
    inputs = write_results(sim, root)
    assert inputs["endeffector"] == []
    out = root.parent / "report.html"
    write_report(out, c.root, inputs)
    return str(why[0]), out.read_text(encoding="utf-8")


def _text(html: str) -> str:
    return unescape(re.sub(r"<[^>]+>", "", html))


def _section(text: str, anchor: str) -> str:
    start = text.index(f'<h2 id="{anchor}"')
    end = text.find("<h2 ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _group_heads(text: str, table: str) -> list[str]:
    t = re.search(rf'<table class="{table}">.*?</table>', text, flags=re.DOTALL).group(0)
    return [_text(h) for h in re.findall(r'<tr class="group"><th colspan="\d+">(.*?)</th>', t)]


# --------------------------------------------------------------------------- with tool sessions


def test_section_is_in_the_nav_after_the_fits(text):
    nav = re.search(r"<nav>(.*?)</nav>", text).group(1)
    # the certificate and the results, then the appendices
    order = ["summary", "signoff", "iso", "validation", "parameters", "method", "campaign", "fits", "outliers"]
    order += ["endeffector", "uncertainty"]
    assert re.findall(r'href="#([^"]+)"', nav) == order
    assert re.findall(r'<(?:section|h2) id="([^"]+)"', text) == ["summary", *order[1:]]  # the summary's is a section
    assert "End-effector identification</h2>" in text


def test_observable_combinations_are_the_artifact_values(text, tables, fixture_result):
    comb = tables["combinations"]
    assert list(comb["combination"]) == ["d_f1 + dq1", "d_f2 − d_f1", "d_fw + smr_x", "smr_y", "smr_z", "dq6", "b_q1"]
    rows = [_cells(r) for r in _rows(_section(text, "endeffector"), "comb-row")]
    expected = []
    for r in comb.itertuples(index=False):
        dec = 4 if r.unit == "deg" else 3
        expected.append([r.combination, r.unit, f"{r.value:.{dec}f} ± {r.std:.{dec}f}"])
    assert rows == expected
    as_shown = {r[0]: r[2] for r in rows}
    # the fixture's truth: b_q1 0.076, d_f2 − d_f1 = 189.7 − 60.25
    assert abs(float(as_shown["b_q1"].split(" ± ")[0]) - 0.076) < 0.005
    assert abs(float(as_shown["d_f2 − d_f1"].split(" ± ")[0]) - 129.45) < 0.05
    # the same numbers as the fit itself
    fit = fixture_result.ident.end_effector.combinations().set_index("combination")
    np.testing.assert_allclose(comb.set_index("combination").loc[fit.index, "value"], fit["value"], rtol=0, atol=1e-12)


def test_identifiability_rows(text, tables):
    ident = tables["identifiability"]
    section = _section(text, "endeffector")
    rows = [_cells(r) for r in _rows(section, "svd-row")]
    assert len(rows) == len(ident) == 11 + 7
    for r, cells in zip(ident.itertuples(index=False), rows):
        assert cells[:5] == [str(r.index), f"{r.singular_value:.3g}", f"{r.relative:.3g}", r.status, r.direction]
    null = ident[ident["status"] == "null"]
    assert list(null["problem"]) == ["all groups 5-6"] * 4
    conv = {cells[4]: unescape(cells[5]) for cells in rows if cells[3] == "null"}
    # each null direction, the parameter that is held and why
    held = dict(zip(null["direction"], CONVENTION))
    assert set(held.values()) == set(CONVENTION)
    assert conv == {d: f"{name}: {CONVENTION[name]}" for d, name in held.items()}
    assert conv["+1 d_fw −1 smr_x"].startswith("d_fw: held at nominal: only d_fw + smr_x is seen")
    assert conv["−1 d_f1 −1 d_f2 +1 dq1"].startswith("dq1: held at 0")
    assert all(cells[5] == "" for cells in rows if cells[3] == "observable")
    after = ident.loc[ident["problem"] == "after the convention", "condition"].iloc[0]
    assert 1 < after < 1e4 and np.isinf(ident.loc[ident["problem"] == "all groups 5-6", "condition"].iloc[0])
    assert _group_heads(section, "identifiability") == [
        "All of groups 5–6 (11 parameters) — condition number ∞, 4 null directions",
        f"After the convention (7 parameters) — condition number {after:.3g}, 0 null directions",
    ]
    summary = _text(re.search(r'<p class="summary ee-summary">(.*?)</p>', section).group(1))
    assert f"condition number after the convention {after:.3g}" in summary


def test_tool_residuals_plot_rms_and_no_outliers(text, tables):
    resid = tables["residuals"]
    assert len(resid) == 80 and not resid["outlier"].any()
    rms = float(np.sqrt(np.mean(resid["r"] ** 2)))
    section = _section(text, "endeffector")
    summary = _text(re.search(r'<p class="summary ee-summary">(.*?)</p>', section).group(1))
    assert (
        f"the tool SMR's shots of tool/ee1: 80 shots, 0 outliers left out; RMS of the residuals {1000 * rms:.1f} µm"
    ) in summary
    assert "Groups 1–4 were fitted again with them" in summary
    data, layout = _plot(text, "fig-ee-residuals")
    assert [t["name"] for t in data] == ["tool/ee1", f"RMS {1000 * rms:.1f} µm", "r_x", "r_y", "r_z"]
    assert layout["yaxis"]["type"] == "log"
    by_pose = resid.sort_values("pose")
    np.testing.assert_allclose(_values(data[0]["x"]), by_pose["pose"])
    np.testing.assert_allclose(_values(data[0]["y"]), 1000 * by_pose["r"], rtol=1e-9)
    np.testing.assert_allclose(_values(data[1]["y"]), [1000 * rms] * 2, rtol=1e-9)
    np.testing.assert_allclose(_values(data[4]["y"]), 1000 * by_pose["rz"], rtol=1e-9)
    assert "No outliers: every tool shot is in the fit." in section and not _rows(section, "outlier-row")


def test_outliers_are_listed_by_file_and_line(results, fixture_result):
    res = load_results(fixture_result.campaign.root, results)
    resid = res.endeffector["residuals"].copy()
    bad = resid.index[[56, 11]]  # shown by line, whatever the order in the table
    resid.loc[bad, ["rx", "r"]] = [[0.4, 0.4], [-1.2, 1.2]]
    resid.loc[bad, "outlier"] = True
    res.endeffector["residuals"] = resid
    section = endeffector_section(res)
    rows = [_cells(r) for r in _rows(section, "outlier-row")]
    expected = [
        [
            f"{r.session}.tracker.csv",
            str(r.line),
            str(r.pose),
            f"{r.r:.3f}",
            f"{r.rx:.3f}",
            f"{r.ry:.3f}",
            f"{r.rz:.3f}",
        ]
        for r in resid.loc[bad].sort_values("line").itertuples(index=False)
    ]
    assert rows == expected
    assert rows[0][0] == "tool/ee1.tracker.csv" and rows[0][3] == "1.200" and rows[1][3] == "0.400"
    assert "2 outliers left out of the fit:" in _text(section) and "No outliers" not in section
    inliers = resid.loc[~resid["outlier"], "r"]
    rms = float(np.sqrt(np.mean(inliers**2)))
    assert f"80 shots, 2 outliers left out; RMS of the residuals {1000 * rms:.1f} µm" in _text(section)
    data, _ = _plot(section, "fig-ee-residuals")
    marked = next(t for t in data if t["name"].startswith("outliers"))
    assert marked["name"] == "outliers (2, left out)"
    np.testing.assert_allclose(sorted(_values(marked["y"])), [400.0, 1200.0])
    assert len(_values(data[0]["y"])) == 78


def test_groups_5_and_6_and_the_refined_groups(text, tables):
    """Detailed in test_report.test_parameter_table_like_table_4; here against the artifact."""
    section = _section(text, "parameters")
    ee = tables["parameters"].set_index("parameter")
    rows = {c[0]: c for c in map(_cells, _rows(section, "param-row"))}
    for name, r in ee.iterrows():
        dec = 4 if r.unit == "deg" else 3
        if r.group < 5:
            assert rows[name][3] == f"{r.direct:.{dec}f} ± {r.direct_std:.{dec}f}"
            assert rows[name][4] == f"{r.identified:.{dec}f} ± {r['std']:.{dec}f}"
        elif np.isfinite(r["std"]):
            assert rows[name][3] == "—" and rows[name][4] == f"{r.identified:.{dec}f} ± {r['std']:.{dec}f}"
        else:
            assert rows[name][4] == "nominal" and unescape(rows[name][8]).startswith(CONVENTION[name])


def test_iso_summary_says_the_program_is_compensated(text, fixture_result):
    b_q1 = fixture_result.ident.calibrated["b_q1"]
    assert b_q1 > 0
    summary = _text(re.search(r'<p class="summary iso-summary">(.*?)</p>', text, flags=re.DOTALL).group(1))
    assert (
        f"The after-calibration ISO program is compensated for the guide's backlash (calibrated b_q1 = {b_q1:.3f} mm)"
    ) in summary


def test_the_report_names_no_file_the_reader_does_not_have(text, no_tool):
    for page in (text, no_tool[1]):
        # the page without plotly.js itself (the figures' own scripts stay)
        scripts = re.findall(r"<script\b[^>]*>.*?</script>", page, flags=re.DOTALL)
        lib = next(s for s in scripts if "* plotly.js v" in s)
        rest = page.replace(lib, "")
        for word in ("MODEL.md", "CAMPAIGN.md", "shared", "docs/"):
            assert word not in rest, word
        assert not re.search(r"\bspec(?:ification)?s?\b", rest, flags=re.IGNORECASE)
    # the fact itself, where the report used to point to the docs
    said = " ".join(_text(_without_scripts(text)).split())
    assert "see the project's docs" not in said
    assert (
        'Its "before" figures rest on geometry the paper does not give (the tool and carriage dimensions d_e, d_f, '
        "d_fw, the SMR offset, the home pose, where the test box sits)"
    ) in said


def test_partial_inputs_without_the_end_effector_tables(results, fixture_result):
    """A campaign with tool sessions but no end-effector tables: the section says so."""
    inputs = {k: v for k, v in results.items() if k != "endeffector"}
    page = render_report(load_results(fixture_result.campaign.root, inputs))
    section = _section(page, "endeffector")
    assert "No end-effector tables (endeffector/*.parquet) were given." in section
    assert "Direct ± u" not in page  # no direct values to show beside the refined ones
    assert len(_rows(page, "param-row")) == 37


# --------------------------------------------------------------------------- without tool sessions


def test_no_tool_session_groups_5_and_6_stay_nominal(no_tool):
    why, page = no_tool
    assert 'id="endeffector"' not in page and "#endeffector" not in page
    assert "End-effector identification" not in page and "fig-ee-residuals" not in page
    section = _section(page, "parameters")
    sentence = _text(re.search(r'<p class="summary params-nominal">(.*?)</p>', section).group(1))
    reason = why.removeprefix("nominal: ")
    assert sentence == (
        f"Groups 5 (tool and carriage) and 6 (joint backlash) stay at their nominal values: {reason}. "
        "This report therefore has no end-effector section."
    )
    head = _cells(re.search(r'<table class="parameters">.*?</thead>', section, flags=re.DOTALL).group(0))
    assert head == ["Parameter", "Unit", "Nominal", "Identified ± u", "U (k = 2)", "Identified − nominal", "Method"]
    rows = {c[0]: c for c in map(_cells, _rows(section, "param-row"))}
    nominal = {c[0] for c in map(_cells, _rows(section, "param-row nominal"))}
    assert len(rows) == 37 and len(nominal) == 11
    assert all(rows[n][3:] == ["nominal", "—", "—", ""] for n in nominal)  # the method once, in the header
    heads = _group_heads(section, "parameters")
    assert heads[4] == f"Group 5: tool and carriage — {why}"
    assert heads[5] == f"Group 6: joint backlash — {why}"
    # the sentence, 2 headers, and the summary's warning
    assert _without_scripts(page).count("the campaign has no tool/ session") == 4
    summary = re.search(r'<section id="summary".*?</section>', page, flags=re.DOTALL).group(0)
    warnings = [_text(w) for w in re.findall(r"<li>(.*?)</li>", summary)]
    assert sentence.removesuffix(" This report therefore has no end-effector section.") in warnings
    assert "direct measurement as prior" not in page
    summary = _text(re.search(r'<p class="summary iso-summary">(.*?)</p>', page, flags=re.DOTALL).group(1))
    assert "no backlash compensation: the calibrated model's b_q1 is 0" in summary
    assert page.count("Plotly.newPlot(") == 5


def test_the_lack_of_fit_is_drawn_where_a_map_was_identified() -> None:
    from calib.identify.lack_of_fit import COLUMNS
    from calib.report.sections.lack_of_fit import lack_of_fit_data

    rows = [
        ("q3", "data", 10.0, 0.0030, 0.0001, float("nan"), "deg", "deg"),
        ("q3", "map", 10.0, 0.0029, float("nan"), 0.0004, "deg", "deg"),
        ("q3", "summary", float("nan"), 0.0025, 0.0003, float("nan"), "deg", ""),
        ("tool y", "data", 100.0, 0.012, 0.004, float("nan"), "mm", "mm"),
        ("tool y", "summary", float("nan"), 0.012, 0.004, float("nan"), "mm", ""),
    ]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    shown = lack_of_fit_data(table)
    assert shown["lines"] == [
        "q3's transmission error RMS 2.5 → 0.3 mdeg",
        "tool SMR residual along y_W RMS 12.0 → 4.0 µm",
    ]
    assert shown["mapped"] and 'id="fig-lack-of-fit"' in str(shown["figure"])
    # without a map (the curves all zero) before and after are the same: no figure
    flat = table.assign(value=table["value"].where(table["row"] != "map", 0.0))
    assert lack_of_fit_data(flat)["figure"] is None and not lack_of_fit_data(flat)["mapped"]
    assert lack_of_fit_data(None) is None


def test_every_panel_of_the_lack_of_fit_is_titled_by_what_it_shows() -> None:
    from calib.identify.lack_of_fit import COLUMNS
    from calib.report.sections.lack_of_fit import lack_of_fit_figure, summary_lines

    nan = float("nan")
    rows = [
        (name, "data", 10.0, 0.01, 0.005, nan, "mm", x_unit)
        for name, x_unit in (("tool x", "mm"), ("tool vs q2", "deg"), ("guide z", "mm"), ("links/m1 vs q3", "deg"))
    ]
    rows += [
        ("q4", "map", 10.0, 0.001, nan, 0.0004, "deg", "deg"),
        ("links/m1", "summary", nan, 0.012, 0.008, nan, "mm", ""),
    ]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    titles = [a.text for a in lack_of_fit_figure(table).layout.annotations]
    assert titles == [
        "tool SMR residual along x_W",
        "tool SMR |residual| against q2",
        "guide SMR residual along z₀",
        "links/m1: nests' |residual| against q3",
        "q4's transmission error",
    ]
    assert summary_lines(table) == ["links/m1: nests' residual RMS 12.0 → 8.0 µm"]


def test_a_refined_joint_map_is_named_with_what_the_data_determine() -> None:
    from calib.error_maps import ErrorMaps, JointMap
    from calib.identify.error_maps import MapFit, maps_table
    from calib.report.sections.endeffector import map_rows

    maps = ErrorMaps(
        joints={
            "q2": JointMap(0.0, (0.0021,), (-0.0005,), (-60.0, 70.0)),
            "q3": JointMap(0.0, (0.002, 0.001), (0.0, -0.001), (-60.0, 70.0)),
            "q4": JointMap(0.0, (), (), (-60.0, 70.0)),
        }
    )
    sweep = MapFit("q2", 1, ("sin1", "cos1"), (0.0021, -0.0005), (0.0003, 0.0004), 0.003, 0.001, 25, "deg")
    terms = ("sin1", "cos1", "sin2", "cos2")
    refined = MapFit("q3", 2, terms, (0.002, 0.0, 0.001, -0.001), (0.0047, 0.0046, 0.0024, 0.0023), 0.003,
                     0.001, 25, "deg", determined=2)  # fmt: skip
    shown = map_rows(maps_table(maps, joint_fits=[sweep, refined]))
    by_map = {r["map"]: r for r in shown["rows"]}
    assert set(by_map) == {
        "transmission error of q2",
        "transmission error of q3 (refined with the tool shots: the data determine 2 of its 4 coefficients' "
        "directions, the rest is their prior of ±5 mdeg)",
    }
    refined_row = by_map[next(k for k in by_map if "q3" in k)]
    assert refined_row["order"] == "2"
    assert refined_row["terms"] == "sin1 2.00 ± 4.70, cos1 0.00 ± 4.60, sin2 1.00 ± 2.40, cos2 -1.00 ± 2.30"
    assert shown["zero"] == ["transmission error of q4", "the carriage's path"]
