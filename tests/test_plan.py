"""``medrue plan``: the programs stay assemblable on robots that are not the nominal, the tool
poses are chosen for their information, and the files are the contract's (docs/CAMPAIGN.md,
"Programs")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib.backlash import backlash_direction
from calib.campaign.config import iso_settings, load_config
from calib.model import JOINTS, load_model
from calib.plan.design import (
    DESIGN_NAMES,
    box_information,
    i_criterion,
    predicted_u,
    prior_information,
    select_poses,
)
from calib.plan.make import PROGRAM_ORDER, make_plan, session_programs, tool_box
from calib.plan.programs import (
    ToolPoses,
    above_plate,
    five_bar_margin_ok,
    perturbed_robots,
    tool_candidates,
    tool_program,
)
from calib.plan.sheets import write_plan
from calib.runtime.cli import main
from calib.uncertainty.propagation import smr_jacobian
from tests.support.campaigns import Simulated
from tests.support.paths import FIXTURE, NOMINAL_PATH
from tests.support.plans import ISO_BOXES, NOMINAL_VARIANTS, nominal_variant, plan_folder

#: a prior as the direct sessions give it: 5 µm and 2 mdeg on groups 1–4
PRIOR = np.diag(
    [(0.002 if n.startswith(("dq", "theta", "gamma", "beta", "alpha")) else 0.005) ** 2 for n in DESIGN_NAMES[:26]]
)
SIGMA = 0.0077


@pytest.mark.parametrize("iso_name", sorted(ISO_BOXES))
@pytest.mark.parametrize("variant", sorted(NOMINAL_VARIANTS))
def test_programs_are_assemblable_on_other_robots(variant: str, iso_name: str, tmp_path: Path) -> None:
    nominal = nominal_variant(variant)
    folder = plan_folder(tmp_path / "c", nominal, ISO_BOXES[iso_name])
    config = load_config(folder)
    iso = iso_settings(config)
    assert iso is not None
    programs, notes = session_programs(nominal, config, iso, perturbed_robots(nominal, 24, seed=0))
    assert notes == []
    assert list(programs) == [k for k in PROGRAM_ORDER if k != "tool/ee1"]
    # robots the programs were not checked on, as far from the nominal
    others = perturbed_robots(nominal, 8, seed=99)
    for key, table in programs.items():
        q = table[list(JOINTS)].to_numpy(float)
        assert (table["pose"] == np.arange(1, len(table) + 1)).all(), key
        for robot in others:
            assert five_bar_margin_ok(robot, q, margin=0.02).all(), key
            for mech in ("m1", "m2"):
                assert above_plate(robot, q, mech), key
    rng = np.random.default_rng(3)
    tool = tool_candidates(others[:4], nominal, iso["centre"], rng, 50)
    assert all(five_bar_margin_ok(r, tool.q).all() for r in others[:4])


def test_programs_keep_the_reference_design(tmp_path: Path) -> None:
    nominal = load_model(NOMINAL_PATH)
    config = load_config(plan_folder(tmp_path / "c"))
    iso = iso_settings(config)
    assert iso is not None
    programs, _ = session_programs(nominal, config, iso, perturbed_robots(nominal, 4))
    home = np.array(nominal.home_vector())
    guide = programs["world/guide"][list(JOINTS)].to_numpy(float)
    np.testing.assert_allclose(guide[:, 0], np.linspace(-300.0, 300.0, 25))
    np.testing.assert_allclose(guide[:, 1:], np.tile(home[1:], (25, 1)))
    sweep = programs["joints/m2_q4"][list(JOINTS)].to_numpy(float)
    assert len(sweep) == 66 and np.allclose(sweep[0], home)  # home, then 65 steps of 2°
    np.testing.assert_allclose(np.abs(np.diff(sweep[:, 3])), 2.0)
    links = programs["links/m1"][list(JOINTS)].to_numpy(float)
    assert len(links) == 51 and np.allclose(links[0], home)
    assert np.corrcoef(links[1:, 1] - home[1], links[1:, 2] - home[2])[0, 1] < -0.5  # opposite motions
    iso_table = programs["iso/nominal/s01"]
    assert list(iso_table.columns) == ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z", *JOINTS]
    assert len(iso_table) == 30 * 16


def _candidates(nominal, n: int = 600) -> ToolPoses:
    centre = ISO_BOXES["spec"]["centre"]
    return tool_candidates(perturbed_robots(nominal, 4), nominal, centre, np.random.default_rng(5), n)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_selection_beats_random_designs(seed: int) -> None:
    nominal = load_model(NOMINAL_PATH)
    iso = ISO_BOXES["spec"]
    A = box_information(nominal, iso)
    prior = prior_information(PRIOR)
    design = select_poses(nominal, _candidates(nominal), 40, prior, A, SIGMA, 0.0)
    random = tool_program([nominal], nominal, iso["centre"], np.random.default_rng(seed), 40)
    J = smr_jacobian(nominal, DESIGN_NAMES, random.q, s=backlash_direction(random.q[:, 0], 0.0))
    C_random = np.linalg.inv(prior + np.einsum("nik,nil->kl", J, J) / SIGMA**2)
    assert design.criterion[-1] < 0.9 * i_criterion(A, C_random)
    assert np.all(np.diff(design.criterion) <= 0)  # each pose adds information


def test_the_rank_update_is_the_inverse_of_the_information() -> None:
    nominal = load_model(NOMINAL_PATH)
    iso = ISO_BOXES["spec"]
    prior = prior_information(PRIOR)
    design = select_poses(nominal, _candidates(nominal, 300), 30, prior, box_information(nominal, iso), SIGMA, 0.0)
    s = backlash_direction(design.poses.q[:, 0], 0.0)
    np.testing.assert_array_equal(s, design.s)  # the visiting order gives the directions it assumed
    J = smr_jacobian(nominal, DESIGN_NAMES, design.poses.q, s=s)
    C = np.linalg.inv(prior + np.einsum("nik,nil->kl", J, J) / SIGMA**2)
    np.testing.assert_allclose(design.cov, C, rtol=1e-6, atol=1e-12)
    up = int((design.s > 0).sum())
    assert 0.4 * 30 - 1 <= up <= 0.6 * 30 + 1  # both approach directions of q1


def test_prior_information_by_hand() -> None:
    cov = np.array([[1e-4, 5e-5], [5e-5, 1e-4]])  # σ 10 µm each, correlation 0.5
    info = prior_information(cov, ("x_W", "y_W", "b_q1"))
    # the inverse of [[1, .5], [.5, 1]]·1e-4 is [[4, -2], [-2, 4]]/3·1e4
    np.testing.assert_allclose(info[:2, :2], np.array([[4.0, -2.0], [-2.0, 4.0]]) / 3.0 * 1e4)
    assert info[2, 2] == pytest.approx(1e-4) and info[2, :2].tolist() == [0.0, 0.0]


@pytest.fixture(scope="module")
def written_plan(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A plan of 40 tool poses predicted from one tracker station (the slow tier checks the
    prediction itself, tests/test_plan_prediction.py), written."""
    root = tmp_path_factory.mktemp("plan")
    folder = plan_folder(root / "campaign")
    write_plan(make_plan(folder, poses=40, stations=1), root / "plan")
    return folder, root / "plan"


def test_the_plan_folder_is_the_contract(written_plan: tuple[Path, Path]) -> None:
    folder, out = written_plan
    for key in PROGRAM_ORDER:
        table = pd.read_csv(out / f"{key}.program.csv")
        expected = ["pose", "cycle", "point", "cmd_x", "cmd_y", "cmd_z"] if key.startswith("iso/") else ["pose"]
        assert list(table.columns) == [*expected, *JOINTS], key
        assert (table["pose"] == np.arange(1, len(table) + 1)).all()
    assert len(pd.read_csv(out / "tool/ee1.program.csv")) == 40
    record = json.loads((out / "plan.json").read_text())
    std = {n: v["std"] for n, v in record["parameters"].items()}
    # every parameter the campaign identifies, none of the four the tool SMR cannot see
    assert set(std) == set(DESIGN_NAMES) and all(v > 0 for v in std.values())
    # dq6 and smr_y move the SMR alike at every wrist roll (docs/PLANNING.md): only they stay loose
    assert {n for n, v in std.items() if v > 0.05} <= {"dq6", "smr_y"}
    linear = record["design"]["linear_U_max_parameters"]
    assert linear["selected"] < linear["random"]
    assert record["design"]["tool_half_box_mm"] == [220.5, 90.0, 70.0]  # the reference design's box
    sessions = {s["session"]: s for s in record["sessions"]}
    assert sessions["world/guide"]["shots"] == 25 and sessions["world/guide"]["reference_shots"] == 12
    assert sessions["links/m2"]["shots"] == 51 * 10  # every nest of m2 at every pose
    assert sessions["joints/m1_q2"]["shoot"] == ["M1N1", "M1N2", "M1N3", "M1N8", "M1N9", "M1N10"]
    total = sum(s["shots"] + s["reference_shots"] for s in record["sessions"])
    assert record["total_shots"] == total
    assert record["duration_hours"] == pytest.approx(total * 4 / 3600, abs=0.02)
    iso_box = record["predicted_u"]["regions"]["ISO box"]
    assert 0.005 < iso_box["U_mean"] <= iso_box["U_max"] < 0.05
    assert sessions["world/nests"]["shots"] == 3 * 5 and record["world_nest_shots"] == 5
    # the world frame's definition is most of U: more shots of its nests bring U down
    assert record["advice"]["world_nest_shots"] == 20
    assert record["advice"]["U_max_iso_box"] < 0.9 * iso_box["U_max"]
    sheet = (out / "README.md").read_text()
    assert "PW1, PW2, PW3, 2 shots each" in sheet and "`tool/ee1.program.csv`" in sheet
    assert sorted(p.name for p in folder.iterdir()) == ["campaign.yaml", "nominal.yaml"]  # never written to


def test_plan_refuses_to_write_into_the_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = plan_folder(tmp_path / "c")
    assert main(["plan", str(folder), "-o", str(folder / "plan")]) == 1
    err = capsys.readouterr().err
    assert err == f"medrue plan: -o {folder / 'plan'}: inside the campaign folder, which is never written to\n"


def test_plan_needs_an_iso_box(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = plan_folder(tmp_path / "c")
    text = (folder / "campaign.yaml").read_text()
    (folder / "campaign.yaml").write_text(text[: text.index("iso:")])
    assert main(["plan", str(folder), "-o", str(tmp_path / "plan")]) == 1
    err = capsys.readouterr().err
    assert err == (
        f"medrue plan: {folder}/campaign.yaml: no iso: box (the tool poses and the ISO path are planned over it)\n"
    )
    assert not (tmp_path / "plan").exists()


def test_augment_adds_the_poses_that_bring_u_down(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fixture_result: Simulated
) -> None:

    before = sorted(p.relative_to(FIXTURE) for p in FIXTURE.rglob("*"))
    out = tmp_path / "extra"
    assert main(["plan", str(FIXTURE), "-o", str(out), "--augment", "--poses", "6"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("tool/ee2  6 extra tool poses")
    record = json.loads((out / "plan.json").read_text())["augment"]
    assert record["session"] == "tool/ee2" and record["poses"] == 6 and record["measured_tool_poses"] == 80
    # before: the parameters' U the fixture's run reports over the ISO box
    names, cov = fixture_result.ident.end_effector.estimated
    reported = predicted_u(fixture_result.ident.calibrated, cov, fixture_result.campaign.iso, names).max()
    assert record["U_max_parameters_before"] == pytest.approx(reported, rel=1e-6)
    assert 0.5 * reported < record["U_max_parameters_after"] < reported
    table = pd.read_csv(out / "tool/ee2.program.csv")
    assert list(table.columns) == ["pose", *JOINTS] and len(table) == 6
    assert sorted(p.relative_to(FIXTURE) for p in FIXTURE.rglob("*")) == before  # the campaign is only read


def test_a_target_u_below_what_poses_can_give_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = plan_folder(tmp_path / "c")
    assert main(["plan", str(folder), "-o", str(tmp_path / "plan"), "--target-u", "0.002"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(
        "medrue plan: --target-u 0.002 mm: even 200 tool poses are predicted to give a U of the parameters alone of "
    )
    assert err.endswith("more shots of the world nests do: --world-shots, now 5)\n")
    assert not (tmp_path / "plan").exists()


def test_too_few_poses_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = plan_folder(tmp_path / "c")
    assert main(["plan", str(folder), "-o", str(tmp_path / "plan"), "--poses", "8"]) == 1
    assert capsys.readouterr().err == "medrue plan: --poses 8: the end-effector fit needs at least 12 tool poses\n"


def test_a_campaign_in_metres_gets_the_same_programs_in_mm(tmp_path: Path) -> None:
    nominal = load_model(NOMINAL_PATH)
    mm = plan_folder(tmp_path / "mm")
    metres = plan_folder(tmp_path / "m")
    text = (metres / "campaign.yaml").read_text()
    iso = ISO_BOXES["spec"]
    text = text.replace("units: {length: mm, angle: deg}", "units: {length: m, angle: deg}")
    text = text.replace("smr_diameter: 38.1", "smr_diameter: 0.0381")
    for key in ("centre", "half_size"):
        written = "[" + ", ".join(str(v) for v in iso[key]) + "]"
        text = text.replace(f"{key}: {written}", f"{key}: [" + ", ".join(f"{v / 1000:.6f}" for v in iso[key]) + "]")
    (metres / "campaign.yaml").write_text(text)
    robots = perturbed_robots(nominal, 4)
    programs = {}
    for folder in (mm, metres):
        config = load_config(folder)
        iso_mm = iso_settings(config)
        assert iso_mm is not None
        programs[folder.name] = session_programs(nominal, config, iso_mm, robots)[0]
    for key, table in programs["mm"].items():
        pd.testing.assert_frame_equal(programs["m"][key], table, check_exact=False, atol=1e-9)
    # P2 … P9 lie 0.8 of the way to the box's corners (ISO 9283): 15 + 0.8 × 150 mm
    assert programs["m"]["iso/nominal/s01"]["cmd_x"].max() == pytest.approx(135.0)


def test_the_tool_box_is_the_reference_designs_unless_given() -> None:
    iso = {"centre": [15.0, -3.7, 106.6], "half_size": [150.0, 60.0, 40.0]}
    np.testing.assert_allclose(tool_box(iso), [220.5, 90.0, 70.0])  # ±220 × ±90 × ±70 mm
    np.testing.assert_allclose(tool_box(iso, (290.0, 90.0, 70.0)), [290.0, 90.0, 70.0])


@pytest.mark.parametrize("value", ["290,90", "290,x,70", "290,-90,70", "290,nan,70"])
def test_a_bad_tool_box_is_refused_by_the_command_line(value: str, tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["plan", str(tmp_path), "-o", str(tmp_path / "plan"), "--tool-half-box", value])
    assert caught.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == (
        "medrue plan: error: argument --tool-half-box: expected three positive half-sizes in mm as X,Y,Z "
        f"(like 290,90,70), got {value!r}"
    )
