"""What a calibrated position's uncertainty holds, and how it is propagated.

- :mod:`calib.uncertainty.propagation`: the parameters' joint covariance to the SMR's position.
- :mod:`calib.uncertainty.radius`: the radius that holds a 3D error with a stated probability.
"""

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
    "box_grid",
    "coverage_radius",
    "expanded",
    "parameter_covariance",
    "position_covariance",
    "reachable",
    "smr_jacobian",
    "uncertainty_map",
]
