"""The HTML report (issue #3 point 4), on the fixture campaign's real results artifacts."""

from __future__ import annotations

import json
import re
import shutil
from html import unescape
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml

from calib import artifact
from calib.campaign import pose_rows
from calib.identify.fit_quality import fit_quality
from calib.iso.acceptance import acceptance_limits, acceptance_rule, verdict
from calib.iso.assess import iso_shots_world
from calib.iso.metrics import vap_p1
from calib.report import CampaignResults, load_results
from calib.report.html import (
    SHORT_ARC_WEIGHT,
    WARN_ARC_DEG,
    WARN_CHI2,
    artifact_paths,
    certificate_data,
    facts_section,
    fits_section,
    provenance_records,
    render_report,
    report_id,
    write_report,
)
from tests.support.results import (
    EVIL_NEST,
    EVIL_STEM,
    _cells,
    _plot,
    _rows,
    _values,
    _without_scripts,
    evil_campaign,
    write_results,
)


@pytest.fixture(scope="module")
def results(tmp_path_factory, fixture_result):
    root = tmp_path_factory.mktemp("results") / "fixture"
    return write_results(fixture_result, root)


@pytest.fixture(scope="module")
def report(tmp_path_factory, fixture_result, results) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("reports") / "fixture" / "report.html"
    write_report(out, fixture_result.campaign.root, results)
    return out, out.read_text(encoding="utf-8")


def _fit_summary(text: str) -> str:
    """The circle-fit summary line, as text."""
    p = re.search(r'<p class="summary fit-summary">(.*?)</p>', text, flags=re.DOTALL).group(1)
    return re.sub(r"<[^>]+>", "", p)


# --------------------------------------------------------------------------- self-contained


def test_one_self_contained_file_that_loads_nothing(report):
    path, text = report
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert [p.name for p in path.parent.iterdir()] == ["report.html"]  # no temporary file left
    # plotly.js inlined exactly once; one drawing script per figure; no MathJax
    assert text.count("* plotly.js v") == 1
    # the circle-fit residuals (small multiples), the tool fit's residuals, the ISO points, 2 P1 plots, the box
    assert text.count("Plotly.newPlot(") == 7
    assert text.count('"showSendToCloud": false') == 7  # no "Share chart" upload button
    assert not re.search(r"<script\b[^>]*\bsrc\s*=", text, flags=re.IGNORECASE)
    assert not re.search(r"<link\b", text, flags=re.IGNORECASE)
    outside = _without_scripts(text)
    assert "mathjax" not in outside.lower()
    assert not re.search(r"\b(?:src|href)\s*=\s*[\"']?\s*(?:https?:)?//", outside, flags=re.IGNORECASE)
    assert not re.search(r"@import|url\s*\(|<iframe|<img|<object|<embed", outside, flags=re.IGNORECASE)
    assert all(h.startswith("#") for h in re.findall(r'href="([^"]*)"', outside))


# --------------------------------------------------------------------------- content


def test_campaign_facts_and_sessions(report, fixture_result):
    _, text = report
    c = fixture_result.campaign
    table = re.search(r'<table class="facts">.*?</table>', text, flags=re.DOTALL).group(0)
    facts = {cells[0]: cells[1] for cells in map(_cells, re.findall(r"<tr>.*?</tr>", table, flags=re.DOTALL))}
    assert facts["Campaign"] == "fixture"
    assert facts["Robot"] == "MedRUE"
    assert facts["Laser tracker"] == "FARO ION" and facts["Tracker serial"] == "SIM-0001"
    assert facts["SMR diameter"] == "38.1 mm"
    times = pd.concat([pd.to_datetime(df["time"]) for df in c.sessions.values()])
    assert facts["Measured"] == (f"{times.min():%Y-%m-%d %H:%M:%S} → {times.max():%Y-%m-%d %H:%M:%S}")
    rows = {cells[0]: cells for cells in map(_cells, _rows(text, "session-row"))}
    assert set(rows) == set(c.sessions)
    for key, df in c.sessions.items():
        at_poses = pose_rows(df)  # reference shots (pose -1) are not a pose
        assert rows[key][2:6] == [
            str(len(df)),
            str(at_poses["pose"].nunique()),
            str(at_poses["target"].nunique()),
            str(len(df) - len(at_poses)),
        ]
    assert rows["joints/m2_q4"][1:6] == ["sweep", "408", "66", "6", "12"]
    assert rows["tool/ee1"][1:6] == ["tool", "92", "80", "1", "12"]


def test_dates_with_utc_offsets_and_missing_times():
    sessions = {
        "world/nests": pd.DataFrame({"pose": [1, 2], "time": ["2026-11-02T08:00:00+01:00", ""]}),
        "world/plate": pd.DataFrame({"pose": [1], "time": ["2026-11-02T09:30:00Z"]}),
        "world/origin": pd.DataFrame({"pose": [1]}),
    }
    text = facts_section(CampaignResults(Path("."), {}, "x", sessions=sessions))
    assert "2026-11-02 07:00:00 UTC → 2026-11-02 09:30:00 UTC" in text
    origin = next(_cells(r) for r in _rows(text, "session-row") if "world/origin" in r)
    assert origin[-2:] == ["—", "—"]


def test_parameter_table_like_table_4(report, fixture_result):
    _, text = report
    p = fixture_result.ident.parameters.set_index("parameter")
    direct = fixture_result.ident.end_effector.direct
    direct_std = fixture_result.ident.end_effector.direct_std
    head = _cells(re.search(r'<table class="parameters">.*?</thead>', text, flags=re.DOTALL).group(0))
    assert head == [
        "Parameter",
        "Unit",
        "Nominal",
        "Direct ± u",
        "Calibrated ± u",
        "U (k = 2)",
        "Calibrated − nominal",
        "Calibrated − direct",
        "Method",
    ]
    rows = {cells[0]: cells for cells in map(_cells, _rows(text, "param-row"))}
    assert len(rows) == 37
    l21 = p.loc["l_21"]
    # groups 1–4 refined: the direct value beside the refined one; the shared method is in the group's header
    assert rows["l_21"] == [
        "l_21",
        "mm",
        f"{l21.nominal:.3f}",
        f"{direct['l_21']:.3f} ± {direct_std['l_21']:.3f}",
        f"{l21.identified:.3f} ± {l21['std']:.3f}",
        f"{2 * l21['std']:.3f}",
        f"{l21.identified - l21.nominal:+.3f}",
        "0.000",
        "",
    ]
    assert rows["l_21"][4] == "400.402 ± 0.002"  # the fixture's value, as shown
    l12 = p.loc["l_12"]
    assert rows["l_12"][3] == f"{direct['l_12']:.3f} ± {direct_std['l_12']:.3f}" == "518.603 ± 0.027"
    assert rows["l_12"][4] == f"{l12.identified:.3f} ± {l12['std']:.3f}" == "518.610 ± 0.005"
    assert rows["l_12"][5] == f"{2 * l12['std']:.3f}" == "0.011"  # U = 2u of the unrounded u
    assert rows["l_12"][7] == f"{l12.identified - direct['l_12']:+.3f}"
    dq4 = p.loc["dq4"]
    assert rows["dq4"][4] == f"{dq4.identified:.4f} ± {dq4['std']:.4f}"
    # groups 5 and 6: the end-effector fit's value ± u; four held at nominal by the convention, saying why
    group56 = [n for n in p.index if p.loc[n, "group"] >= 5]
    assert len(group56) == 11 and all(rows[n][3] == "—" for n in group56)
    held = {"d_e1", "d_e2", "d_fw", "dq1"}
    assert {_cells(r)[0] for r in _rows(text, "param-row nominal")} == held
    for n in group56:
        r = p.loc[n]
        if n in held:
            assert rows[n][4:8] == ["nominal", "—", "—", "—"] and unescape(rows[n][8]) == r.method
            assert "not observable from the tool SMR" in rows[n][8]
        else:
            dec = 4 if r.unit == "deg" else 3
            assert rows[n][4] == f"{r.identified:.{dec}f} ± {r['std']:.{dec}f}" and rows[n][8] == ""
            assert rows[n][5] == f"{2 * r['std']:.{dec}f}"
    assert rows["b_q1"][4] == "0.075 ± 0.002"
    heads = re.findall(r'<tr class="group"><th colspan="9">(.*?)</th>', text)
    heads = [re.sub(r"<[^>]+>", "", h) for h in heads]
    assert [h.split(":")[0] for h in heads] == [f"Group {g}" for g in range(1, 7)]
    assert "world" in heads[0] and "link lengths" in heads[3] and "joint backlash" in heads[5]
    refined = p.loc["x_W", "method"]
    assert refined.startswith("refined by the end-effector fit")
    assert all(h.endswith(f" — {refined}") for h in heads[:4])
    fit = p.loc["d_f1", "method"]
    assert heads[4] == f"Group 5: tool and carriage — {fit}, except where a row says otherwise"
    assert heads[5] == f"Group 6: joint backlash — {fit}"
    # each method text once: in its header, or on its own row
    outside = _without_scripts(text)
    assert outside.count(refined) == 4 and outside.count(f"— {fit}") == 2
    summary = re.sub(r"<[^>]+>", "", re.search(r'<p class="summary params-refined">(.*?)</p>', text).group(1))
    assert summary.startswith("Groups 1–4: the Direct column is the value by direct measurement")
    assert "The calibrated model uses the refined value." in summary
    assert "params-nominal" not in text


def _quality(res: CampaignResults) -> pd.DataFrame:
    """The quality stage's table of ``res``'s (edited) axes and estimates, put where the report reads it."""
    res.fit_quality = fit_quality(res.axes_tables, [jp.estimates for jp in res.joints.values()])
    return res.fit_quality


def test_fit_quality_table(report, fixture_result):
    _, text = report
    axes = pd.concat([a.to_table() for a in fixture_result.ident.axes.values()], ignore_index=True)
    rows = _rows(text, "fit-row")
    assert len(rows) == len(axes) == 30  # one per nest estimate
    short = axes[axes["arc_deg"] < 30.0]
    # the ~22° arcs of D_i in the q_a sweeps: down-weighted, so notes, not warnings
    assert len(short) == 6 and set(short["joint"]) == {"D1", "D2"}
    assert not _rows(text, "fit-row warn-row") and "WARNING:" not in _without_scripts(text)
    noted = [_cells(r) for r in _rows(text, "fit-row note-row")]
    assert {(n[0], n[2]) for n in noted} == set(zip(short["session"], short["nest"]))
    est = pd.concat([jp.estimates for jp in fixture_result.ident.joints.values()], ignore_index=True)
    for n in noted:
        w = est[(est["session"] == n[0]) & (est["nest"] == n[2])]["weight"].iloc[0]
        assert w < SHORT_ARC_WEIGHT and n[8] == f"{100 * w:.1f}"
        assert n[-1] == f"note: short arc, down-weighted (weight {100 * w:.1f} %)"
    assert all('<span class="fit-note">note: short arc' in r for r in _rows(text, "fit-row note-row"))
    assert _fit_summary(text).startswith("30 axis estimates from 6 sessions: no warnings, 6 notes.")
    first = _cells(rows[0])
    a = axes.iloc[0]
    assert first[:8] == [
        a.session,
        a.joint,
        a.nest,
        "Φ_L",
        str(a.n_points),
        f"{1000 * a.rms:.1f}",
        f"{a.arc_deg:.1f}",
        f"{a.radius:.3f}",
    ]
    est = fixture_result.ident.joints["m1"].estimates
    w = est[(est["session"] == a.session) & (est["nest"] == a.nest)]["weight"].iloc[0]
    assert first[8] == f"{100 * w:.1f}"
    world = [_cells(r) for r in _rows(text, "world-row")]
    stats = fixture_result.ident.world.stats
    assert world[0][1:3] == [str(int(stats["plate_points"])), f"{1000 * stats['plate_rms']:.1f}"]
    assert world[1][1:3] == [str(int(stats["guide_points"])), f"{1000 * stats['guide_rms']:.1f}"]


def test_fit_quality_flags_rms_and_chi2(results, fixture_result):
    res = load_results(fixture_result.campaign.root, results)
    key = "links/m2"
    t = res.axes_tables[key].copy()
    t.loc[0, "rms"] = 10 * t["rms"].median()
    res.axes_tables[key] = t
    jp = res.joints["m2"]
    e = jp.estimates.copy()
    e.loc[(e["session"] == "joints/m2_q4") & (e["nest"] == "N1"), "chi2"] = WARN_CHI2 + 1
    object.__setattr__(jp, "estimates", e)
    q = _quality(res)
    bad = q[(q["session"] == key) & (q["nest"] == t.loc[0, "nest"]) & (q["joint"] == t.loc[0, "joint"])]
    assert any(w.startswith("RMS") for w in bad["warnings"].iloc[0])
    chi = q[(q["session"] == "joints/m2_q4") & (q["nest"] == "N1")]["warnings"].iloc[0]
    assert chi == [f"χ² {WARN_CHI2 + 1:.1f} > {WARN_CHI2:.0f}: disagrees with the combined point"]
    ok = q[(q["session"] == "joints/m2_q4") & (q["nest"] == "N2")]["warnings"].iloc[0]
    assert ok == []


def test_rms_and_chi2_outliers_warn_on_down_weighted_short_arcs(results, fixture_result):
    """A short arc that is only noted still gets a WARNING for its RMS or χ²."""
    res = load_results(fixture_result.campaign.root, results)
    key = "joints/m2_q4"
    t = res.axes_tables[key].copy()
    t.loc[t["nest"] == "N8", "rms"] = 10 * t["rms"].median()
    res.axes_tables[key] = t
    jp = res.joints["m2"]
    e = jp.estimates.copy()
    e.loc[(e["session"] == key) & (e["nest"] == "N9"), "chi2"] = WARN_CHI2 + 1
    object.__setattr__(jp, "estimates", e)
    q = _quality(res).set_index(["session", "nest"])
    n8, n9, n10 = (q.loc[(key, n)] for n in ("N8", "N9", "N10"))
    assert len(n8.warnings) == 1 and n8.warnings[0].startswith("RMS")
    assert n9.warnings == [f"χ² {WARN_CHI2 + 1:.1f} > {WARN_CHI2:.0f}: disagrees with the combined point"]
    assert n10.warnings == []
    assert all(len(r.notes) == 1 and r.notes[0].startswith("short arc, down-weighted") for r in (n8, n9, n10))
    text = fits_section(res)
    warned = {_cells(r)[2]: _cells(r)[-1] for r in _rows(text, "fit-row warn-row")}
    assert set(warned) == {"N8", "N9"}
    assert all(v.startswith("WARNING: ") and "; note: short arc, down-weighted" in v for v in warned.values())
    assert _fit_summary(text).startswith("30 axis estimates from 6 sessions: 2 WARNINGS, 6 notes.")


def test_short_arc_with_a_large_weight_is_a_warning(results, fixture_result):
    res = load_results(fixture_result.campaign.root, results)
    # a D arc of a sweep that carries much of its joint point's information
    jp = res.joints["m1"]
    e = jp.estimates.copy()
    e.loc[(e["session"] == "joints/m1_q2") & (e["nest"] == "M1N9"), "weight"] = SHORT_ARC_WEIGHT + 0.15
    object.__setattr__(jp, "estimates", e)
    # and B1 (weight ~97 %) fitted on a short arc
    key = "joints/m1_q3"
    t = res.axes_tables[key].copy()
    t.loc[t["nest"] == "M1N4", "arc_deg"] = 20.0
    res.axes_tables[key] = t
    q = _quality(res).set_index(["session", "nest"])
    d = q.loc[("joints/m1_q2", "M1N9")]
    assert d.notes == [] and d.warnings == [
        f"short arc (22.2° < {WARN_ARC_DEG:.0f}°) with weight 40.0 % ≥ 25 % of its joint point's information"
    ]
    b = q.loc[(key, "M1N4")]
    assert b.notes == [] and len(b.warnings) == 1 and b.warnings[0].startswith("short arc (20.0° < 30°) with weight 97")
    text = fits_section(res)
    warned = {_cells(r)[2] for r in _rows(text, "fit-row warn-row")}
    assert warned == {"M1N9", "M1N4"} and len(_rows(text, "fit-row note-row")) == 5
    assert _fit_summary(text).startswith("30 axis estimates from 6 sessions: 2 WARNINGS, 5 notes.")


def test_iso_tables_and_summary(report, results, fixture_result):
    _, text = report
    iso = {m: pd.read_parquet(p) for m, p in zip(("nominal", "calibrated"), results["iso"])}
    c = fixture_result.campaign
    vap = {
        m: vap_p1(
            iso_shots_world(
                fixture_result.ident.world, {k: v for k, v in c.sessions.items() if k.startswith(f"iso/{m}/")}
            )
        )
        for m in iso
    }
    assert all(0 < v < 1 for v in vap.values())
    before, after = iso["nominal"], iso["calibrated"]
    apa_b, apa_a = before["APA"].max(), after["APA"].max()
    rpa_b, rpa_a = np.nanmax(before["RPA"]), np.nanmax(after["RPA"])
    assert f"max APA {apa_b:.3f} mm → {apa_a:.3f} mm ({apa_b / apa_a:.1f}× better)" in text
    assert f"max RPA {rpa_b:.3f} mm → {rpa_a:.3f} mm ({rpa_b / rpa_a:.1f}× better)" in text
    assert apa_a < 0.05  # the fixture's simulated robot has no error the model misses
    vb, va = vap["nominal"], vap["calibrated"]
    factor = "unchanged" if 1 / 1.05 < vb / va < 1.05 else f"{vb / va:.1f}× better"
    assert f"vAP at P1 {vb:.3f} mm → {va:.3f} mm ({factor})" in text
    for model, df in iso.items():
        table = re.search(rf'<table class="iso iso-{model}">.*?</table>', text, flags=re.DOTALL).group(0)
        head = _cells(re.search(r"<thead>.*?</thead>", table, flags=re.DOTALL).group(0))
        assert head == ["mm", *[f"P{i}" for i in range(1, 10)]]
        rows = {r[0]: r[1:] for r in map(_cells, re.findall(r"<tr.*?</tr>", table, flags=re.DOTALL)[1:])}
        assert rows["APA"] == [f"{v:.3f}" for v in df["APA"]]
        assert rows["RPAy"][0] == "—" and rows["RPAy"][1:] == [f"{v:.3f}" for v in df["RPAy"][1:]]
        assert rows["n (shots)"] == ["240"] + ["30"] * 8
        assert rows["vAP at P1"] == [f"{vap[model]:.3f}"] + ["—"] * 8
        assert list(rows) == [
            "n (shots)",
            "APA",
            "U_APA (k = 2)",
            "APAx",
            "APAy",
            "APAz",
            "RP",
            "U_RP (k = 2)",
            "RPx",
            "RPy",
            "RPz",
            "RPA",
            "U_RPA (k = 2)",
            "RPAx",
            "RPAy",
            "RPAz",
            "vAP at P1",
        ]
        # each main metric's U, as the ISO table has it (none for RPA at P1)
        for m in ("APA", "RP"):
            assert rows[f"U_{m} (k = 2)"] == [f"{v:.3f}" for v in df[f"U_{m}"]]
        assert rows["U_RPA (k = 2)"] == ["—"] + [f"{v:.3f}" for v in df["U_RPA"][1:]]


def test_figures_are_embedded(report, results):
    _, text = report
    ids = re.findall(r'<div id="(fig-[^"]+)" class="plotly-graph-div"', text)
    assert ids == [  # the results first, then the appendices
        "fig-iso-points",
        "fig-p1-0",
        "fig-p1-1",
        "fig-iso-box",
        "fig-residuals",
        "fig-ee-residuals",
        "fig-uncertainty",
    ]
    points, layout = _plot(text, "fig-iso-points")
    # before and after ~10⁴× apart: before in mm on the left (x, x3), after in µm on the right (x2, x4)
    assert [(t["type"], t["xaxis"]) for t in points] == [("scatter", x) for x in ("x", "x2", "x3", "x4")]
    assert all(layout[f"yaxis{k}"].get("type", "linear") == "linear" for k in ("", "2", "3", "4"))
    assert layout["yaxis"]["title"]["text"] == "APA (mm)" and layout["yaxis2"]["title"]["text"] == "APA (µm)"
    assert layout["yaxis4"]["title"]["text"] == "RPA (µm)"
    assert [t["name"] for t in points[:2]] == ["before (nominal model)", "after (calibrated model)"]
    iso = {p.stem: pd.read_parquet(p) for p in results["iso"]}
    assert points[1]["x"] == [f"P{i}" for i in range(1, 10)] and points[3]["x"] == [f"P{i}" for i in range(2, 10)]
    np.testing.assert_allclose(_values(points[0]["y"]), iso["nominal"]["APA"].to_numpy(float), rtol=1e-9)
    np.testing.assert_allclose(_values(points[1]["y"]), 1000 * iso["calibrated"]["APA"].to_numpy(float), rtol=1e-9)
    np.testing.assert_allclose(_values(points[3]["y"]), 1000 * iso["calibrated"]["RPA"].to_numpy(float)[1:], rtol=1e-9)
    # the 50 µm limit is far above the after values (≤ 6 µm): named, not drawn
    limits = [a["text"] for a in layout["annotations"] if "limit" in a["text"]]
    assert limits == ["acceptance limit 50 µm (above)"] * 2
    # the values beside the plot
    table = {c[0]: c[1:] for c in map(_cells, _rows(text, "per-point-row"))}
    assert list(table) == [f"P{i}" for i in range(1, 10)]
    b, a = (iso[m].set_index("point") for m in ("nominal", "calibrated"))
    assert table["P5"] == [f"{t.loc['P5', m]:.3f}" for m in ("APA", "RPA", "RP") for t in (b, a)]
    assert table["P1"][2:4] == ["—", "—"]
    box, _ = _plot(text, "fig-iso-box")
    assert [t["type"] for t in box] == ["scatter3d"] * 6  # box, commanded, 2 × (barycentres, APA lines)
    assert box[1]["text"] == [f"P{i}" for i in range(1, 10)]
    residuals, layout = _plot(text, "fig-residuals")
    assert len(residuals) == 2 * 30  # 30 nest estimates over 6 sessions, radial and axial
    # 3 columns × 2 blocks: every radial panel on the first radial axis, every axial on the first axial
    assert [layout[f"yaxis{k}"].get("matches") for k in (2, 3, 7, 8, 9)] == ["y"] * 5
    assert [layout[f"yaxis{k}"].get("matches") for k in (5, 6, 10, 11, 12)] == ["y4"] * 5
    first = [t for t in residuals if t["xaxis"] == "x"]  # joints/m1_q2, radial: six nests
    assert len(first) == 6 and all(t["yaxis"] == "y" for t in first)


# --------------------------------------------------------------------------- escaping, partial inputs


def test_campaign_names_are_escaped(tmp_path, fixture_result):
    campaign = evil_campaign(fixture_result.campaign.root, tmp_path / "evil")
    inputs = write_results(fixture_result, tmp_path / "results", rename_nest={"N1": EVIL_NEST})
    out = tmp_path / "report.html"
    write_report(out, campaign, inputs)
    text = out.read_text(encoding="utf-8")
    assert "<script>alert" not in text and '"&" <b>' not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text  # name and serial, shown as text
    assert "&lt;script&gt;alert(2)&lt;/script&gt;" in text  # the nest, in the fit table and the plot
    table = re.search(r'<table class="facts">.*?</table>', text, flags=re.DOTALL).group(0)
    facts = {cells[0]: cells[1] for cells in map(_cells, re.findall(r"<tr>.*?</tr>", table, flags=re.DOTALL))}
    assert unescape(facts["Laser tracker"]) == 'FARO "&" <b> ION'  # a tag left raw would be stripped here
    assert text.count("<script") == text.count("</script>") == 3 + 7


def test_session_keys_are_escaped(tmp_path, fixture_result, results):
    """A tool session and an ISO session whose file names are markup: every place the report
    names them (sessions table, end-effector summary, rejected shots, ISO heading) shows text."""
    src = Path(results["world"][0]).parent
    root = tmp_path / "results"
    shutil.copytree(src, root)
    inputs = {k: [root / Path(p).relative_to(src) for p in v] for k, v in results.items()}
    renamed = {"tool/ee1": f"tool/{EVIL_STEM}", "iso/nominal/s01": f"iso/nominal/{EVIL_STEM}"}
    for old, new in renamed.items():
        path, to = root / "ingest" / f"{old}.parquet", root / "ingest" / f"{new}.parquet"
        to.parent.mkdir(parents=True, exist_ok=True)
        pd.read_parquet(path).assign(session=new).to_parquet(to)
        path.unlink()
        inputs["ingest"][inputs["ingest"].index(path)] = to
    resid_path = next(p for p in inputs["endeffector"] if p.stem == "residuals")
    resid = pd.read_parquet(resid_path).assign(session=renamed["tool/ee1"])
    resid.loc[resid.index[3], "outlier"] = True  # so that the key is also named as a file
    resid.to_parquet(resid_path)
    out = tmp_path / "report.html"
    write_report(out, fixture_result.campaign.root, inputs)
    text = out.read_text(encoding="utf-8")
    assert "<script>alert(3)" not in text and "alert(3)</script>" not in text
    # plotly.js, its config, the print handler, the figures
    assert text.count("<script") == text.count("</script>") == 3 + 7
    sessions = {unescape(c[0]) for c in map(_cells, _rows(text, "session-row"))}
    assert set(renamed.values()) <= sessions
    summary = unescape(re.sub(r"<[^>]+>", "", re.search(r'<p class="summary ee-summary">(.*?)</p>', text).group(1)))
    assert f"the tool SMR's shots of tool/{EVIL_STEM}: 80 shots, 1 outlier left out" in summary
    files = [unescape(_cells(r)[0]) for r in _rows(text, "outlier-row")]
    assert files == [f"tool/{EVIL_STEM}.tracker.csv"]
    heads = [unescape(re.sub(r"<[^>]+>", "", h)) for h in re.findall(r"<h3>(.*?)</h3>", text)]
    assert f"Before (nominal model) — sessions iso/nominal/{EVIL_STEM}" in heads
    assert "&lt;script&gt;alert(3)&lt;/script&gt;" in _without_scripts(text)


def test_partial_inputs(tmp_path, fixture_result):
    """Without the calibrated ISO assessment nor the circle fits, the report still renders."""
    inputs = write_results(fixture_result, tmp_path / "results", models=("nominal",))
    inputs = {k: v for k, v in inputs.items() if k not in ("axes", "residuals", "joints", "estimates", "fit_quality")}
    inputs["ingest"] = [p for p in inputs["ingest"] if "calibrated" not in p.parts]
    out = tmp_path / "report.html"
    write_report(out, fixture_result.campaign.root, inputs)
    text = out.read_text(encoding="utf-8")
    assert "no calibrated ISO assessment, so no improvement factor" in text
    sessions = {k: v for k, v in fixture_result.campaign.sessions.items() if k.startswith("iso/nominal/")}
    vap = vap_p1(iso_shots_world(fixture_result.ident.world, sessions))
    assert f"vAP at P1 {vap:.3f} mm (no calibrated" in text
    assert "No circle fits" in text and len(_rows(text, "param-row")) == 37
    # the tool fit's residuals, ISO points, one P1 plot, the box, the uncertainty map
    assert text.count("Plotly.newPlot(") == 5
    summary = _summary(text)
    verdict = re.search(r'<p class="verdict verdict-pending">(.*?)</p>', summary, flags=re.DOTALL).group(1)
    assert _plain(verdict) == "PENDING no after-calibration ISO 9283 run (iso/calibrated/) has been measured"
    assert all(
        values.endswith("→ to be measured") and state == "pending" for state, values, _ in _figures(summary).values()
    )
    warnings = [_plain(w) for w in re.findall(r"<li>(.*?)</li>", summary)]
    assert (
        warnings[0] == "the verdict is pending: no after-calibration ISO 9283 run (iso/calibrated/) has been measured"
    )


def test_failed_write_keeps_the_old_report(tmp_path, fixture_result, results):
    out = tmp_path / "report.html"
    out.write_text("old")
    broken = dict(results, world=[tmp_path / "missing.parquet"])
    with pytest.raises(FileNotFoundError):
        write_report(out, fixture_result.campaign.root, broken)
    assert out.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["report.html"]


# --------------------------------------------------------------------------- the certificate summary


def _summary(text: str) -> str:
    return re.search(r'<section id="summary".*?</section>', text, flags=re.DOTALL).group(0)


def _plain(html: str) -> str:
    return " ".join(unescape(re.sub(r"<[^>]+>", " ", html)).split())


def _figures(summary: str) -> dict[str, tuple[str, str, str]]:
    """metric -> (its state class, "before → after mm", the limit line) of the summary's large figures."""
    return {metric: (state, values, limit) for metric, (state, values, _, limit) in _figure_lines(summary).items()}


def _figure_lines(summary: str) -> dict[str, tuple[str, str, str, str]]:
    """metric -> (state class, "before → after mm", "U (k = 2): … → …", the limit line)."""
    found = re.findall(
        r'<div class="cert-figure state-(\w+)" data-metric="(\w+)">.*?<div class="cert-values">(.*?)</div>\s*'
        r'<div class="cert-u">(.*?)</div>\s*<div class="cert-limit">(.*?)</div>',
        summary,
        flags=re.DOTALL,
    )
    return {metric: (state, _plain(values), _plain(u), _plain(limit)) for state, metric, values, u, limit in found}


def _with_acceptance(src: Path, dst: Path, acceptance: dict) -> Path:
    """A copy of the fixture's campaign.yaml (and model) with ``acceptance`` limits."""
    dst.mkdir(parents=True, exist_ok=True)
    cfg = yaml.safe_load((src / "campaign.yaml").read_text())
    cfg["acceptance"] = acceptance
    (dst / "campaign.yaml").write_text(yaml.safe_dump(cfg, allow_unicode=True))
    shutil.copy(src / cfg["model"], dst / cfg["model"])
    return dst


def test_the_summary_opens_the_report_with_a_pass(report, results, fixture_result):
    _, text = report
    summary = _summary(text)
    # the certificate (summary, sign-off), the results, then the appendices
    order = ['<section id="summary"', '<section id="signoff"', '<h2 id="iso"', '<h2 id="parameters"']
    order += ['<h2 id="method"', '<h2 id="campaign"']
    assert [text.index(s) for s in order] == sorted(text.index(s) for s in order)
    assert re.search(r"<h2>MedRUE: calibration certificate, campaign fixture</h2>", summary)
    verdict = re.search(r'<p class="verdict verdict-pass">(.*?)</p>', summary, flags=re.DOTALL).group(1)
    assert _plain(verdict) == (
        "PASS every after-calibration ISO 9283 figure is within its acceptance limit with its uncertainty U"
    )
    iso = {p.stem: pd.read_parquet(p) for p in results["iso"]}
    before, after = ({m: np.nanmax(iso[k][m]) for m in ("APA", "RPA", "RP")} for k in ("nominal", "calibrated"))
    figures = _figures(summary)
    assert list(figures) == ["APA", "RPA", "RP"]
    for m, (state, values, limit) in figures.items():
        assert state == "ok" and values == f"{before[m]:.3f} → {after[m]:.3f} mm"
        assert limit == f"limit 0.05 mm ✓ within · {before[m] / after[m]:.1f}× better"
    assert figures["APA"][1] == "40.795 → 0.004 mm"  # the fixture's numbers, as shown
    facts = dict(re.findall(r"<dt>(.*?)</dt><dd[^>]*>(.*?)</dd>", summary))
    c = fixture_result.campaign
    times = pd.concat([pd.to_datetime(df["time"]) for df in c.sessions.values()])
    assert '<dt>Robot serial</dt><dd class="warn">— not given</dd>' in summary
    assert {k: unescape(v) for k, v in facts.items() if k not in ("Report ID", "Code version")} == {
        "Robot": "MedRUE",
        "Robot serial": "— not given",  # the fixture gives none: flagged
        "Campaign": "fixture",
        "Measured": f"{times.min():%Y-%m-%d %H:%M:%S} → {times.max():%Y-%m-%d %H:%M:%S}",
        "Laser tracker": "FARO ION, serial SIM-0001",
    }
    assert re.fullmatch(r"[0-9a-f]{12}", facts["Report ID"])
    n_shots = sum(len(df) for df in c.sessions.values())
    counts = _plain(re.search(r'<p class="cert-counts">(.*?)</p>', summary).group(1))
    assert counts == f"{n_shots} shots · {len(c.sessions)} sessions · 0 rejected outliers"
    warnings = [_plain(w) for w in re.findall(r"<li>(.*?)</li>", summary)]
    n_tables = sum(1 for paths in results.values() for p in paths if Path(p).suffix == ".parquet")
    assert warnings[:4] == [  # what the certificate lacks: the fixture's campaign.yaml gives none of them
        "no robot_serial in campaign.yaml: the certificate does not identify the robot it is for",
        "no tracker calibration certificate number (tracker.certificate in campaign.yaml)",
        "no tracker calibration due date (tracker.calibration_due in campaign.yaml)",
        "the tracker's MPE is the default ±(15 µm + 6 µm/m), not the instrument's certificate "
        "(tracker.mpe in campaign.yaml)",
    ]
    assert warnings[4:6] == [
        "no hold-out validation (validate/): the stated U is not checked on this robot",  # not in these results
        f"{n_tables} of {n_tables} results tables carry no provenance: their input files are not listed and "
        "not in the report ID",  # the tests write their tables without it
    ]


def _judged(results: dict, fixture_result, acceptance: dict, folder: Path) -> dict:
    """The results with the verdict stage's table made again for ``acceptance`` (in ``folder``)."""
    iso = artifact.read_table(next(p for p in results["iso"] if p.stem == "calibrated"), "iso")
    v = verdict(iso, acceptance_limits(acceptance), acceptance_rule(acceptance))
    path = folder / "verdict.parquet"
    artifact.write_table(v.to_table(), path, kind="verdict", stage="test", inputs=[], params={})
    return {**results, "verdict": [path]}


@pytest.mark.parametrize(
    ("acceptance", "status", "text"),
    [
        # the value alone is over the limit: FAIL by the simple rule …
        (
            {"max_APA": 0.003, "rule": "simple"},
            "fail",
            "FAIL max APA {apa:.3f} ± {u:.3f} mm is over its limit 0.003 mm",
        ),
        # … but within U of it: the guarded rule cannot tell
        (
            {"max_APA": 0.003},
            "inconclusive",
            "INCONCLUSIVE the measurement cannot tell: max APA {apa:.3f} ± {u:.3f} mm against its limit 0.003 mm",
        ),
    ],
)
def test_a_tiny_limit_in_campaign_yaml_fails_or_cannot_be_told(
    tmp_path, fixture_result, results, acceptance, status, text
):
    campaign = _with_acceptance(fixture_result.campaign.root, tmp_path / "c", acceptance)
    out = tmp_path / "report.html"
    write_report(out, campaign, _judged(results, fixture_result, acceptance, tmp_path))
    page = out.read_text(encoding="utf-8")
    summary = _summary(page)
    iso = pd.read_parquet(next(p for p in results["iso"] if p.stem == "calibrated"))
    k = int(np.nanargmax(iso["APA"] + (iso["U_APA"] if status == "inconclusive" else 0.0)))
    apa, u = float(iso["APA"].iloc[k]), float(iso["U_APA"].iloc[k])
    assert 0.003 < np.nanmax(iso["APA"]) < 0.004
    verdict_text = re.search(rf'<p class="verdict verdict-{status}">(.*?)</p>', summary, flags=re.DOTALL).group(1)
    assert _plain(verdict_text) == text.format(apa=apa, u=u)
    figures = _figures(summary)
    if status == "fail":
        assert figures["APA"][0] == "over" and figures["APA"][2].startswith("limit 0.003 mm ✗ over")
    else:
        assert figures["APA"][0] == "unsure" and figures["APA"][2].startswith("limit 0.003 mm ? cannot tell")
    assert figures["RPA"][0] == figures["RP"][0] == "ok" and figures["RP"][2].startswith("limit 0.05 mm ✓ within")
    assert "Limits: campaign.yaml and the defaults" in _plain(summary)
    # a limit near the after values is drawn on the after panel
    _, layout = _plot(page, "fig-iso-points")
    assert [a["text"] for a in layout["annotations"] if "limit" in a["text"]] == [
        "acceptance limit 3 µm",
        "acceptance limit 50 µm (above)",
    ]


def _stamp(path: Path, inputs: list[Path], params: dict, created: str = "2026-11-04T10:00:00Z") -> dict:
    """Give a test's table the provenance record the workflow writes (calib.artifact.provenance)."""
    record = artifact.provenance(stage="ingest", inputs=inputs, params=params, units={}) | {"created": created}
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata({artifact.KEY: json.dumps(record)}), path)
    return record


def test_report_id_and_input_files_from_the_provenance(tmp_path, fixture_result, results):
    root = fixture_result.campaign.root
    src = Path(results["world"][0]).parent
    shutil.copytree(src, tmp_path / "results")
    inputs = {k: [tmp_path / "results" / Path(p).relative_to(src) for p in v] for k, v in results.items()}
    ingest = list(inputs["ingest"])
    raw: dict[Path, list[Path]] = {}
    for p in ingest:
        key = p.relative_to(tmp_path / "results" / "ingest").as_posix().removesuffix(".parquet")
        raw[p] = [*sorted(root.glob(f"{key}.*.csv")), root / "campaign.yaml", root / "nominal.yaml"]
        _stamp(p, raw[p], {"session": key})
    res = load_results(root, inputs)
    cert = certificate_data(res, artifact_paths(inputs))
    expected = sorted({(f.relative_to(root).as_posix(), artifact.file_sha256(f)) for fs in raw.values() for f in fs})
    assert [(f["path"], f["sha256"]) for f in cert["files"]] == expected
    assert len(expected) == 2 * 11 + 3 + 2  # 11 sessions with a log, world/nests, plate, origin without; yaml, model
    assert "world/nests.tracker.csv" in {f for f, _ in expected} and "campaign.yaml" in {f for f, _ in expected}
    text = render_report(res, artifact_paths(inputs))
    rows = [_cells(r) for r in _rows(text, "input-row")]
    assert rows == [list(e) for e in expected]
    assert f'<dt>Report ID</dt><dd class="code">{cert["id"]}</dd>' in text
    records, missing = provenance_records(artifact_paths(inputs))
    assert len(records) == len(ingest) and len(missing) == sum(
        1 for p in artifact_paths(inputs) if p.suffix == ".parquet" and p not in ingest
    )
    code = artifact.code_version()
    assert cert["id"] == report_id(expected, records, code)
    # not changed by a re-run (a new created time), nor by the order of the artifacts
    again = [dict(r, created="2027-01-01T00:00:00Z") for r in reversed(records)]
    assert report_id(list(reversed(expected)), again, code) == cert["id"]
    _stamp(ingest[0], raw[ingest[0]], {"session": records[0]["params"]["session"]}, created="2027-01-01T00:00:00Z")
    assert certificate_data(res, artifact_paths(inputs))["id"] == cert["id"]
    # changed by one input's checksum, by a setting, by the code version
    name = next(n for n in records[3]["inputs"] if n.endswith(".tracker.csv"))
    changed = [dict(r, inputs=dict(r["inputs"], **{name: "0" * 64})) if k == 3 else r for k, r in enumerate(records)]
    moved = [(f, "0" * 64 if name.endswith(f) else sha) for f, sha in expected]
    assert report_id(moved, changed, code) != cert["id"]
    assert report_id(expected, [dict(records[0], params={"session": "x"}), *records[1:]], code) != cert["id"]
    assert report_id(expected, records, code + "x") != cert["id"]


def test_the_uncertainty_map_shows_the_uncertainty_stages_table(report, results):
    """The map's figures are those of uncertainty/map.parquet (the ISO box), in µm: nothing is computed."""
    _, text = report
    grid = artifact.read_table(next(p for p in results["uncertainty"] if p.name == "map.parquet"), "uncertainty_map")
    box = grid[grid["region"] == "ISO box"]
    data, _ = _plot(text, "fig-uncertainty")
    assert len(data) == box["z"].nunique()  # one x–y map per z level of the grid
    shown = np.concatenate([np.ravel(_values(trace["z"])).astype(float) for trace in data])
    np.testing.assert_allclose(np.sort(shown), np.sort(1000.0 * box["U"].to_numpy()), rtol=1e-6)
    section = re.sub(r"<[^>]+>", "", text[text.index('id="uncertainty"') :])
    lo, hi = 1000 * box["U"].min(), 1000 * box["U"].max()
    assert f"ISO box ({len(box)} of 225 grid points" in section and f"U {lo:.1f}–{hi:.1f} µm" in section
