"""The identified parameters, the paper's Table 4, by group (``parameters.html.j2``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd
from markupsafe import Markup

from calib.params import END_EFFECTOR_GROUPS, GROUP_NAMES
from calib.report import CampaignResults
from calib.report.formatting import COVERAGE_K, DECIMALS, finite, fmt, fmt_diff, fmt_std, render
from calib.report.sections.endeffector import has_endeffector_section


def _groups_text(groups: Sequence[int]) -> str:
    """``[1, 2, 3, 4]`` -> "1–4", ``[1, 3]`` -> "1 and 3"."""
    g = sorted(groups)
    if len(g) > 2 and g == list(range(g[0], g[-1] + 1)):
        return f"{g[0]}–{g[-1]}"
    return ", ".join(map(str, g[:-1])) + (" and " if len(g) > 1 else "") + str(g[-1])


def _direct_values(res: CampaignResults) -> dict[str, tuple[float, float]]:
    """Parameter -> (value, σ) by direct measurement, for the rows the end-effector fit refined."""
    ee = res.endeffector.get("parameters")
    if ee is None or ee.empty or not {"direct", "direct_std"} <= set(ee.columns):
        return {}
    return {
        str(r.parameter): (float(r.direct), float(r.direct_std)) for r in ee.itertuples(index=False) if finite(r.direct)
    }


def _shared_method(methods: Sequence[str]) -> str | None:
    """The method a group's header shows: the one most of its rows share (None if no two do)."""
    counts: dict[str, int] = {}
    for m in methods:
        counts[m] = counts.get(m, 0) + 1
    best = max(counts, key=lambda m: counts[m])  # first of the most common, in table order
    return best if counts[best] > 1 or len(methods) == 1 else None


def _why_nominal(p: pd.DataFrame) -> str | None:
    """The sentence saying that groups 5 and 6 stay nominal, and why; None if any is identified."""
    eg = p[p["group"].isin(END_EFFECTOR_GROUPS)]
    if eg.empty or eg["std"].map(finite).any():
        return None
    groups = " and ".join(f"{g} ({GROUP_NAMES.get(g, '')})" for g in sorted(eg["group"].astype(int).unique()))
    reasons = []
    for m in dict.fromkeys(eg["method"].astype(str)):
        reasons.append(m.removeprefix("nominal: ") if m.startswith("nominal: ") else m)
    return f"Groups {groups} stay at their nominal values: {'; '.join(reasons)}."


def parameter_groups(p: pd.DataFrame, direct: Mapping[str, tuple[float, float]]) -> list[dict[str, Any]]:
    """The parameter table by group: number, name, the method its header shows, and its rows.

    A row's ``identified`` is None for a parameter left at nominal; ``direct`` and
    ``from_direct`` (calibrated − direct) are "—" where there is no direct value; ``method``
    is empty where the group's header says it.
    """
    groups = []
    for group, g in p.groupby("group", sort=True):
        gi = int(group)
        methods = [str(m) for m in g["method"]]
        shared = _shared_method(methods)
        rows = []
        for r, method in zip(g.itertuples(index=False), methods):
            unit = str(r.unit)
            dec = DECIMALS.get(unit, 4)
            identified = finite(r.std)
            d = direct.get(str(r.parameter))
            rows.append(
                {
                    "name": str(r.parameter),
                    "unit": unit,
                    "nominal": fmt(r.nominal, dec),
                    "direct": f"{fmt(d[0], dec)} ± {fmt_std(d[1], dec)}" if d else "—",
                    "identified": f"{fmt(r.identified, dec)} ± {fmt_std(r.std, dec)}" if identified else None,
                    "expanded": fmt_std(COVERAGE_K * float(r.std), dec) if identified else "—",
                    "difference": fmt(float(r.identified) - float(r.nominal), dec, signed=True) if identified else "—",
                    "from_direct": fmt_diff(float(r.identified) - d[0], dec) if d and identified else "—",
                    "method": "" if method == shared else method,
                }
            )
        groups.append(
            {
                "number": gi,
                "name": GROUP_NAMES.get(gi, f"group {gi}"),
                "shared": shared,
                "exceptions": shared is not None and any(m != shared for m in methods),
                "rows": rows,
            }
        )
    return groups


def parameters_data(res: CampaignResults) -> dict[str, Any]:
    """What ``parameters.html.j2`` shows.

    ``refined_groups`` ("1–4") is None unless the end-effector fit refined groups 1–4: then
    their direct value ± u is shown beside the refined one (which the calibrated model uses).
    """
    p = res.parameters
    if p is None or p.empty:
        return {"given": False}
    direct = _direct_values(res)
    refined = sorted({int(g) for g in p.loc[p["parameter"].isin(direct), "group"]})
    return {
        "given": True,
        "why_nominal": _why_nominal(p),
        "has_endeffector_section": has_endeffector_section(res),
        "refined_groups": _groups_text(refined) if direct else None,
        "endeffector_groups": _groups_text(END_EFFECTOR_GROUPS),
        "groups": parameter_groups(p, direct),
    }


def parameters_section(res: CampaignResults) -> Markup:
    """The paper's Table 4: nominal, identified ± standard uncertainty, difference; by group.

    A method shared by most rows of a group is said once, in the group's header; a row shows
    its own only where it differs.
    """
    return render("parameters.html.j2", parameters=parameters_data(res))
