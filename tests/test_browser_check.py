"""scripts/browser_check.py: it passes a good page and fails each defect with its message.

The browser cases run Debian's Chromium (``bash scripts/browser_check.sh`` installs it) and
are skipped only when it is absent.
"""

from collections.abc import Iterator
from pathlib import Path

import plotly.graph_objects as go
import plotly.io as pio
import pytest

from tests.support.browser import CHROMIUM, bc

REPORT_ID = "0123456789ab"
SIGNOFF = (
    '<section id="signoff"><h2>Sign-off</h2><h3>Load these files into the controller</h3><h3>Signatures</h3></section>'
)
SUMMARY = '<section id="summary"><h2>Certificate of calibration</h2><p class="verdict">PASS</p></section>' + SIGNOFF
# Taller than one A4 page, so that the good page prints to MIN_PDF_PAGES pages.
FILLER = '<div style="height:1500px">filler</div>'
ISO = '<h2 id="iso">ISO 9283 pose accuracy and repeatability</h2>'
# The report's contract with the printed pages: its ID in a <meta>, a header and a footer on every
# page (CSS paged media), plotly's toolbar hidden in print.
PAGED = (
    f'<meta name="medrue-report-id" content="{REPORT_ID}">'
    f'<style>@page{{margin:16mm 15mm;@top-right{{content:"Report ID {REPORT_ID}"}}'
    '@bottom-right{content:"page " counter(page) " of " counter(pages)}}'
    "@media print{.modebar-container{display:none !important}}</style>"
)


def page(body: str, head: str = "", paged: str = PAGED) -> str:
    return f'<!DOCTYPE html><html><head><meta charset="utf-8">{paged}{head}</head><body>{body}</body></html>'


@pytest.fixture(scope="module")
def figure_html() -> str:
    """A plotly figure with plotly.js inlined, as the report embeds them."""
    figure = go.Figure(go.Scatter(x=[0, 1, 2], y=[1, 3, 2]))
    return pio.to_html(figure, include_plotlyjs=True, full_html=False, div_id="fig-test")


@pytest.fixture(scope="module")
def browser() -> Iterator:
    if not CHROMIUM.is_file():
        pytest.skip(f"no {CHROMIUM} (bash scripts/browser_check.sh installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        launched = bc.launch(playwright, str(CHROMIUM))
        yield launched
        launched.close()


def check(browser, tmp_path: Path, html: str, **kwargs):
    report = tmp_path / "report.html"
    report.write_text(html, encoding="utf-8")
    return bc.check_report(browser, report, tmp_path, **kwargs)


@pytest.mark.slow
def test_a_good_page_passes_and_leaves_its_pdf_and_screenshots(browser, tmp_path, figure_html):
    outcome = check(browser, tmp_path, page(SUMMARY + figure_html + FILLER + ISO + FILLER))
    assert outcome.failures == []
    assert (outcome.figures, outcome.figures_drawn) == (1, 1)
    assert outcome.blocked == [] and outcome.console_errors == []
    assert bc.MIN_PDF_PAGES <= outcome.pdf_pages <= bc.MAX_PDF_PAGES
    assert outcome.pdf == tmp_path / "report.pdf" and outcome.pdf.read_bytes().startswith(b"%PDF")
    assert outcome.report_id == REPORT_ID
    assert outcome.screenshots == [tmp_path / "screenshots" / "top.png", tmp_path / "screenshots" / "iso.png"]
    for png in outcome.screenshots:
        assert png.read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize(
    ("body", "head", "expected"),
    [
        pytest.param(
            FILLER + ISO,
            "",
            'no element matches #summary: the report must open with <section id="summary"> '
            '(its title in an <h2>, the verdict in class "verdict")',
            id="no-summary",
        ),
        pytest.param(
            '<section id="summary"><h2>Certificate of calibration</h2><p>PASS</p></section>' + FILLER + ISO,
            "",
            "no element matches #summary .verdict: the summary must state its verdict",
            id="no-verdict",
        ),
        pytest.param(
            '<section id="summary" style="display:none">' + SUMMARY + "</section>" + FILLER + ISO,
            "",
            "2 elements match #summary; ids are unique",
            id="two-summaries",
        ),
        pytest.param(
            SUMMARY.replace('class="verdict"', 'class="verdict" style="visibility:hidden"') + FILLER + ISO,
            "",
            "#summary .verdict is not visible",
            id="hidden-verdict",
        ),
        pytest.param(
            '<div style="height:1000px"></div>' + SUMMARY + FILLER + ISO,
            "",
            "#summary must lie entirely on the first screen (top >= 0, bottom <= 900 px at 1400×900); it spans 10",
            id="summary-below-the-first-screen",
        ),
        pytest.param(
            SUMMARY + FILLER,
            "",
            "no element matches #iso (the ISO 9283 section) to take iso.png of",
            id="no-iso-section",
        ),
        pytest.param(
            SUMMARY + ISO,
            "",
            "the PDF has 1 pages; expected 2..40",
            id="one-page-pdf",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            "<style>@media print { #summary { display: none } }</style>",
            "the PDF's first page does not show the certificate's 'Certificate of calibration'",
            id="summary-not-printed",
        ),
        pytest.param(
            SUMMARY.replace("<h3>Signatures</h3>", '<h3 style="break-before:page">Signatures</h3>') + FILLER + ISO,
            "",
            "the PDF's first page does not show the certificate's 'Signatures'",
            id="signatures-on-page-2",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            "<style>@page{@bottom-right{content:none}}</style>",
            "2 of 2 printed pages lack their header or footer: page 1 ('page 1 of 2'), page 2 ('page 2 of 2')",
            id="no-footer",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            "<style>@page{@top-right{content:none}}</style>",
            "2 of 2 printed pages lack their header or footer: page 1 ('Report ID 0123456789ab'), page 2 (",
            id="no-header",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            '<script src="https://example.com/x.js"></script>',
            "requests outside the report were attempted (1, blocked; the report must open offline): "
            "https://example.com/x.js",
            id="external-script",
        ),
        pytest.param(
            SUMMARY + '<img src="beside.png">' + FILLER + ISO,
            "",
            "requests outside the report were attempted (1, blocked; the report must open offline): file://",
            id="file-beside-the-report",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            '<script>console.error("boom")</script>',
            "console or page errors (1): console.error at file://",
            id="console-error",
        ),
        pytest.param(
            SUMMARY + FILLER + ISO,
            '<script>throw new Error("kaboom")</script>',
            "console or page errors (1): uncaught Error: kaboom",
            id="uncaught-error",
        ),
    ],
)
def test_a_defect_fails_with_its_message(browser, tmp_path, body, head, expected):
    (tmp_path / "beside.png").write_bytes(b"")  # exists: a file beside the report is still outside it
    outcome = check(browser, tmp_path, page(body, head))
    assert not outcome.passed
    assert [failure for failure in outcome.failures if failure.startswith(expected)] != [], outcome.failures


@pytest.mark.slow
def test_the_messages_name_what_they_found(browser, tmp_path):
    outcome = check(browser, tmp_path, page(SUMMARY + FILLER + ISO, '<script>console.error("boom")</script>'))
    assert outcome.console_errors == [f"console.error at {(tmp_path / 'report.html').as_uri()}:0: boom"]
    outcome = check(browser, tmp_path, page(SUMMARY + FILLER + ISO, '<script src="https://example.com/x.js"></script>'))
    assert outcome.blocked == ["https://example.com/x.js"]
    # Aborted by the route, not merely seen failing (this machine has no network anyway).
    assert [error for error in outcome.console_errors if "net::ERR_BLOCKED_BY_CLIENT" in error] != [], (
        outcome.console_errors
    )


def test_the_header_must_carry_the_report_id_of_the_page(browser, tmp_path):
    paged = PAGED.replace(f'content="{REPORT_ID}"', 'content="ffffffffffff"')
    outcome = check(browser, tmp_path, page(SUMMARY + FILLER + ISO, paged=paged))
    assert outcome.report_id == "ffffffffffff"
    assert outcome.failures == [
        "2 of 2 printed pages lack their header or footer: page 1 ('Report ID ffffffffffff'), "
        "page 2 ('Report ID ffffffffffff')"
    ]


def test_a_page_without_a_report_id_fails(browser, tmp_path):
    paged = PAGED.replace(f'<meta name="medrue-report-id" content="{REPORT_ID}">', "")
    outcome = check(browser, tmp_path, page(SUMMARY + FILLER + ISO, paged=paged))
    assert outcome.report_id is None
    assert outcome.failures == [
        'no report ID (meta[name="medrue-report-id"] with its content): the printed pages\' header cannot be checked'
    ]


@pytest.mark.slow
def test_a_toolbar_that_prints_fails(browser, tmp_path, figure_html):
    """The pointer rests on a figure when Ctrl+P is pressed: its toolbar shows unless print hides it."""
    paged = PAGED.replace("@media print{.modebar-container{display:none !important}}", "")
    outcome = check(browser, tmp_path, page(SUMMARY + figure_html + FILLER + ISO, paged=paged))
    toolbar = [f for f in outcome.failures if "plotly toolbar" in f]
    assert len(toolbar) == 1 and toolbar[0].endswith(
        "plotly toolbar button group(s) (modebar) or hover label(s) would print: @media print must hide them "
        "(.modebar-group, .hoverlayer > *)"
    ), outcome.failures
    outcome = check(browser, tmp_path, page(SUMMARY + figure_html + FILLER + ISO))
    assert outcome.failures == []


@pytest.mark.slow
def test_an_undrawn_figure_is_named(browser, tmp_path, figure_html):
    html = page(SUMMARY + figure_html + '<div class="plotly-graph-div" id="fig-broken"></div>' + FILLER + ISO)
    outcome = check(browser, tmp_path, html, figure_timeout_ms=500)
    assert (outcome.figures, outcome.figures_drawn) == (2, 1)
    assert outcome.failures == ["1 of 2 plotly figures not drawn (no svg.main-svg after 0.5 s): fig-broken"]


@pytest.mark.parametrize(
    ("url", "allowed"),
    [
        ("file:///r/report.html", True),
        ("file:///r/report.html#iso", True),
        ("data:image/png;base64,AAAA", True),
        ("blob:file:///0c1d", True),
        ("file:///r/other.html", False),
        ("https://cdn.plot.ly/plotly.min.js", False),
    ],
)
def test_only_the_report_and_inlined_data_are_allowed(url, allowed):
    assert bc.is_allowed(url, "file:///r/report.html") is allowed


@pytest.mark.parametrize(
    ("y", "height", "failures"),
    [
        (10.0, 200.0, 0),
        (0.0, 900.0, 0),
        (-1.0, 200.0, 1),
        (800.0, 101.0, 1),
    ],
)
def test_the_summary_box_must_be_on_the_first_screen(y, height, failures):
    box = {"x": 0.0, "y": y, "width": 100.0, "height": height}
    assert len(bc.summary_box_failures(box, 900)) == failures


def marked(n_pages: int, body: str = "", report_id: str = REPORT_ID) -> list[str]:
    """The texts of a PDF of ``n_pages`` pages with their header and footer, ``body`` on page 1."""
    return [
        f"Report ID {report_id}\n{body if k == 1 else 'filler'}\npage {k} of {n_pages}" for k in range(1, n_pages + 1)
    ]


@pytest.mark.parametrize(
    ("texts", "expected"),
    [
        (marked(9, "Certificate of\ncalibration PASS Signatures"), []),
        (marked(9, "Certiﬁcate of calibration Signatures"), []),  # a ligature, as pypdf extracts it
        (marked(1, "Certificate of calibration Signatures"), ["the PDF has 1 pages; expected 2..40"]),
        (marked(41, "Certificate of calibration Signatures"), ["the PDF has 41 pages; expected 2..40"]),
        (
            marked(9, "Calibration report"),
            ["the PDF's first page does not show the certificate's 'Certificate of calibration', 'Signatures'"],
        ),
        (
            [*marked(3, "Certificate of calibration Signatures")[:2], "Report ID 0123456789ab\npage 3 of 4"],
            ["1 of 3 printed pages lack their header or footer: page 3 ('page 3 of 3')"],
        ),
        (
            ["Certificate of calibration Signatures page 1 of 2", "Report ID 0123456789ab page 2 of 2"],
            ["1 of 2 printed pages lack their header or footer: page 1 ('Report ID 0123456789ab')"],
        ),
    ],
)
def test_pdf_pages_header_footer_and_first_page(texts, expected):
    page_one = ["Certificate of calibration", "Signatures"]
    assert bc.pdf_failures(texts, REPORT_ID, page_one, 2, 40) == expected


def test_pdf_without_a_report_id():
    assert bc.pdf_failures(marked(3), None, [], 2, 40) == [
        'no report ID (meta[name="medrue-report-id"] with its content): the printed pages\' header cannot be checked'
    ]
