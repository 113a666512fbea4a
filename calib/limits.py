"""The project's stated limits and defaults that are not a campaign's or a fit's own settings.

One owner for each: the coverage of a stated uncertainty, the tracker's default maximum
permissible error, the outlier rule's false-alarm rate. A module that needs one imports it
from here (the workflow's fit limits and ``plausible:`` bounds have theirs in
workflow/schemas/config.schema.yaml, read by :mod:`calib.settings`).
"""

from __future__ import annotations

from collections.abc import Mapping

#: the coverage factor of an expanded uncertainty of one number (U = k·u, about 95 %)
K = 2.0
#: the coverage probability of every stated U: of one number (k = 2 for a normal distribution)
#: and of a position (the radius of the ball that holds the true position with this probability)
COVERAGE = 0.95
#: the tracker's maximum permissible error of a point when campaign.yaml's ``tracker.mpe`` gives
#: none: ±(a + b·d), d the distance from the tracker, k = 2; a typical laser tracker's data sheet
#: (e.g. ±(15 µm + 6 µm/m)); the report says when this default was used
DEFAULT_TRACKER_MPE: Mapping[str, float] = {"a_um": 15.0, "b_um_per_m": 6.0}


def tracker_mpe(mpe: Mapping[str, float] | None) -> tuple[float, float, str]:
    """``(a mm, b per mm, where from)`` of campaign.yaml's ``tracker.mpe`` (a_um, b_um_per_m), or the default's.

    >>> tracker_mpe({"a_um": 10.0, "b_um_per_m": 5.0})[:2]
    (0.01, 5e-06)
    """
    values = dict(DEFAULT_TRACKER_MPE if mpe is None else mpe)
    source = (
        "the default, ±(15 µm + 6 µm/m) (campaign.yaml gives no tracker.mpe)"
        if mpe is None
        else "campaign.yaml tracker.mpe"
    )
    return float(values["a_um"]) * 1e-3, float(values["b_um_per_m"]) * 1e-6, source
