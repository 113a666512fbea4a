"""On noise-free data the identification is exact: the geometry chain has no bias."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from calib.identify import AxisError, JointError, WorldError, identify, joint_points
from calib.identify.axes import link_axes, sweep_axes
from calib.identify.tool_names import COMBINATIONS
from calib.simulate import make_scenario, random_truth, simulate_campaign
from calib.simulate.scenario import DEFAULT_NESTS, DEFAULT_TARGETS, TrackerNoise

CONFIG = {"targets": DEFAULT_TARGETS, "nests": DEFAULT_NESTS}
QUIET = TrackerNoise(1e-7, 0.0, 1e-7, 0.0)
HOME = (0.0, -20.0, -45.0, -20.0, -45.0, 0.0)


def _sessions(truth, nominal, **overrides) -> dict[str, pd.DataFrame]:
    """Session tables straight from the simulator (what the reader would give, without reference shots)."""
    sc = make_scenario(truth, 11, reference_shots=False, **overrides)
    out = {}
    for s in simulate_campaign(sc, nominal, iso_sessions=0):
        if s.robot is not None:  # each pose's line in its log: after the header, in the log's order
            log = s.robot.assign(log_line=np.arange(len(s.robot)) + 2)
            df = s.tracker.merge(log, on="pose")
        else:
            df = s.tracker.assign(log_line=0, **{f"q{k}": np.nan for k in range(1, 7)})
        out[s.key] = df.assign(session=s.key, line=np.arange(len(df)) + 2)
    return out


@pytest.fixture(scope="module")
def quiet(nominal):
    truth = random_truth(nominal, np.random.default_rng(5))
    sessions = _sessions(truth, nominal, noise=QUIET, encoder_std=0.0, q1_std=0.0)
    return truth, sessions


@pytest.mark.slow
@pytest.mark.parametrize("refine", [True, False])
def test_noise_free_campaign_recovers_the_truth(quiet, nominal, refine: bool) -> None:
    truth, sessions = quiet
    ident = identify(sessions, CONFIG, nominal, 38.1 / 2, refine=refine)
    t = ident.parameters[ident.parameters["group"] < 5]
    err = (t["identified"] - [truth[n] for n in t["parameter"]]).abs()
    print(pd.DataFrame({"parameter": t["parameter"], "error": err}).to_string())
    assert err.max() < 2e-5
    assert (t["std"] < 1e-4).all() or refine  # the refinement weights the shots by a floor of 3 µm
    # groups 5 and 6: the observable combinations and the backlash
    fit = ident.end_effector
    combinations = fit.combinations()
    true = [sum(c * truth[n] for n, c in COMBINATIONS[k].items()) for k in combinations["combination"]]
    errors = (combinations["value"] - true).abs()
    print(combinations.assign(error=errors).to_string())
    assert errors.max() < 1e-5
    assert abs(ident.calibrated["b_q1"] - truth["b_q1"]) < 1e-5


def test_short_arc_is_refused_with_names(quiet) -> None:
    _, sessions = quiet
    df = sessions["joints/m2_q4"]
    short = df[(df["target"] != "N1") | (df["pose"] <= 5)]  # N1 shot over 4 steps of 2° only
    with pytest.raises(AxisError, match=r"joints/m2_q4: circle of nest N1 about A2 \(tracker frame\): .*arc.*20"):
        sweep_axes(short, "joints/m2_q4", "m2", "q4", DEFAULT_NESTS["m2"], HOME)


def test_short_sweep_log_is_refused(quiet) -> None:
    _, sessions = quiet
    df = sessions["joints/m2_q4"]
    with pytest.raises(AxisError, match=r"joints/m2_q4.robot.csv: q4 moves over 8° only; a sweep needs at least 20°"):
        sweep_axes(df[df["pose"] <= 5], "joints/m2_q4", "m2", "q4", DEFAULT_NESTS["m2"], HOME)


def test_sweep_log_keeps_the_other_joints_at_home(quiet) -> None:
    """A log that moves another joint (a mislabelled file, say) must not be fitted as this sweep."""
    _, sessions = quiet
    df = sessions["joints/m2_q4"].copy()
    df.loc[df["pose"] >= 10, "q5"] += 5.0
    with pytest.raises(
        AxisError,
        match=r"joints/m2_q4.robot.csv pose 10: q5 = -40, but a sweep of q4 keeps every "
        r"other joint at home \(q5 = -45\); 57 pose\(s\) affected",
    ):
        sweep_axes(df, "joints/m2_q4", "m2", "q4", DEFAULT_NESTS["m2"], HOME)


def test_home_pose_within_the_log_precision(quiet, nominal) -> None:
    """A log in rad with 6 decimals is off the model's home by up to 3e-5°: still home."""
    _, sessions = quiet
    df = sessions["links/m1"].copy()
    q = df[["q2", "q3", "q4", "q5", "q6"]].to_numpy()
    df[["q2", "q3", "q4", "q5", "q6"]] = np.degrees(np.round(np.radians(q), 6))
    assert np.abs(df[df["pose"] == 1][["q2", "q3"]].to_numpy() - [-20, -45]).max() > 1e-6
    assert len(link_axes(df, "links/m1", "m1", DEFAULT_NESTS["m1"], nominal.home_vector()).estimates) == 5


def test_link_session_without_home_pose(quiet, nominal) -> None:
    _, sessions = quiet
    df = sessions["links/m1"]
    with pytest.raises(AxisError, match=r"links/m1.robot.csv: no home pose"):
        link_axes(df[df["pose"] != 1], "links/m1", "m1", DEFAULT_NESTS["m1"], nominal.home_vector())


def test_a_link_log_with_two_columns_swapped_says_so(quiet, nominal) -> None:
    _, sessions = quiet
    df = sessions["links/m2"].rename(columns={"q4": "q5", "q5": "q4"})
    with pytest.raises(AxisError) as caught:
        link_axes(df, "links/m2", "m2", DEFAULT_NESTS["m2"], nominal.home_vector())
    assert str(caught.value) == (
        "links/m2.robot.csv: no home pose (a pose with joints equal to the model's home {'q1': 0.0, 'q2': -20.0, "
        "'q3': -45.0, 'q4': -20.0, 'q5': -45.0, 'q6': 0.0}); pose 1 is the home with q4 and q5 exchanged: are "
        "the log's columns q4 and q5 swapped?"
    )


def test_missing_nests_are_named(quiet) -> None:
    _, sessions = quiet
    df = sessions["joints/m2_q5"]
    with pytest.raises(AxisError) as caught:
        sweep_axes(df[df["target"] != "N4"], "joints/m2_q5", "m2", "q5", DEFAULT_NESTS["m2"], HOME)
    assert str(caught.value) == (
        "joints/m2_q5: no nest traces B2: none of its nests (N4) is in joints/m2_q5.tracker.csv, which has "
        "N5, N6, N7. Is the file this session's export (not another session's), and are the nests listed "
        "under the right links in campaign.yaml?"
    )


def test_mechanism_without_link_session(quiet, nominal) -> None:
    _, sessions = quiet
    partial = {k: v for k, v in sessions.items() if k != "links/m2"}
    with pytest.raises(JointError, match=r"mechanism m2: no estimate of \['E2'\]"):
        identify(partial, CONFIG, nominal, 38.1 / 2)


def test_missing_world_session(quiet, nominal) -> None:
    _, sessions = quiet
    partial = {k: v for k, v in sessions.items() if k != "world/guide"}
    with pytest.raises(WorldError, match="campaign has no world/guide session"):
        identify(partial, CONFIG, nominal, 38.1 / 2)


def test_a_nest_that_traces_no_circle_stops_the_fit(quiet) -> None:
    """A nest that wobbles 0.5 mm off its circle (a loose nest, a slipping link) stops the run."""
    _, sessions = quiet
    df = sessions["joints/m2_q4"].copy()
    wobble = df["target"] == "N1"
    df.loc[wobble, ["x", "y", "z"]] += np.random.default_rng(0).normal(0, 0.5, (int(wobble.sum()), 3))
    with pytest.raises(
        AxisError,
        match=r"joints/m2_q4: circle of nest N1 about A2 \(tracker frame\): RMS .* mm "
        r"exceeds 0.25 mm \(max_fit_rms\): is N1 fixed to L21",
    ):
        sweep_axes(df, "joints/m2_q4", "m2", "q4", DEFAULT_NESTS["m2"], HOME)
    assert (
        len(sweep_axes(sessions["joints/m2_q4"], "joints/m2_q4", "m2", "q4", DEFAULT_NESTS["m2"], HOME).estimates) == 6
    )


@pytest.mark.slow
def test_a_nest_listed_under_the_wrong_link_is_refused(quiet, nominal) -> None:
    """N3 (on L21) listed under L24 traces a fine circle in the q4 sweep, but about A2, not D2."""
    _, sessions = quiet
    ident = identify(sessions, CONFIG, nominal, 38.1 / 2)
    wrong = {**DEFAULT_NESTS["m2"], "L21": ["N1", "N2"], "L24": ["N8", "N9", "N10", "N3"]}
    sweep = sweep_axes(sessions["joints/m2_q4"], "joints/m2_q4", "m2", "q4", wrong, HOME)
    assert any(e.joint == "D2" and e.nest == "N3" for e in sweep.estimates)
    others = [e for k, a in ident.axes.items() if k.startswith(("joints/m2_q5", "links/m2")) for e in a.estimates]
    with pytest.raises(
        JointError,
        match=r"(?s)disagree.*D2 from joints/m2_q4 nest N3 \(frame L\) is .* mm from "
        r"the combined point",
    ):
        joint_points(ident.world, [*sweep.estimates, *others], nominal, "m2")
    # in a link session the same mistake gives no circle at all
    layout = {**DEFAULT_NESTS, "m2": wrong}
    with pytest.raises(AxisError, match=r"links/m2: circle of nest N3 about D2 \(frame of L23\): RMS"):
        identify(sessions, {**CONFIG, "nests": layout}, nominal, 38.1 / 2)
