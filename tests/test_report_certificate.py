"""The printed certificate, page 1 of the report: what campaign.yaml gives and what it lacks,
the files for the controller with their SHA-256, the ISO uncertainties, the decision rule, and
the fixture's report printed by Chromium (its pages, their header and footer)."""

from __future__ import annotations

import hashlib
import re
import shutil
from html import unescape
from pathlib import Path

import numpy as np
import pytest
import yaml

from calib import artifact
from calib.iso.acceptance import acceptance_limits, acceptance_rule, verdict
from calib.report import load_results
from calib.report.html import render_report, write_report
from calib.report.sections.signoff import (
    DEFAULT_MPE,
    DEFAULT_MPE_TEXT,
    NO_CALIBRATION_DUE,
    NO_SERIAL,
    NO_TRACKER_CERTIFICATE,
)
from tests.support.browser import CHROMIUM, bc
from tests.support.results import write_results

#: the fixture's shots span 2026-11-02 08:00 … 2026-11-03 08:32
LAST_SHOT = "2026-11-03"
#: stands for the controller's ISO program (the report only hashes it)
PROGRAM = b"pose,q1,q2,q3,q4,q5,q6\n1,0,0,0,0,0,0\n"


@pytest.fixture(scope="module")
def results(tmp_path_factory, fixture_result) -> dict[str, list[Path]]:
    """The results tree, with the controller program beside the calibrated model, as the workflow gives both."""
    root = tmp_path_factory.mktemp("results") / "fixture"
    inputs = write_results(fixture_result, root)
    program = root / "model" / "iso_program_calibrated.csv"
    program.write_bytes(PROGRAM)
    inputs["model"].append(program)
    return inputs


def campaign(src: Path, dst: Path, **changes) -> Path:
    """A copy of the fixture's campaign.yaml (and model) with top-level keys changed (None: removed)."""
    dst.mkdir(parents=True, exist_ok=True)
    cfg = yaml.safe_load((src / "campaign.yaml").read_text())
    for key, value in changes.items():
        if value is None:
            cfg.pop(key, None)
        else:
            cfg[key] = value
    (dst / "campaign.yaml").write_text(yaml.safe_dump(cfg, allow_unicode=True))
    shutil.copy(src / cfg["model"], dst / cfg["model"])
    return dst


def rendered(tmp_path: Path, folder: Path, inputs) -> str:
    out = tmp_path / "report.html"
    write_report(out, folder, inputs)
    return out.read_text(encoding="utf-8")


def plain(html: str) -> str:
    return " ".join(unescape(re.sub(r"<[^>]+>", " ", html)).split())


def block(text: str, section: str) -> str:
    """The HTML of ``<section id="{section}">``."""
    return re.search(rf'<section id="{section}".*?</section>', text, flags=re.DOTALL).group(0)


def facts(html: str, cls: str) -> dict[str, tuple[str, str]]:
    """label -> (class of the value, its text) of a ``<dl class="… {cls}">``."""
    dl = re.search(rf'<dl class="[^"]*{cls}[^"]*">(.*?)</dl>', html, flags=re.DOTALL).group(1)
    found = re.findall(r'<dt>(.*?)</dt><dd(?: class="([^"]*)")?>(.*?)</dd>', dl, flags=re.DOTALL)
    return {label: (c, v if "<" in v else unescape(v)) for label, c, v in found}


def warnings(text: str) -> list[str]:
    return [plain(w) for w in re.findall(r"<li>(.*?)</li>", block(text, "summary"))]


# --------------------------------------------------------------------------- the files for the controller


def test_the_files_for_the_controller_with_their_sha256(tmp_path, fixture_result, results):
    text = rendered(tmp_path, fixture_result.campaign.root, results)
    rows = re.findall(r'<tr class="controller-file">(.*?)</tr>', block(text, "signoff"), flags=re.DOTALL)
    shown = [
        (
            plain(re.search(r'<span class="code">(.*?)</span>', r).group(1)),
            plain(re.search(r'class="code sha">(.*?)<', r).group(1)),
        )
        for r in rows
    ]
    files = results["model"]
    assert [p.name for p in files] == ["calibrated.yaml", "iso_program_calibrated.csv"]
    assert shown == [(artifact.input_name(p), hashlib.sha256(p.read_bytes()).hexdigest()) for p in files]
    assert shown[1][1] == hashlib.sha256(PROGRAM).hexdigest()
    assert "the calibrated kinematic model" in rows[0] and "the ISO 9283 validation program" in rows[1]
    assert "Load these files into the controller" in block(text, "signoff")


# --------------------------------------------------------------------------- identity


@pytest.mark.parametrize("serial", [None, "MR-0001"])
def test_the_serial_warning_is_there_exactly_when_campaign_yaml_gives_no_serial(
    tmp_path, fixture_result, results, serial
):
    folder = campaign(fixture_result.campaign.root, tmp_path / "c", robot_serial=serial)
    text = rendered(tmp_path, folder, results)
    summary = block(text, "summary")
    assert (NO_SERIAL in warnings(text)) is (serial is None)
    assert (text.count(NO_SERIAL) == 1) is (serial is None)  # once, in the summary's warnings
    shown = facts(summary, "cert-facts")["Robot serial"]
    conformity = plain(re.search(r'<p class="conformity[^"]*">(.*?)</p>', text, flags=re.DOTALL).group(1))
    if serial is None:
        assert shown == ("warn", "— not given")
        assert conformity.startswith("PASS MedRUE conforms to the acceptance limits")
    else:
        assert shown == ("", serial)
        assert f"<h2>MedRUE {serial}: calibration certificate, campaign fixture</h2>" in summary
        assert conformity.startswith(f"PASS MedRUE {serial} conforms to the acceptance limits max APA ≤ 0.05 mm")


def test_the_certificate_fields_come_from_campaign_yaml(tmp_path, fixture_result, results):
    tracker = yaml.safe_load((fixture_result.campaign.root / "campaign.yaml").read_text())["tracker"]
    tracker |= {"certificate": "CAL-2026-0412", "calibration_due": "2027-05-01", "mpe": {"a_um": 12, "b_um_per_m": 5}}
    who = {"customer": "Hospital X", "location": "Lab 2", "operator": "A. Smith", "approver": "B. Jones"}
    folder = campaign(fixture_result.campaign.root, tmp_path / "c", tracker=tracker, certificate=who)
    signoff = block(rendered(tmp_path, folder, results), "signoff")
    assert facts(signoff, "people") == {
        "Customer": ("", "Hospital X"),
        "Location": ("", "Lab 2"),
        "Operator": ("", "A. Smith"),
        "Approver": ("", "B. Jones"),
    }
    assert facts(signoff, "tracker") == {
        "Instrument": ("", "FARO ION, serial SIM-0001"),
        "Calibration certificate": ("", "CAL-2026-0412"),
        "Calibration due": ("", "2027-05-01"),
        "MPE of a point": ("", "±(12 µm + 5 µm/m), k = 2 (tracker.mpe)"),
    }
    names = [plain(n) for n in re.findall(r'<span class="signature-label">Name</span>(.*?)</div>', signoff)]
    assert names == ["A. Smith", "B. Jones"]
    text = rendered(tmp_path, folder, results)
    assert not {NO_TRACKER_CERTIFICATE, NO_CALIBRATION_DUE, DEFAULT_MPE} & set(warnings(text))


def test_without_them_blank_lines_and_flags(report_text):
    signoff = block(report_text, "signoff")
    people = facts(signoff, "people")
    assert list(people) == ["Customer", "Location", "Operator", "Approver"]
    assert all(value.startswith('<span class="blank"') for _, value in people.values())  # to fill in by hand
    assert facts(signoff, "tracker") == {
        "Instrument": ("", "FARO ION, serial SIM-0001"),
        "Calibration certificate": ("warn", "— not given"),
        "Calibration due": ("warn", "— not given"),
        "MPE of a point": ("warn", "default ±(15 µm + 6 µm/m), not the instrument's certificate"),
    }
    assert DEFAULT_MPE_TEXT == "default ±(15 µm + 6 µm/m), not the instrument's certificate"
    assert {NO_TRACKER_CERTIFICATE, NO_CALIBRATION_DUE, DEFAULT_MPE} <= set(warnings(report_text))
    # the signature lines: a name, a signature and a date to fill in for each of them
    assert re.findall(r'<div class="signature-role">(.*?)</div>', signoff) == ["Operator", "Approver"]
    assert signoff.count('<span class="signature-label">Date</span><span class="blank"></span>') == 2


@pytest.mark.parametrize(("due", "flagged"), [("2026-11-01", True), (LAST_SHOT, False), ("2027-05-01", False)])
def test_a_campaign_measured_after_the_calibration_due_date_is_flagged(tmp_path, fixture_result, results, due, flagged):
    tracker = yaml.safe_load((fixture_result.campaign.root / "campaign.yaml").read_text())["tracker"]
    folder = campaign(fixture_result.campaign.root, tmp_path / "c", tracker=tracker | {"calibration_due": due})
    text = rendered(tmp_path, folder, results)
    late = f"the campaign was measured after the tracker's calibration was due: last shot {LAST_SHOT}, due {due}"
    assert (late in warnings(text)) is flagged
    assert facts(block(text, "signoff"), "tracker")["Calibration due"] == ("warn" if flagged else "", due)


# --------------------------------------------------------------------------- results and decision


def test_the_iso_uncertainties_are_shown_where_the_iso_tables_have_them(fixture_result, results):
    res = load_results(fixture_result.campaign.root, results)
    for k, model in enumerate(("nominal", "calibrated")):  # as the ISO stage will write them
        df = res.iso[model]
        res.iso[model] = df.assign(
            **{f"U_{m}": 0.001 * (k + 1) * (1 + np.arange(len(df))) for m in ("APA", "RPA", "RP")}
        )
    text = render_report(res)
    lines = re.findall(
        r'data-metric="(\w+)">.*?<div class="cert-u">(.*?)</div>', block(text, "summary"), flags=re.DOTALL
    )
    expected = {}
    for m in ("APA", "RPA", "RP"):
        at = [int(np.nanargmax(res.iso[model][m].to_numpy(dtype=float))) for model in ("nominal", "calibrated")]
        before, after = (res.iso[model][f"U_{m}"].iloc[i] for model, i in zip(("nominal", "calibrated"), at))
        expected[m] = f"U (k = 2): {before:.3f} → {after:.3f} mm"
    assert {m: plain(u) for m, u in lines} == expected
    table = re.search(r'<table class="iso iso-calibrated">.*?</table>', text, flags=re.DOTALL).group(0)
    row = re.search(r'<tr class="iso-row iso-u" data-metric="U_APA">(.*?)</tr>', table).group(1)
    assert re.findall(r'<td class="num">(.*?)</td>', row) == [f"{0.002 * (1 + i):.3f}" for i in range(9)]
    assert "their expanded uncertainties (k = 2) are the ISO tables' U_APA, U_RPA and U_RP" in plain(text)


def _judged(results, acceptance: dict, folder: Path) -> dict:
    """The results with the verdict stage's table made again for ``acceptance``."""
    iso = artifact.read_table(next(p for p in results["iso"] if p.stem == "calibrated"), "iso")
    v = verdict(iso, acceptance_limits(acceptance), acceptance_rule(acceptance))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "verdict.parquet"
    artifact.write_table(v.to_table(), path, kind="verdict", stage="test", inputs=[], params={})
    return {**results, "verdict": [path]}


def test_the_decision_rule_is_one_block_and_the_statement_follows_the_verdict(tmp_path, fixture_result, results):
    text = rendered(tmp_path, fixture_result.campaign.root, results)
    assert text.count('<span class="rule" data-rule="guarded">') == 3  # the summary, the sign-off, the method
    assert "rule-note" not in text
    assert "a metric passes only where its value plus its expanded uncertainty U (k = 2) is within the limit" in plain(
        block(text, "signoff")
    )
    # campaign.yaml asks for the simple rule: the verdict stage applied it, and every page says so
    acceptance = {"rule": "simple", "max_APA": 0.003}
    folder = campaign(fixture_result.campaign.root, tmp_path / "g", acceptance=acceptance)
    text = rendered(tmp_path, folder, _judged(results, acceptance, tmp_path / "judged"))
    assert text.count('<span class="rule" data-rule="simple">') == 3
    conformity = plain(re.search(r'<p class="conformity conformity-fail">(.*?)</p>', text, flags=re.DOTALL).group(1))
    assert conformity.startswith("FAIL MedRUE does not conform to the acceptance limits max APA ≤ 0.003 mm")
    assert "Limits: campaign.yaml and the defaults." in plain(block(text, "summary"))  # the rule is no limit


# --------------------------------------------------------------------------- printed


@pytest.fixture(scope="module")
def report(tmp_path_factory, fixture_result, results) -> Path:
    out = tmp_path_factory.mktemp("reports") / "report.html"
    write_report(out, fixture_result.campaign.root, results)
    return out


@pytest.fixture(scope="module")
def report_text(report) -> str:
    return report.read_text(encoding="utf-8")


@pytest.mark.slow
def test_the_fixture_prints_in_at_most_10_pages_with_its_header_and_footer_on_each(
    report, report_text, results, tmp_path
):
    if not CHROMIUM.is_file():
        pytest.skip(f"no {CHROMIUM} (bash scripts/browser_check.sh installs it)")
    from playwright.sync_api import sync_playwright
    from pypdf import PdfReader

    with sync_playwright() as playwright:
        browser = bc.launch(playwright, str(CHROMIUM))
        try:
            outcome = bc.check_report(browser, report, tmp_path, max_pages=10)
        finally:
            browser.close()
    assert outcome.failures == [] and outcome.pdf_pages <= 10
    report_id = re.search(r'<meta name="medrue-report-id" content="([0-9a-f]{12})">', report_text).group(1)
    assert outcome.report_id == report_id
    pages = [bc.normalized(p.extract_text()) for p in PdfReader(outcome.pdf).pages]
    for k, text in enumerate(pages, start=1):
        assert bc.normalized(f"Report ID {report_id}") in text and bc.normalized(f"page {k} of {len(pages)}") in text
    # page 1: the certificate, with the checksum of the calibrated model and the signature lines
    sha = [hashlib.sha256(p.read_bytes()).hexdigest() for p in results["model"]]
    for words in ("calibration certificate, campaign fixture", "Load these files into the controller", *sha):
        assert bc.normalized(words) in pages[0]
    assert bc.normalized("Signatures") in pages[0] and bc.normalized("Approver") in pages[0]
