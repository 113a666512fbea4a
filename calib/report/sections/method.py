"""How the figures were obtained (``method.html.j2``): the ISO box and cycles, the tracker's
noise, the uncertainties and the decision rule, the raw input files."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from markupsafe import Markup

from calib.campaign import LENGTH_TO_MM
from calib.campaign.units import UM_PER_MM
from calib.report import CampaignResults
from calib.report import figures as F
from calib.report.formatting import COVERAGE_K, finite, fmt, render
from calib.report.sections.decision import decision_rule
from calib.report.sections.iso import has_uncertainty


def method_data(res: CampaignResults, certificate: Mapping[str, Any]) -> dict[str, Any]:
    """What ``method.html.j2`` states: the ISO box and cycles, the tracker noise, the
    uncertainty and the decision rule, the input files."""
    box = res.config.get("iso") or {}
    length = str((res.config.get("units") or {}).get("length", "mm"))
    to_mm = LENGTH_TO_MM.get(length, 1.0)
    size = [2 * float(h) * to_mm for h in box.get("half_size", [])]
    centre = [float(c) * to_mm for c in box.get("centre", [])]
    n = {}
    for model in ("nominal", "calibrated"):
        df = res.iso.get(model)
        if df is not None and len(df):
            at = df.set_index("point")["n"]
            n[model] = (int(at.get("P1", 0)), int(at.drop("P1", errors="ignore").min()) if len(at) > 1 else 0)
    sigma = res.world.stats.get("shot_sigma", np.nan) if res.world is not None else np.nan
    return {
        "box": " × ".join(fmt(s, 0) for s in size) if len(size) == 3 else None,
        "centre": ", ".join(fmt(c, 1) for c in centre) if len(centre) == 3 else None,
        "cycles": {F.model_label(m): v for m, v in n.items()},
        "sigma": fmt(UM_PER_MM * sigma, 1) if finite(sigma) else None,
        "k": COVERAGE_K,
        "iso_uncertainty": has_uncertainty(res.iso),
        "rule": decision_rule(res.config),
        "files": certificate["files"],
        "other_versions": certificate["other_versions"],
    }


def method_section(res: CampaignResults, certificate: Mapping[str, Any]) -> Markup:
    """The method and traceability section, as HTML (``certificate``:
    :func:`calib.report.sections.certificate.certificate_data`)."""
    return render("method.html.j2", method=method_data(res, certificate))
