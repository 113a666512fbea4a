"""Campaign simulator: a true robot, a laser tracker and the reference campaign design.

The truth never goes into a campaign folder; it lives with the caller (``tests/``).
"""

from calib.simulate.nonideal import OutsideModel, random_outside_model
from calib.simulate.robot import execute, true_smr_positions
from calib.simulate.scenario import NestSpec, Scenario, TrackerNoise, make_scenario, noise_free, random_truth
from calib.simulate.sessions import SessionData, simulate_campaign, simulate_program, simulate_tool_session

__all__ = [
    "NestSpec",
    "OutsideModel",
    "Scenario",
    "SessionData",
    "TrackerNoise",
    "execute",
    "make_scenario",
    "noise_free",
    "random_outside_model",
    "random_truth",
    "simulate_campaign",
    "simulate_program",
    "simulate_tool_session",
    "true_smr_positions",
]
