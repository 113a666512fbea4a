"""Tracker stations: registration by reference shots, and a tracker bumped mid-session."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.campaign import read_campaign
from calib.identify import StationError, identify
from calib.identify.stations import Station, perturb, register_session
from calib.model import load_model
from calib.rotations import apply, invert
from calib.simulate import make_scenario, random_truth, simulate_campaign
from calib.simulate.writer import write_campaign
from tests.support.campaigns import Simulated, simulated_seed, tolerance
from tests.support.paths import NOMINAL_PATH, SEEDS

#: issue "robustness": groups 1–4 within these of the truth, re-stationed or not
STRICT = {"mm": 0.03, "deg": 0.006}
DISTAL = {"l_12", "l_14", "l_22", "l_24"}


def strict_tolerance(parameter: str, unit: str) -> float:
    return 0.08 if parameter in DISTAL else STRICT[unit]


@functools.cache
def restationed(seed: int, root: str) -> Simulated:
    """The seed's campaign with the tracker at a new station for every session after world/nests."""
    nominal = load_model(NOMINAL_PATH)
    truth = random_truth(nominal, np.random.default_rng(seed))
    scenario = make_scenario(truth, seed, restation=True)
    folder = Path(root) / f"restation{seed}"
    write_campaign(folder, scenario, simulate_campaign(scenario, nominal, iso_sessions=0), NOMINAL_PATH)
    campaign = read_campaign(folder)
    return Simulated(
        truth, campaign, identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    )


def _assert_strict(t: pd.DataFrame) -> None:
    t = t.assign(tol=[strict_tolerance(p, u) for p, u in zip(t["parameter"], t["unit"])])
    bad = t[t["error"].abs() > t["tol"]]
    assert bad.empty, f"outside tolerance:\n{bad.to_string()}"


def test_same_station_keeps_the_identity(campaigns_dir: str) -> None:
    sim = simulated_seed(SEEDS[0], campaigns_dir)
    stations = sim.ident.stations
    assert set(stations) == set(sim.campaign.sessions) - {"world/nests"}
    for key, st in stations.items():
        assert st.status == "same", key
        assert np.array_equal(st.T_L0_Ls, np.eye(4)) and st.n_reference == 12
        assert st.offset < 0.05 and max(st.drift.values()) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS[:3])
def test_restationed_tracker_is_registered(seed: int, campaigns_dir: str) -> None:
    sim = restationed(seed, campaigns_dir)
    for key, st in sim.ident.stations.items():
        assert st.status == "registered", key
        assert st.offset > 500.0  # metres away
        assert st.layout_rms < 0.02
        assert np.all(np.sqrt(np.diag(st.cov)[:3]) < 0.05)
    print(sim.errors()[["parameter", "error", "std", "z"]].to_string())
    _assert_strict(sim.errors())  # the model's values (refined by the tool shots)
    direct = sim.direct_errors()
    assert (direct["error"].abs() <= [tolerance(p, u) for p, u in zip(direct["parameter"], direct["unit"])]).all()
    fit = sim.ident.end_effector
    assert fit is not None and fit.rms < 0.03


@pytest.mark.slow
def test_restationed_uncertainty_carries_the_registration(campaigns_dir: str) -> None:
    """The registration adds to σ: without it, the joint points would claim to be more certain."""
    from calib.identify import joint_points

    ident = restationed(SEEDS[0], campaigns_dir).ident
    nominal = restationed(SEEDS[0], campaigns_dir).campaign.nominal
    ests = [e for k, a in ident.axes.items() if "m2" in k for e in a.estimates]
    ignored = joint_points(ident.world, ests, nominal, "m2", stations={})
    carried = joint_points(ident.world, ests, nominal, "m2", stations=ident.stations)
    np.testing.assert_allclose(carried.yz, ignored.yz, atol=1e-12)
    assert np.all(np.diag(carried.cov) > np.diag(ignored.cov))


def test_a_bumped_tracker_stops_naming_the_session(tmp_path: Path) -> None:
    nominal = load_model(NOMINAL_PATH)
    truth = random_truth(nominal, np.random.default_rng(7))
    scenario = make_scenario(truth, 7, bumps={"links/m2": (0.15, 0.01)})
    write_campaign(tmp_path / "bump", scenario, simulate_campaign(scenario, nominal, iso_sessions=0), NOMINAL_PATH)
    c = read_campaign(tmp_path / "bump")
    with pytest.raises(StationError) as err:
        identify(c.sessions, c.config, c.nominal, c.smr_radius)
    message = str(err.value)
    assert message.startswith(
        "links/m2.tracker.csv: the tracker moved during the session: the reference shots at "
        "its end differ from those at its start by PW1 "
    )
    sizes = [float(v) for v in pd.Series(message.split(" mm")).str.extract(r"PW\d ([0-9.]+)$")[0].dropna()]
    assert len(sizes) == 3 and all(0.1 < v < 1.5 for v in sizes)


def test_a_session_without_reference_shots_is_assumed_unmoved(campaigns_dir: str) -> None:
    from tests.support.campaigns import old_format_seed

    sim = old_format_seed(SEEDS[0], campaigns_dir)
    assert {st.status for st in sim.ident.stations.values()} == {"assumed"}


def test_registration_is_exact_on_noise_free_shots() -> None:
    """Reference shots from a known station give that station back; perturb matches the covariance's chart."""
    rng = np.random.default_rng(3)
    nests = {"PW1": np.array([800.0, 0, 0]), "PW2": np.array([300.0, 600, 0]), "PW3": np.zeros(3)}
    angle = np.radians(35.0)
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    T_L0_Ls = np.eye(4)
    T_L0_Ls[:3, :3], T_L0_Ls[:3, 3] = R, [1500.0, -800.0, 40.0]
    names = [n for n in nests for _ in range(4)]
    ref_Ls = apply(invert(T_L0_Ls), np.stack([nests[n] for n in names])) + rng.normal(0, 1e-9, (12, 3))
    line = list(range(1, 7)) + list(range(20, 26))
    session = pd.DataFrame(
        {
            "session": "joints/m1_q2",
            "pose": -1,
            "target": names,
            "x": ref_Ls[:, 0],
            "y": ref_Ls[:, 1],
            "z": ref_Ls[:, 2],
            "line": line,
            "reference": True,
        }
    )
    pose_row = session.iloc[:1].assign(pose=1, target="M1N1", line=10, reference=False)
    session = pd.concat([session, pose_row], ignore_index=True)
    nest_table = pd.DataFrame(
        {
            "pose": range(3),
            "target": list(nests),
            "x": [p[0] for p in nests.values()],
            "y": [p[1] for p in nests.values()],
            "z": [p[2] for p in nests.values()],
        }
    )
    st = register_session(session, nest_table, ["PW1", "PW2", "PW3"])
    assert st.status == "registered"
    np.testing.assert_allclose(st.T_L0_Ls, T_L0_Ls, atol=1e-7)
    round_trip = Station.from_table(st.to_table())
    np.testing.assert_allclose(round_trip.T_L0_Ls, st.T_L0_Ls)
    np.testing.assert_allclose(round_trip.cov, st.cov)
    assert round_trip.status == st.status and round_trip.n_reference == st.n_reference
    # a pure rotation error about the registration's translation point leaves that point fixed
    p, _ = perturb(st, st.T_L0_Ls[:3, 3][None, :], np.array([0, 0, 0, 0, 0, 1e-3]))
    np.testing.assert_allclose(p[0], st.T_L0_Ls[:3, 3])


@pytest.mark.slow
def test_a_beam_break_in_a_reference_shot_is_left_out(campaigns_dir: str, tmp_path: Path) -> None:
    import shutil

    sim = simulated_seed(SEEDS[0], campaigns_dir)
    folder = tmp_path / "refbad"
    shutil.copytree(sim.campaign.root, folder)
    path = folder / "joints" / "m1_q3.tracker.csv"
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith(",PW2,"))
    fields = lines[k].split(",")
    fields[2] = f"{float(fields[2]) + 2.0:.4f}"
    lines[k] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    c = read_campaign(folder)
    ident = identify(c.sessions, c.config, c.nominal, c.smr_radius)
    st = ident.stations["joints/m1_q3"]
    assert st.status == "same" and len(st.rejected) == 1
    line, target, distance = st.rejected[0]
    assert (line, target) == (k + 1, "PW2") and distance == pytest.approx(2.0, abs=0.05)
    back = Station.from_table(st.to_table()).rejected
    assert back[0][:2] == st.rejected[0][:2] and back[0][2] == pytest.approx(distance, abs=1e-4)
    before = sim.ident.parameters.set_index("parameter")["identified"]
    after = ident.parameters.set_index("parameter")["identified"]
    assert (after - before).abs().max() < 1e-9  # the session is used exactly as without the bad shot's damage
