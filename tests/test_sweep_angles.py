"""A sweep's log that does not describe its shots stops the run (calib.identify.sweep_angles):
two poses numbered the other way round, or a joint that missed its command, found against the
noise and named by their controller log lines; clean maps, with transmission errors the map's
harmonics do not follow, never stop."""

from __future__ import annotations

import numpy as np
import pytest

from calib.campaign import key_mechanism, read_campaign
from calib.identify.error_maps import joint_map
from calib.identify.pipeline import link_sessions, register, session_axes
from calib.identify.sweep_angles import SweepLogError, check_pose_angles, off_poses
from tests.support.corpus import BY_ID, SWEEP_LOG, make_case

#: a map's poses as the reference design has them: the sweep's 66, the link session's 51
SWEEP, LINK = "joints/m1_q2", "links/m1"
N_SWEEP, N_LINK = 66, 51
#: the largest nest radius of a sweep (mm) and the per-pose angle noise (deg) of a clean map:
#: its robust scale comes out 0.0008–0.0011° on the simulated campaigns, the link poses' larger
RADIUS = 350.0
NOISE = 0.001


def clean_map(rng: np.random.Generator) -> tuple[np.ndarray, list[str]]:
    """A clean map's residuals (deg), the link session's twice as noisy."""
    sweep = rng.normal(0.0, NOISE, N_SWEEP)
    link = rng.normal(0.0, 2 * NOISE, N_LINK)
    return np.concatenate([sweep, link]), [SWEEP] * N_SWEEP + [LINK] * N_LINK


@pytest.mark.parametrize("seed", range(8))
def test_two_exchanged_poses_are_found_and_nothing_else(seed: int) -> None:
    rng = np.random.default_rng(seed)
    r, sessions = clean_map(rng)
    k = int(rng.integers(1, N_SWEEP - 1))
    r[k] += 2.0
    r[k + 1] -= 2.0  # the sweep steps 2° a pose
    off, deviation = off_poses(r, sessions, RADIUS)
    assert np.flatnonzero(off).tolist() == [k, k + 1]
    assert deviation[k] == pytest.approx(2.0, abs=0.01)


@pytest.mark.parametrize("seed", range(8))
def test_a_missed_command_of_a_twentieth_of_a_degree_is_found(seed: int) -> None:
    # 0.05° at 350 mm: 0.31 mm along the circle, three times the gross error
    rng = np.random.default_rng(100 + seed)
    r, sessions = clean_map(rng)
    k = int(rng.integers(N_SWEEP, N_SWEEP + N_LINK))  # in the link session
    r[k] -= 0.05
    assert np.flatnonzero(off_poses(r, sessions, RADIUS)[0]).tolist() == [k]


def test_clean_maps_never_stop() -> None:
    rng = np.random.default_rng(7)
    for _ in range(500):
        r, sessions = clean_map(rng)
        assert not off_poses(r, sessions, RADIUS)[0].any()


@pytest.mark.parametrize(
    ("shape", "amplitude"),
    [
        ("third harmonic", 0.01),  # twice the largest cyclic error, that H ≤ 2 cannot follow
        ("saw tooth of ten teeth", 0.01),
        ("a step halfway", 0.01),
    ],
)
def test_what_the_harmonics_do_not_follow_is_not_a_fault(shape: str, amplitude: float) -> None:
    # 0.01° at 350 mm is 0.06 mm: many robust σ off, but not a gross error at the nests
    q = np.linspace(-75.0, 55.0, N_SWEEP + N_LINK)
    form = {
        "third harmonic": np.sin(np.radians(3 * q)),
        "saw tooth of ten teeth": 2 * ((10 * q / 360.0) % 1.0) - 1,
        "a step halfway": np.sign(q + 10.0),
    }[shape]
    r, sessions = clean_map(np.random.default_rng(3))
    assert not off_poses(r + amplitude * form, sessions, RADIUS)[0].any()


def test_the_message_names_each_pose_by_its_log_line() -> None:
    r = np.zeros(20)
    r[:10] = np.tile([0.001, -0.001], 5)
    r[10:] = np.tile([0.002, -0.002], 5)
    r[4], r[13] = 1.0, -0.5
    sessions = [SWEEP] * 10 + [LINK] * 10
    poses = np.r_[1:11, 1:11]
    with pytest.raises(SweepLogError) as caught:
        check_pose_angles(r, sessions, poses, poses + 1, 300.0, SWEEP)
    assert str(caught.value) == (
        "joints/m1_q2: at 2 of the 20 poses of joints/m1_q2, links/m1 the nests are not where the controller "
        "log puts them on their circles (their angle less the commanded travel; every other pose within "
        "0.002°): joints/m1_q2.robot.csv line 6 (pose 5): +1.000°, 5.24 mm along the circle; "
        "links/m1.robot.csv line 5 (pose 4): -0.500°, 2.62 mm along the circle. Are the poses numbered "
        "alike in the tracker export and the controller log, and did the joint reach each commanded angle?"
    )


def test_the_fixture_with_two_poses_exchanged_stops_at_its_sweep(tmp_path) -> None:
    folder = make_case(BY_ID["late-poses-exchanged"], tmp_path)
    campaign = read_campaign(folder)
    sessions, _ = register(dict(campaign.sessions), campaign.config)
    key, nests, nominal = "joints/m2_q4", campaign.config["nests"], campaign.nominal
    axes = {k: session_axes(sessions[k], k, nests, nominal) for k in (key, "links/m2")}
    links = [df for k, df in link_sessions(sessions, axes).items() if key_mechanism(k) == "m2"]
    with pytest.raises(SweepLogError, match=rf"{SWEEP_LOG} line 11 \(pose 10\): \+2\.000°.*line 12 \(pose 11\)"):
        joint_map(sessions[key], key, axes[key].estimates, "m2", nominal.home["q4"], links)
