"""How the report pages show things: numbers as text, a plotly figure as HTML, a template rendered.

The one place of these rules for every page of :mod:`calib.report`: the campaign report
(:mod:`calib.report.html` and its sections) and the robot history and fleet index pages
(:mod:`calib.report.history`). The templates (``calib/report/templates``) are autoescaped:
every name taken from a campaign is shown as text; only what Python marks as
:class:`markupsafe.Markup` (a plotly figure, a rendered template) is passed as HTML.
"""

from __future__ import annotations

import math
from typing import Any

import plotly.graph_objects as go
from jinja2 import Environment, PackageLoader, StrictUndefined
from markupsafe import Markup

from calib.limits import K
from calib.report import figures as F

#: decimals shown per unit
DECIMALS = {"mm": 3, "deg": 4}

#: the coverage factor of the expanded uncertainties U = k·u shown beside u (calib.limits owns it;
#: shown as the whole number it is)
COVERAGE_K = int(K) if float(K).is_integer() else K

#: every page's templates (``calib/report/templates``): autoescaped, and an undefined name is an error
TEMPLATES = Environment(
    loader=PackageLoader("calib.report", "templates"),
    autoescape=True,
    undefined=StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
    keep_trailing_newline=True,
)


def css_string(text: object) -> Markup:
    r"""``text`` as a quoted CSS string, every character but ASCII letters, digits and spaces
    escaped (``\hex ``): safe inside ``<style>`` whatever a campaign's names hold (the header
    of the printed pages).

    >>> print(css_string('MR-1 "x" </style>'))
    "MR\2d 1 \22 x\22  \3c \2f style\3e "
    """
    escaped = "".join(c if c.isascii() and (c.isalnum() or c == " ") else f"\\{ord(c):x} " for c in str(text))
    return Markup(f'"{escaped}"')


TEMPLATES.filters["css_string"] = css_string


def render(template: str, **context: Any) -> Markup:
    """One template of ``calib/report/templates``, rendered (autoescaped) with ``context``."""
    return Markup(TEMPLATES.get_template(template).render(**context))


def finite(v: object) -> bool:
    """True for a number that is not NaN nor infinite; False for anything else (None, text)."""
    try:
        return math.isfinite(float(v))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def fmt(v: object, decimals: int = 3, signed: bool = False) -> str:
    """A number with fixed decimals (``+`` shown when ``signed``), "—" for NaN/None.

    >>> fmt(0.12345, 4, signed=True), fmt(float("nan"))
    ('+0.1235', '—')
    """
    if not finite(v):
        return "—"
    return f"{float(v):+.{decimals}f}" if signed else f"{float(v):.{decimals}f}"  # type: ignore[arg-type]


def fmt_std(v: object, decimals: int) -> str:
    """A standard uncertainty: ``decimals`` places, or one significant digit if that shows 0.

    >>> fmt_std(0.00004, 4), fmt_std(0.0123, 4)
    ('4e-05', '0.0123')
    """
    if not finite(v):
        return "—"
    x = float(v)  # type: ignore[arg-type]
    if x > 0 and round(x, decimals) == 0:
        return f"{x:.1g}"
    return f"{x:.{decimals}f}"


def fmt_diff(v: object, decimals: int = 3) -> str:
    """A signed difference; one that rounds to zero shows as "0.000" (no "−0.000")."""
    if finite(v) and round(float(v), decimals) == 0:  # type: ignore[arg-type]
        return f"{0.0:.{decimals}f}"
    return fmt(v, decimals, signed=True)


def fmt_limit(value: float) -> str:
    """An acceptance limit (mm) as written: no trailing zeros ("0.05", "0.003")."""
    return f"{value:.3f}".rstrip("0").rstrip(".") if value >= 0.001 else f"{value:g}"


def fmt_g(v: object) -> str:
    """A number with 3 significant digits, "∞" for infinity, "—" for NaN/None."""
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x:.3g}" if math.isfinite(x) else "—"


def figure(fig: go.Figure, div_id: str) -> Markup:
    """A figure's ``<div>`` and drawing script (plotly.js itself is in the page's head)."""
    return Markup(
        fig.to_html(full_html=False, include_plotlyjs=False, include_mathjax=False, div_id=div_id, config=F.CONFIG)
    )


def warm_up() -> None:
    """Compile every template and have plotly import what a figure needs (it imports each
    figure class, property validator and its template on first use: ~0.3 s of the first
    report). Called by the stage processes' fork server (``calib/report/preload.py``), so that every
    report job starts with them loaded."""
    from plotly.subplots import make_subplots

    for name in TEMPLATES.list_templates(filter_func=lambda n: n.endswith(".j2")):
        TEMPLATES.get_template(name)
    fig = make_subplots(rows=2, cols=2, subplot_titles=("a", "b", "c", "d"))
    fig.add_trace(go.Scatter(x=[0.0], y=[0.0], mode="lines+markers", marker={"size": 3}), row=1, col=1)
    fig.add_trace(go.Heatmap(z=[[0.0]]), row=1, col=2)
    fig.add_bar(x=["a"], y=[0.0], row=2, col=1)
    fig.update_yaxes(matches="y", zeroline=True, title_text="y", row=2, col=2)
    fig.update_xaxes(showticklabels=False, row=2, col=2)
    fig.update_annotations(font={"size": 11})
    figure(F.layout(fig, "warm-up"), "warm-up")
    figure(F.layout(go.Figure(go.Scatter3d(x=[0.0], y=[0.0], z=[0.0], mode="markers")), "warm-up"), "warm-up-3d")
