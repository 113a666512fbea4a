"""Open a campaign's HTML report in headless Chromium and check what a reader would get.

Checks, each failing with a message that names what was expected:

- the page loads from its file:// URL with every other request blocked (the report must open
  offline: plotly.js and everything else inlined); any request it attempts is listed;
- no console error and no uncaught page error;
- at a 1400×900 viewport the certificate summary (``SUMMARY_SELECTOR``) is visible and lies
  entirely on the first screen, and its verdict (``VERDICT_SELECTOR``) is visible;
- every plotly figure has been drawn (has an ``svg.main-svg``);
- printed with the pointer on a figure (as when Ctrl+P is pressed), no plotly toolbar (modebar)
  nor hover label is laid out in print media (they are icons, not text: the PDF cannot show
  them to pypdf);
- it prints (A4, backgrounds, as the page's own ``beforeprint`` handler lays it out) to
  ``report.pdf`` of ``MIN_PDF_PAGES``..``MAX_PDF_PAGES`` pages; pypdf reads on every page the
  header and footer with the report's ID (``REPORT_ID_SELECTOR``) and "page x of y", and on
  page 1 the certificate: the summary's title and every heading of ``CERTIFICATE_SELECTORS``;
- screenshots of the first screen (``screenshots/top.png``) and of the ISO 9283 section
  (``screenshots/iso.png``).

The PDF and the screenshots are written next to the report (``reports/<campaign>/``).
Run through ``scripts/browser_check.sh``, which installs Debian's Chromium when it is missing.
Exit status 0 when every check passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from playwright.sync_api import Browser, ConsoleMessage, FloatRect, Page, Playwright, Request, Route, ViewportSize

# The contract between the report's summary block and this check: the page opens with
# <section id="summary"> holding an <h2> title and an element of class "verdict".
SUMMARY_SELECTOR = "#summary"
VERDICT_SELECTOR = "#summary .verdict"
SUMMARY_TITLE_SELECTOR = "#summary h2"
# The certificate: page 1 of the printed report shows every heading of these blocks (the
# summary, then the sign-off: the tracker, the decision, the files for the controller, the
# signatures).
CERTIFICATE_SELECTORS = ("#summary", "#signoff")
CERTIFICATE_HEADINGS = ", ".join(f"{s} h2, {s} h3" for s in CERTIFICATE_SELECTORS)
# The report's ID, which the header of every printed page shows as "Report ID <id>".
REPORT_ID_SELECTOR = 'meta[name="medrue-report-id"]'
# plotly.js's toolbar buttons and hover labels: on screen only. (The toolbar fades in on hover.)
TOOLBAR_SELECTOR = ".modebar-group, .hoverlayer > *"
TOOLBAR_FADE_MS = 500
# The ISO 9283 section's heading (<h2 id="iso">): target of the iso.png screenshot.
ISO_SELECTOR = "#iso"
# plotly.py emits <div class="plotly-graph-div">; plotly.js adds "js-plotly-plot" when it
# starts drawing, so a figure whose script never ran has only the first class.
FIGURE_SELECTOR = ".plotly-graph-div, .js-plotly-plot"
FIGURE_DRAWN_SELECTOR = "svg.main-svg"

VIEWPORT: ViewportSize = {"width": 1400, "height": 900}
MIN_PDF_PAGES = 2
MAX_PDF_PAGES = 40
DEFAULT_REPORT = Path("reports/fixture/report.html")
DEFAULT_CHROMIUM = "/usr/bin/chromium"
LOAD_TIMEOUT_MS = 30_000
FIGURE_TIMEOUT_MS = 15_000
# URL schemes a self-contained page may still use: inlined data and in-page objects.
ALLOWED_SCHEMES = ("data:", "blob:", "about:")


@dataclass
class Outcome:
    """What the check saw on one report, and every failure in words."""

    failures: list[str] = field(default_factory=list)
    blocked: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    figures: int = 0
    figures_drawn: int = 0
    pdf_pages: int | None = None
    pdf: Path | None = None
    report_id: str | None = None
    screenshots: list[Path] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures


def is_allowed(url: str, report_url: str) -> bool:
    """True for the report itself (any #fragment) and for inlined data:/blob: URLs."""
    return url.split("#", 1)[0] == report_url or url.startswith(ALLOWED_SCHEMES)


def summary_box_failures(box: FloatRect | None, viewport_height: float) -> list[str]:
    """Failures of the summary's bounding box (CSS px, page scrolled to the top) vs the first screen."""
    if box is None:
        return [f"{SUMMARY_SELECTOR} has no layout box (display:none, or not rendered)"]
    top, bottom = box["y"], box["y"] + box["height"]
    if top < 0 or bottom > viewport_height:
        return [
            f"{SUMMARY_SELECTOR} must lie entirely on the first screen (top >= 0, bottom <= "
            f"{viewport_height:g} px at {VIEWPORT['width']}×{VIEWPORT['height']}); "
            f"it spans {top:.0f}..{bottom:.0f} px"
        ]
    return []


def normalized(text: str) -> str:
    """Text without whitespace, case-folded, ligatures undone (NFKC: "ﬁ" is "fi"): PDF text
    extraction keeps neither the page's spacing nor its letters' forms."""
    return re.sub(r"\s+", "", unicodedata.normalize("NFKC", text)).casefold()


def page_marks(report_id: str, page: int, pages: int) -> tuple[str, str]:
    """What the header and footer of page ``page`` (1-based) of ``pages`` must say."""
    return f"Report ID {report_id}", f"page {page} of {pages}"


def pdf_failures(
    page_texts: list[str], report_id: str | None, page_one: list[str], min_pages: int, max_pages: int
) -> list[str]:
    """Failures of the printed report: its page count, each page's header and footer (the
    report's ID, "page x of y"), and the certificate's texts ``page_one`` on page 1."""
    failures = []
    n_pages = len(page_texts)
    if not min_pages <= n_pages <= max_pages:
        failures.append(f"the PDF has {n_pages} pages; expected {min_pages}..{max_pages}")
    if report_id is None:
        failures.append(
            f"no report ID ({REPORT_ID_SELECTOR} with its content): the printed pages' header cannot be checked"
        )
    else:
        missing = []
        for k, text in enumerate(page_texts, start=1):
            absent = [mark for mark in page_marks(report_id, k, n_pages) if normalized(mark) not in normalized(text)]
            if absent:
                missing.append(f"page {k} ({' and '.join(repr(a) for a in absent)})")
        if missing:
            failures.append(
                f"{len(missing)} of {n_pages} printed pages lack their header or footer: {', '.join(missing)}"
            )
    first = page_texts[0] if page_texts else ""
    absent = [text for text in page_one if normalized(text) not in normalized(first)]
    if absent:
        failures.append(f"the PDF's first page does not show the certificate's {', '.join(repr(a) for a in absent)}")
    return failures


def watch(page: Page, report_url: str, outcome: Outcome) -> None:
    """Block and record every request other than the report itself; record console and page errors."""

    def on_route(route: Route) -> None:
        if is_allowed(route.request.url, report_url):
            route.continue_()
        else:
            route.abort("blockedbyclient")

    def on_request(request: Request) -> None:
        # Listed from the request event, not only from the route: it also sees requests that
        # routing does not intercept.
        if not is_allowed(request.url, report_url) and request.url not in outcome.blocked:
            outcome.blocked.append(request.url)

    def on_console(message: ConsoleMessage) -> None:
        if message.type == "error":
            where = message.location
            outcome.console_errors.append(
                f"console.error at {where.get('url', '?')}:{where.get('lineNumber', '?')}: {message.text}"
            )

    page.route("**/*", on_route)
    page.on("request", on_request)
    page.on("websocket", lambda ws: outcome.blocked.append(ws.url))
    page.on("console", on_console)
    page.on("pageerror", lambda error: outcome.console_errors.append(f"uncaught {error.name}: {error.message}"))


def check_summary(page: Page) -> tuple[list[str], str | None]:
    """Failures of the summary on the first screen, and its title (None when there is no summary)."""
    page.evaluate("window.scrollTo(0, 0)")
    summary = page.locator(SUMMARY_SELECTOR)
    count = summary.count()
    if count == 0:
        return [
            f"no element matches {SUMMARY_SELECTOR}: the report must open with "
            f'<section id="summary"> (its title in an <h2>, the verdict in class "verdict")'
        ], None
    if count > 1:
        return [f"{count} elements match {SUMMARY_SELECTOR}; ids are unique"], None
    if not summary.is_visible():
        return [f"{SUMMARY_SELECTOR} is not visible"], None
    failures = summary_box_failures(summary.bounding_box(), VIEWPORT["height"])
    verdict = page.locator(VERDICT_SELECTOR)
    if verdict.count() == 0:
        failures.append(f"no element matches {VERDICT_SELECTOR}: the summary must state its verdict")
    elif not verdict.first.is_visible():
        failures.append(f"{VERDICT_SELECTOR} is not visible")
    title = page.locator(SUMMARY_TITLE_SELECTOR)
    text = title.first.inner_text() if title.count() else summary.inner_text()
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return failures, (lines[0] if lines else None)


def check_figures(page: Page, timeout_ms: float, outcome: Outcome) -> None:
    """Count the plotly figures and fail on any not drawn within `timeout_ms`."""
    drawn_js = f"""() => Array.from(document.querySelectorAll({FIGURE_SELECTOR!r}))
        .every(div => div.querySelector({FIGURE_DRAWN_SELECTOR!r}))"""
    try:
        page.wait_for_function(drawn_js, timeout=timeout_ms)
    except Exception:  # a timeout: the figures not drawn are listed below
        pass
    status = page.evaluate(
        f"""() => Array.from(document.querySelectorAll({FIGURE_SELECTOR!r}))
            .map(div => [div.id || div.className, !!div.querySelector({FIGURE_DRAWN_SELECTOR!r})])"""
    )
    outcome.figures = len(status)
    outcome.figures_drawn = sum(drawn for _, drawn in status)
    undrawn = [name for name, drawn in status if not drawn]
    if undrawn:
        outcome.failures.append(
            f"{len(undrawn)} of {len(status)} plotly figures not drawn (no {FIGURE_DRAWN_SELECTOR} after "
            f"{timeout_ms / 1000:g} s): {', '.join(undrawn)}"
        )


def certificate_texts(page: Page, summary_title: str | None) -> list[str]:
    """What page 1 of the PDF must show: the summary's title and the certificate's headings."""
    headings = [text.strip() for text in page.locator(CERTIFICATE_HEADINGS).all_inner_texts() if text.strip()]
    return list(dict.fromkeys([*([summary_title] if summary_title else []), *headings]))


def report_id_of(page: Page) -> str | None:
    """The report's ID, from its ``<meta name="medrue-report-id">`` (None without one)."""
    meta = page.locator(REPORT_ID_SELECTOR)
    content = meta.first.get_attribute("content") if meta.count() else None
    return content.strip() if content and content.strip() else None


def check_print_toolbar(page: Page, outcome: Outcome) -> None:
    """With the pointer on a figure, fail on any plotly toolbar or hover label that print media
    would show (laid out, not hidden, not transparent)."""
    figures = page.locator(FIGURE_SELECTOR)
    if figures.count():
        figures.first.scroll_into_view_if_needed()
        figures.first.hover()
        page.wait_for_timeout(TOOLBAR_FADE_MS)
    page.emulate_media(media="print")
    try:
        shown = page.evaluate(
            f"""() => Array.from(document.querySelectorAll({TOOLBAR_SELECTOR!r})).filter(el => {{
                for (let e = el; e && e.nodeType === 1; e = e.parentElement) {{
                    const s = getComputedStyle(e);
                    if (s.display === "none" || s.visibility === "hidden" || parseFloat(s.opacity) === 0) return false;
                }}
                const box = el.getBoundingClientRect();
                return box.width > 0 && box.height > 0;
            }}).length"""
        )
    finally:
        page.emulate_media(media=None)
    if shown:
        outcome.failures.append(
            f"{shown} plotly toolbar button group(s) (modebar) or hover label(s) would print: @media print "
            f"must hide them ({TOOLBAR_SELECTOR})"
        )


def take_screenshots(page: Page, out_dir: Path, outcome: Outcome) -> None:
    """screenshots/top.png: the first screen; screenshots/iso.png: the ISO section at the top of the screen."""
    shots = out_dir / "screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    page.evaluate("window.scrollTo(0, 0)")
    page.screenshot(path=shots / "top.png")
    outcome.screenshots.append(shots / "top.png")
    iso = page.locator(ISO_SELECTOR)
    if iso.count() == 0:
        outcome.failures.append(f"no element matches {ISO_SELECTOR} (the ISO 9283 section) to take iso.png of")
        return
    iso.first.evaluate("element => element.scrollIntoView({block: 'start'})")
    page.screenshot(path=shots / "iso.png")
    outcome.screenshots.append(shots / "iso.png")


def print_pdf(page: Page, pdf: Path, page_one: list[str], min_pages: int, max_pages: int, outcome: Outcome) -> None:
    """Print the page to `pdf` (A4, backgrounds) and check its pages' text."""
    from pypdf import PdfReader

    page.pdf(path=pdf, format="A4", print_background=True)
    reader = PdfReader(pdf)
    outcome.pdf, outcome.pdf_pages = pdf, len(reader.pages)
    texts = [p.extract_text() or "" for p in reader.pages]
    outcome.failures += pdf_failures(texts, outcome.report_id, page_one, min_pages, max_pages)


def check_report(
    browser: Browser,
    report: Path,
    out_dir: Path,
    min_pages: int = MIN_PDF_PAGES,
    max_pages: int = MAX_PDF_PAGES,
    figure_timeout_ms: float = FIGURE_TIMEOUT_MS,
) -> Outcome:
    """Run every check on `report` in a fresh context of `browser`; write the PDF and screenshots to `out_dir`."""
    outcome = Outcome()
    report_url = report.resolve().as_uri()
    context = browser.new_context(viewport=VIEWPORT, service_workers="block")
    try:
        page = context.new_page()
        watch(page, report_url, outcome)
        page.goto(report_url, wait_until="load", timeout=LOAD_TIMEOUT_MS)
        check_figures(page, figure_timeout_ms, outcome)
        summary_failures, summary_title = check_summary(page)
        outcome.failures += summary_failures
        outcome.report_id = report_id_of(page)
        page_one = certificate_texts(page, summary_title)
        take_screenshots(page, out_dir, outcome)
        check_print_toolbar(page, outcome)
        print_pdf(page, out_dir / "report.pdf", page_one, min_pages, max_pages, outcome)
    finally:
        context.close()
    # Listed last: the figures, the screenshots and printing may also try to load something.
    if outcome.blocked:
        outcome.failures.insert(
            0,
            f"requests outside the report were attempted ({len(outcome.blocked)}, blocked; the report "
            f"must open offline): " + ", ".join(outcome.blocked),
        )
    if outcome.console_errors:
        outcome.failures.insert(
            0, f"console or page errors ({len(outcome.console_errors)}): " + "; ".join(outcome.console_errors)
        )
    return outcome


def launch(playwright: Playwright, chromium: str) -> Browser:
    """Headless `chromium`. No GPU here: WebGL (3-D figures) runs on Chromium's software renderer,
    whose automatic fallback is deprecated; the flag keeps it (the page is a local file, offline)."""
    return playwright.chromium.launch(executable_path=chromium, args=["--enable-unsafe-swiftshader"])


def summary_line(outcome: Outcome, seconds: float) -> str:
    """One line of what was seen: figures, errors, blocked requests, PDF pages, where the files are."""
    shots = ", ".join(str(path) for path in outcome.screenshots) or "none"
    pages = "not printed" if outcome.pdf_pages is None else f"{outcome.pdf_pages} ({outcome.pdf})"
    if outcome.report_id is not None:
        pages += f", report ID {outcome.report_id}"
    return (
        f"figures drawn {outcome.figures_drawn}/{outcome.figures}, console errors {len(outcome.console_errors)}, "
        f"blocked requests {len(outcome.blocked)}, PDF pages {pages}, screenshots {shots}; {seconds:.1f} s"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("report", nargs="?", type=Path, default=DEFAULT_REPORT, help=f"default: {DEFAULT_REPORT}")
    parser.add_argument("--chromium", default=DEFAULT_CHROMIUM, help=f"the browser (default: {DEFAULT_CHROMIUM})")
    parser.add_argument("--min-pages", type=int, default=MIN_PDF_PAGES)
    parser.add_argument("--max-pages", type=int, default=MAX_PDF_PAGES)
    args = parser.parse_args(argv)
    if not args.report.is_file():
        print(f"browser check: error: no report at {args.report}", file=sys.stderr)
        return 1
    if not Path(args.chromium).is_file():
        print(
            f"browser check: error: no browser at {args.chromium} (bash scripts/browser_check.sh installs it)",
            file=sys.stderr,
        )
        return 1

    from playwright.sync_api import sync_playwright

    start = time.monotonic()
    with sync_playwright() as playwright:
        browser = launch(playwright, args.chromium)
        try:
            outcome = check_report(browser, args.report, args.report.parent, args.min_pages, args.max_pages)
        finally:
            browser.close()
    print(f"browser check of {args.report}: {summary_line(outcome, time.monotonic() - start)}")
    for failure in outcome.failures:
        print(f"FAIL: {failure}")
    print("browser check: passed" if outcome.passed else f"browser check: {len(outcome.failures)} failed")
    return 0 if outcome.passed else 1


if __name__ == "__main__":
    sys.exit(main())
