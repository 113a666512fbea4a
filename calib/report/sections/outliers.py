"""The rejected shots (``outliers.html.j2``): every shot a fit left out, by file and line."""

from __future__ import annotations

import pandas as pd
from markupsafe import Markup

from calib.fit.robust import FAMILY_ALPHA, GROSS_ERROR, OUTLIER_P
from calib.report import CampaignResults
from calib.report.formatting import fmt, render


def rejected_shots(res: CampaignResults) -> pd.DataFrame:
    """Every shot a fit left out: the direct method's and the end-effector fit's, one table.

    Columns: file, line, pose, target, fit, residual (mm), threshold (mm), sigmas (the residual
    in units of its fit's noise), p (the chance per clean shot of a residual that large); NaN
    where the artifact does not give them.
    """
    parts = []
    if res.outliers is not None and len(res.outliers):
        o = res.outliers
        parts.append(
            pd.DataFrame(
                {
                    "file": o["session"].astype(str) + ".tracker.csv",
                    "line": o["line"],
                    "pose": o["pose"],
                    "target": o["target"],
                    "fit": o["fit"],
                    "residual": o["residual"],
                    "threshold": o["threshold"],
                    "sigmas": o["sigmas"] if "sigmas" in o.columns else float("nan"),
                    "p": o["p"] if "p" in o.columns else float("nan"),
                }
            )
        )
    refs = [(key, line, target, d) for key, st in res.stations.items() for line, target, d in st.rejected]
    if refs:
        parts.append(
            pd.DataFrame(
                {
                    "file": [f"{k}.tracker.csv" for k, *_ in refs],
                    "line": [r[1] for r in refs],
                    "pose": -1,
                    "target": [r[2] for r in refs],
                    "fit": "reference shots",
                    "residual": [r[3] for r in refs],
                    "threshold": float("nan"),
                    "sigmas": float("nan"),
                    "p": float("nan"),
                }
            )
        )
    r = res.endeffector.get("residuals")
    if r is not None and len(r) and "outlier" in r.columns:
        bad = r[r["outlier"].astype(bool)]
        if len(bad):
            target = str((res.config.get("targets") or {}).get("tool", "tool SMR"))
            parts.append(
                pd.DataFrame(
                    {
                        "file": bad["session"].astype(str) + ".tracker.csv",
                        "line": bad["line"],
                        "pose": bad["pose"],
                        "target": target,
                        "fit": "end-effector fit",
                        "residual": bad["r"],
                        "threshold": float("nan"),
                        "sigmas": bad["sigmas"] if "sigmas" in bad.columns else float("nan"),
                        "p": float("nan"),
                    }
                )
            )
    if not parts:
        return pd.DataFrame(columns=["file", "line", "pose", "target", "fit", "residual", "threshold", "sigmas", "p"])
    return pd.concat(parts, ignore_index=True).sort_values(["file", "line"], kind="stable", ignore_index=True)


def outliers_data(res: CampaignResults) -> list[dict[str, object]] | None:
    """The rejected shots as text rows; None (no section) when no fit's outliers were given."""
    if res.outliers is None and not res.endeffector:
        return None
    return [
        {
            "file": str(r.file),
            "line": str(int(r.line)),
            "pose": "" if int(r.pose) < 0 else str(int(r.pose)),
            "target": str(r.target),
            "fit": str(r.fit),
            "residual": fmt(r.residual, 3),
            "threshold": fmt(r.threshold, 3),
            "sigmas": fmt(r.sigmas, 1),
            "gross": bool(r.residual >= GROSS_ERROR),
        }
        for r in rejected_shots(res).itertuples(index=False)
    ]


def outliers_section(res: CampaignResults) -> Markup:
    """The shots the fits left out, each named by file and line ("" if not given)."""
    return render("outliers.html.j2", outliers=outliers_data(res), outlier_rule=OUTLIER_RULE)


#: the rule's figures as the section words them (calib.fit.robust owns them)
OUTLIER_RULE = {"per_shot": f"{OUTLIER_P:.1e}", "family": f"{100 * FAMILY_ALPHA:g} %", "gross": fmt(GROSS_ERROR, 1)}
