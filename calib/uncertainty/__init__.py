"""What a calibrated position's uncertainty holds, and how it is propagated.

- :mod:`calib.uncertainty.propagation`: the parameters' joint covariance to the SMR's position.
- :mod:`calib.uncertainty.radius`: the radius that holds a 3D error with a stated probability.
- :mod:`calib.uncertainty.budget`: every term of a calibrated position's uncertainty, and U.
- :mod:`calib.uncertainty.noise`, :mod:`calib.uncertainty.estimate`: the terms from a campaign.
- :mod:`calib.uncertainty.map`: U over the ISO box.
"""

from calib.uncertainty.budget import Budget, position_uncertainty
from calib.uncertainty.propagation import (
    box_grid,
    parameter_covariance,
    position_covariance,
    reachable,
    smr_jacobian,
    uncertainty_map,
)
from calib.uncertainty.radius import coverage_radius, expanded

__all__ = [
    "Budget",
    "box_grid",
    "coverage_radius",
    "expanded",
    "parameter_covariance",
    "position_covariance",
    "position_uncertainty",
    "reachable",
    "smr_jacobian",
    "uncertainty_map",
]
