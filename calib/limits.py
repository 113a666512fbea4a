"""The project's stated limits and defaults: the one place to look for them.

Owned here: the coverage of a stated uncertainty (:data:`K`, :data:`COVERAGE`), the tracker's
default maximum permissible error, and campaign.yaml's acceptance defaults (:data:`DEFAULT_LIMITS`,
:data:`DEFAULT_RULE`). The workflow's settings (the fit limits ``min_arc_deg``, ``max_fit_rms``,
``max_chi2``, the ``plausible:`` bounds, ``error_maps``) have their defaults in
workflow/schemas/config.schema.yaml, which the Snakefile validates config.yaml against; they are
read from it once (:mod:`calib.settings`) and named here as :data:`SETTINGS`. A module that needs
one imports it from here or from :mod:`calib.settings`, never writes the number again.
"""

from __future__ import annotations

from collections.abc import Mapping

from calib.settings import DEFAULTS

#: the coverage factor of an expanded uncertainty of one number (U = k·u, about 95 %)
K = 2.0
#: the coverage probability of every stated U: of one number (k = 2 for a normal distribution)
#: and of a position (the radius of the ball that holds the true position with this probability)
COVERAGE = 0.95
#: campaign.yaml's acceptance limits (mm) where it gives none, for a medical robot whose
#: repeatability is about 0.01 mm: the largest pose accuracy error (APA), relative pose accuracy
#: error (RPA) and repeatability (RP) over P1 … P9, each 0.05 mm (five times that repeatability,
#: well under a surgical tolerance)
DEFAULT_LIMITS: Mapping[str, float] = {"max_APA": 0.05, "max_RPA": 0.05, "max_RP": 0.05}
#: the decision rule (ILAC-G8) where ``acceptance.rule`` gives none
DEFAULT_RULE = "guarded"
#: the workflow settings' defaults (the settings schema's, calib.settings)
SETTINGS = DEFAULTS
#: the tracker's maximum permissible error of a point when campaign.yaml's ``tracker.mpe`` gives
#: none: ±(a + b·d), d the distance from the tracker, k = 2; a typical laser tracker's data sheet
#: (e.g. ±(15 µm + 6 µm/m)); the report says when this default was used
DEFAULT_TRACKER_MPE: Mapping[str, float] = {"a_um": 15.0, "b_um_per_m": 6.0}


def tracker_mpe(mpe: Mapping[str, float] | None) -> tuple[float, float, str]:
    """``(a mm, b per mm, where from)`` of campaign.yaml's ``tracker.mpe`` (a_um, b_um_per_m), or the default's.

    >>> tuple(round(v, 12) for v in tracker_mpe({"a_um": 10.0, "b_um_per_m": 5.0})[:2])
    (0.01, 5e-06)
    """
    values = dict(DEFAULT_TRACKER_MPE if mpe is None else mpe)
    source = (
        "the default, ±(15 µm + 6 µm/m) (campaign.yaml gives no tracker.mpe)"
        if mpe is None
        else "campaign.yaml tracker.mpe"
    )
    return float(values["a_um"]) * 1e-3, float(values["b_um_per_m"]) * 1e-6, source
