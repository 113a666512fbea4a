"""The plausible ranges of a session's values: what no laser tracker measures or states, and no
MedRUE joint turns to. Each check adds one problem per file, at the first line beyond its range,
naming the likely cause (an offset, a unit that is not the export's)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from calib.campaign.config import CampaignConfig
from calib.campaign.errors import _Problems
from calib.model import JOINTS

__all__ = ["JOINT_RANGE", "SIGMA_LIMIT", "TRACKER_RANGE", "check_joints", "check_range", "check_sigma"]


#: a coordinate beyond this (mm) is no tracker's measurement: twice the longest reach (Leica's
#: AT960 and FARO's Vantage measure out to 80 m). Nearer, the layout's checks judge the units
#: (calib.identify.plausibility: a length unit declared wrongly scales the nests' spacing).
TRACKER_RANGE = 200_000.0
#: no joint of the MedRUE turns further than this from its zero (deg)
JOINT_RANGE = 360.0


def check_range(name: str, shots: pd.DataFrame, settings: CampaignConfig, problems: _Problems) -> None:
    """A coordinate further from the tracker than any tracker measures: an offset added to every
    coordinate, or the wrong ``units.length``; named at its first line."""
    xyz = shots[["x", "y", "z"]].to_numpy(dtype=float)
    far = np.abs(xyz) > TRACKER_RANGE
    if far.any():
        k, j = (int(a[0]) for a in np.nonzero(far))
        problems.add(
            name,
            int(shots["line"].iloc[k]),
            f"{'xyz'[j]} = {xyz[k, j]:.6g} mm is further from the tracker than any laser tracker measures "
            f"({TRACKER_RANGE / 1000:g} m; {int(far.any(axis=1).sum())} of {len(xyz)} shots): an offset added to "
            f"the coordinates, or units.length ({settings.units.length!r} in campaign.yaml) not the export's?",
        )


#: a shot's stated σ beyond this (mm) is no laser tracker's: at 80 m, the longest reach, an AT960's
#: MPE is 0.5 mm, σ a half of that. The outlier rule and the noise gates take the stated σ as
#: the noise's floor, so a σ in µm read as mm (6.5 mm) would let every beam break through
SIGMA_LIMIT = 1.0


def check_sigma(name: str, shots: pd.DataFrame, settings: CampaignConfig, problems: _Problems) -> None:
    """A stated σ larger than any laser tracker's: the ``sigma`` column in another unit than
    ``units.length``; named at its first line."""
    sigma = shots["sigma"].to_numpy(dtype=float)
    big = np.flatnonzero(sigma > SIGMA_LIMIT)
    if len(big):
        k = int(big[0])
        problems.add(
            name,
            int(shots["line"].iloc[k]),
            f"sigma = {sigma[k]:.6g} mm is more than any laser tracker states for a shot ({SIGMA_LIMIT:g} mm; "
            f"{len(big)} of {len(sigma)} shots, median {np.nanmedian(sigma):.4g} mm): is the sigma column in "
            f"µm, or in another unit than units.length ({settings.units.length!r} in campaign.yaml)?",
        )


def check_joints(name: str, log: pd.DataFrame, settings: CampaignConfig, problems: _Problems) -> None:
    """A revolute joint beyond a turn after the unit conversion: ``units.angle`` is not the log's."""
    q = log[list(JOINTS[1:])].to_numpy(dtype=float)
    far = np.abs(q) > JOINT_RANGE
    if far.any():
        k, j = (int(a[0]) for a in np.nonzero(far))
        unit = settings.units.angle
        problems.add(
            name,
            int(log["log_line"].iloc[k]),
            f"{JOINTS[1 + j]} = {q[k, j]:.6g}° after converting from {unit} (units.angle: {unit} in campaign.yaml) "
            f"is beyond a turn ({int(far.any(axis=1).sum())} of {len(q)} poses): is the log written in "
            f"{'degrees' if unit == 'rad' else 'other units'}? Set units.angle to the log's unit",
        )
