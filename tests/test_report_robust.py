"""The report names every rejected shot and every tracker station."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from calib.identify.stations import Station
from calib.report import load_results
from calib.report.html import facts_section, outliers_section, rejected_shots
from tests.support.results import write_results


@pytest.fixture(scope="module")
def res(tmp_path_factory, fixture_result):
    root = tmp_path_factory.mktemp("results") / "fixture"
    return load_results(fixture_result.campaign.root, write_results(fixture_result, root))


def test_every_station_is_shown(res, fixture_result) -> None:
    assert set(res.stations) == set(fixture_result.ident.stations)
    html = facts_section(res)
    rows = re.findall(r'<tr class="session-row">(.*?)</tr>', html)
    assert len(rows) == len(res.sessions)
    stations = re.findall(r'<td class="station">([^<]*)</td>', html)
    assert stations.count("same station") == len(res.sessions) - 1  # all but world/nests, which has none
    assert "assumed not to have moved" not in html


def test_sessions_without_reference_shots_say_the_tracker_was_assumed_still(res) -> None:
    assumed = {
        k: Station(k, "assumed", st.T_L0_Ls, st.cov, st.sigma, st.offset, {}, st.layout_rms, 0)
        for k, st in res.stations.items()
    }
    old = type(res)(**{**res.__dict__, "stations": assumed})
    html = facts_section(old)
    assert f"{len(assumed)} session(s) have no reference shots" in html
    assert "the tracker was <b>assumed not to have moved</b> since world/nests" in html


def test_rejected_shots_are_named_with_file_and_line(res, fixture_result) -> None:
    table = rejected_shots(res)
    direct = pd.concat([fixture_result.ident.world.outliers, *(a.outliers for a in fixture_result.ident.axes.values())])
    assert len(table) == len(direct) + int(fixture_result.ident.end_effector.residuals["outlier"].sum())
    planted = pd.DataFrame(
        {
            "session": ["world/plate"],
            "line": [14],
            "pose": [3],
            "target": ["PLATE03"],
            "fit": ["plate plane"],
            "residual": [1.995],
            "threshold": [0.03],
            "sigmas": [343.5],
            "p": [0.0],
        }
    )
    res2 = type(res)(**{**res.__dict__, "outliers": pd.concat([res.outliers, planted], ignore_index=True)})
    html = outliers_section(res2)
    row = re.search(r"<tr><td class=\"code\">world/plate\.tracker\.csv</td>(.*?)</tr>", html)
    assert row is not None
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", row.group(1))
    assert cells == ["14", "3", "PLATE03", "plate plane", "1.995", "0.030", "343.5", "gross error"]
    assert f"{len(table) + 1} shot(s) were left out: each lay further from its fit than a clean shot does" in html
    assert "with a chance of\n2.0e-06 (set so that about 1 % of clean campaigns lose any shot at all)" in html


def test_a_shot_just_past_the_threshold_is_not_called_a_gross_error(res) -> None:
    near = pd.DataFrame(
        {
            "session": ["world/plate"],
            "line": [15],
            "pose": [4],
            "target": ["PLATE04"],
            "fit": ["plate plane"],
            "residual": [0.0281],
            "threshold": [0.0275],
            "sigmas": [5.6],
            "p": [2.0e-8],
        }
    )
    res2 = type(res)(**{**res.__dict__, "outliers": near})
    row = re.search(r"<tr><td class=\"code\">world/plate\.tracker\.csv</td>(.*?)</tr>", outliers_section(res2))
    assert row is not None
    assert re.findall(r"<td[^>]*>([^<]*)</td>", row.group(1))[-2:] == ["5.6", "beyond noise"]


def test_no_rejection_says_so(res) -> None:
    empty = res.outliers.iloc[:0]
    clean = type(res)(
        **{
            **res.__dict__,
            "outliers": empty,
            "endeffector": {**res.endeffector, "residuals": res.endeffector["residuals"].assign(outlier=False)},
        }
    )
    assert "No shot was left out: every fit kept all of its shots." in outliers_section(clean)
