"""Units of a campaign: the one place a raw file's length or angle unit is converted.

campaign.yaml's ``units`` say what the tracker exports and controller logs are written in;
every table the reader returns is in mm and degrees (:data:`UNITS`). :data:`LENGTH_TO_MM`
and :data:`ANGLE_TO_DEG` are the factors, :func:`smr_radius_mm` the SMR radius.
:data:`UM_PER_MM` and :data:`MDEG_PER_DEG` own the conversion to the small units the report,
the logs and the programs' summaries show (µm, mdeg).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from calib.campaign.layout import ISO_COLUMNS
from calib.model import JOINTS

#: Factor from each length unit of campaign.yaml's ``units.length`` to mm.
LENGTH_TO_MM = {"mm": 1.0, "m": 1000.0, "in": 25.4}
#: Factor from each angle unit of ``units.angle`` to degrees.
ANGLE_TO_DEG = {"deg": 1.0, "rad": 180.0 / math.pi}
#: µm per mm: lengths shown in µm
UM_PER_MM = 1000.0
#: mdeg per degree: small angles (a joint's transmission error) shown in mdeg
MDEG_PER_DEG = 1000.0

#: Unit of every session-table column ("" for the dimensionless ones).
UNITS: dict[str, str] = {
    **dict.fromkeys(ISO_COLUMNS, ""),
    **dict.fromkeys(("x", "y", "z", "sigma", "q1", "cmd_x", "cmd_y", "cmd_z"), "mm"),
    **dict.fromkeys(JOINTS[1:], "deg"),
}


def smr_radius(diameter: float, length: str) -> float:
    """Radius in mm of an SMR of ``diameter`` written in the length unit ``length``."""
    return float(diameter) / 2.0 * LENGTH_TO_MM[length]


def smr_radius_mm(config: Mapping[str, Any]) -> float:
    """Radius of the SMR (``smr_diameter`` / 2) in mm."""
    return smr_radius(config["smr_diameter"], config["units"]["length"])
