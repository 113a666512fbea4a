"""The Snakemake workflow on copies of the fixture campaign, run as a user runs it.

Every test starts from the session's finished run of the fixture without ``iso/calibrated``
(tests.support.workflow.finished_fixture); each test that changes something works on a copy
of it (files copied with their modification times, ``.snakemake`` included), so the tests
are independent and only the first pays for a full run.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import calib
from calib import artifact
from calib.campaign import UNITS
from calib.identify import WorldFrame
from calib.iso.assess import assess, iso_shots_world
from calib.iso.metrics import vap_p1
from calib.iso.program import iso_program
from calib.iso.shots import iso_shots
from calib.model import load_model
from tests.support import fixture_numbers
from tests.support.paths import FIXTURE
from tests.support.workflow import (
    CAMPAIGN,
    NAME,
    clone,
    finished_fixture,
    identify_copy,
    job,
    ok,
    output_of,
    perturbed_sweep,
    planned,
    renoised_copy,
    results,
    snakemake,
)

pytestmark = pytest.mark.slow


# --------------------------------------------------------------------------------------
# The shared run
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def base(shared_dir: Path) -> Path:
    """The fixture without iso/calibrated, run to the end (report and recording included)."""
    return finished_fixture(shared_dir)


@pytest.fixture
def work(base: Path, tmp_path: Path) -> Path:
    """A private copy of the finished base project."""
    return clone(base, tmp_path / "project")


# --------------------------------------------------------------------------------------
# (1) a full run gives what calib computes directly
# --------------------------------------------------------------------------------------


def test_parameters_match_direct_identification(base):
    campaign, ident = identify_copy(base)
    table = artifact.read_table(results(base) / "model" / "parameters.parquet")
    assert list(table.columns) == ["parameter", "group", "unit", "nominal", "identified", "std", "method"]
    expected = ident.parameters
    assert table["parameter"].tolist() == expected["parameter"].tolist()
    assert len(table) == 37
    assert table["group"].tolist() == expected["group"].tolist()
    assert table["unit"].tolist() == expected["unit"].tolist()
    assert table["method"].tolist() == expected["method"].tolist()
    for column in ("nominal", "identified", "std"):
        np.testing.assert_allclose(
            table[column].to_numpy(float),
            expected[column].to_numpy(float),
            rtol=1e-12,
            atol=1e-12,
            equal_nan=True,
            err_msg=column,
        )
    # the run identified something: groups 1-4 have uncertainties and moved off nominal
    identified = table[table["group"] <= 4]
    assert identified["std"].notna().all() and (identified["std"] > 0).all()
    assert (identified["identified"] - identified["nominal"]).abs().max() > 0.1

    calibrated = load_model(results(base) / "model" / "calibrated.yaml")
    for name in table["parameter"]:
        assert calibrated[name] == pytest.approx(ident.calibrated[name], rel=1e-12, abs=1e-12), name

    program = pd.read_csv(results(base) / "model" / "iso_program_calibrated.csv")
    direct = iso_program(ident.calibrated, campaign.config["iso"])
    assert list(program.columns) == [
        "pose",
        "cycle",
        "point",
        "cmd_x",
        "cmd_y",
        "cmd_z",
        "q1",
        "q2",
        "q3",
        "q4",
        "q5",
        "q6",
    ]
    assert program[["pose", "cycle", "point"]].equals(direct[["pose", "cycle", "point"]].astype(program.dtypes[:3]))
    np.testing.assert_allclose(
        program.iloc[:, 3:].to_numpy(float), direct.iloc[:, 3:].to_numpy(float), rtol=0, atol=1e-9
    )


def test_stage_artifacts_match_direct_identification(base):
    _, ident = identify_copy(base)
    world = WorldFrame.from_table(artifact.read_table(results(base) / "world.parquet"))
    np.testing.assert_allclose(world.T_W_L, ident.world.T_W_L, rtol=0, atol=1e-12)
    np.testing.assert_allclose(world.cov, ident.world.cov, rtol=1e-12, atol=0)
    assert world.params == pytest.approx(dict(ident.world.params), rel=1e-12)
    for mech, jp in ident.joints.items():
        table = artifact.read_table(results(base) / "joints" / f"{mech}.parquet")
        np.testing.assert_allclose(table["value"].to_numpy(), jp.yz.ravel(), rtol=0, atol=1e-10)
        est = artifact.read_table(results(base) / "joints" / f"{mech}.estimates.parquet")
        assert sorted(zip(est["session"], est["nest"])) == sorted(zip(jp.estimates["session"], jp.estimates["nest"]))
    for key, axes in ident.axes.items():
        table = artifact.read_table(results(base) / "axes" / f"{key}.parquet")
        np.testing.assert_allclose(
            artifact.list_to_array(table["centre"], 3), np.array([e.centre for e in axes.estimates]), rtol=0, atol=1e-10
        )
        res = artifact.read_table(results(base) / "axes" / f"{key}.residuals.parquet")
        np.testing.assert_allclose(res["radial"].to_numpy(), axes.residuals["radial"].to_numpy(), atol=1e-12)


def test_iso_tables_match_direct_assessment(base):
    campaign, ident = identify_copy(base)
    names = sorted(p.name for p in (results(base) / "iso").iterdir())
    assert names == ["nominal.directions.parquet", "nominal.parquet", "nominal.shots.parquet"]
    table = artifact.read_table(results(base) / "iso" / "nominal.parquet")
    sessions = {k: df for k, df in campaign.sessions.items() if k.startswith("iso/nominal/")}
    direct = assess(ident.world, sessions, "nominal")
    assert list(table.columns) == [
        "model",
        "point",
        "n",
        "APA",
        "APAx",
        "APAy",
        "APAz",
        "RP",
        "RPx",
        "RPy",
        "RPz",
        "RPA",
        "RPAx",
        "RPAy",
        "RPAz",
        "U_APA",
        "U_RPA",
        "U_RP",
    ]
    assert table["point"].tolist() == [f"P{i}" for i in range(1, 10)]
    assert (table["model"] == "nominal").all()
    pd.testing.assert_frame_equal(table, direct.reset_index(drop=True), check_dtype=False, rtol=1e-12)
    assert np.isnan(table.loc[0, "RPA"]) and table["RPA"].iloc[1:].notna().all()
    # beside the metrics, what the report and the recording draw: the shots in Φ_W and vAP per point
    shots = artifact.read_table(results(base) / "iso" / "nominal.shots.parquet")
    pd.testing.assert_frame_equal(shots, iso_shots(ident.world, sessions, "nominal"), check_dtype=False, rtol=1e-12)
    by_point = artifact.read_table(results(base) / "iso" / "nominal.directions.parquet").set_index("point")
    assert by_point.loc["P1", "vAP"] == pytest.approx(vap_p1(iso_shots_world(ident.world, sessions)), abs=1e-12)
    assert by_point.loc["P1", "directions"] >= 2


def test_every_artifact_reads_back_with_its_provenance(base):
    from calib import schemas
    from calib.identify.tool_names import COV_NAMES

    files = sorted(results(base).rglob("*.parquet"))
    # ingest (+station; validate/v01 included), world (+outliers), axes (+res, +outliers), joints (+est), the fit
    # quality, groups, end-effector, params, iso (+shots, +directions), the uncertainty budget (+map), the verdict,
    # the hold-out validation
    assert len(files) == 26 + 2 + 18 + 4 + 1 + 6 + 6 + 1 + 3 + 2 + 1 + 1
    for path in files:
        via_pandas = pd.read_parquet(path)
        via_arrow = pq.read_table(path)
        assert via_arrow.num_rows == len(via_pandas), path
        assert len(via_pandas) > 0 or path.name.endswith(".outliers.parquet"), path
        record = artifact.read_provenance(path)
        assert record["schema"] == 1
        kind = schemas.kind_for_path(path.relative_to(results(base)))
        assert (record["kind"], record["kind_version"]) == (kind.name, kind.version), path
        assert list(artifact.read_table(path).columns) == kind.columns == via_arrow.column_names, path
        assert record["units"] == kind.units, path
        assert record["code_version"].startswith(f"{calib.__version__}+")
        assert set(record["units"]) == set(via_pandas.columns), path
        assert record["inputs"], path
        for name, digest in record["inputs"].items():
            assert not Path(name).is_absolute(), name  # everything is inside the project here
            assert artifact.file_sha256(base / name) == digest, (path, name)
    ingest = artifact.read_provenance(results(base) / "ingest" / "joints" / "m2_q4.parquet")
    assert set(ingest["inputs"]) == {
        f"{CAMPAIGN.as_posix()}/{n}"
        for n in ("joints/m2_q4.tracker.csv", "joints/m2_q4.robot.csv", "campaign.yaml", "nominal.yaml")
    } | {f"results/{NAME}/ingest/world/nests.parquet"}
    assert ingest["params"]["station"] == "same"
    assert ingest["stage"] == "ingest" and ingest["params"]["session"] == "joints/m2_q4"
    assert ingest["units"] == {c: UNITS[c] for c in ingest["units"]}
    assert ingest["units"]["x"] == "mm" and ingest["units"]["q4"] == "deg"
    axes = artifact.read_provenance(results(base) / "axes" / "links" / "m2.parquet")
    assert axes["params"]["min_arc_deg"] == 20.0 and axes["units"]["arc_deg"] == "deg"
    params = artifact.read_provenance(results(base) / "model" / "parameters.parquet")
    assert params["units"]["identified"] == "[unit]"
    # world, 3 groups x 2 mechanisms, the end-effector's parameters and maps, the nominal model
    assert len(params["inputs"]) == 1 + 6 + 2 + 1
    assert f"results/{NAME}/endeffector/maps.parquet" in params["inputs"]
    ee = artifact.read_provenance(results(base) / "endeffector" / "parameters.parquet")
    assert ee["stage"] == "endeffector" and ee["params"]["sessions"] == ["tool/ee1"]
    assert f"results/{NAME}/ingest/tool/ee1.parquet" in ee["inputs"]
    assert ee["units"]["identified"] == "[unit]"
    assert json.loads(ee["units"]["cov"])[COV_NAMES.index("b_q1")] == "[unit]*mm"
    res = artifact.read_provenance(results(base) / "endeffector" / "residuals.parquet")
    assert res["units"]["r"] == "mm" and res["units"]["gamma"] == "deg"
    maps = artifact.read_provenance(results(base) / "endeffector" / "maps.parquet")
    assert maps["params"]["maps"] is True
    assert f"results/{NAME}/ingest/joints/m1_q2.parquet" in maps["inputs"]
    assert f"results/{NAME}/ingest/world/guide.parquet" in maps["inputs"]


def test_campaign_folder_is_only_read(base):
    folder = base / CAMPAIGN
    written = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))
    original = sorted(
        p.relative_to(FIXTURE).as_posix()
        for p in FIXTURE.rglob("*")
        if "calibrated" not in p.relative_to(FIXTURE).parts
    )
    assert written == original
    for name in original:
        if (FIXTURE / name).is_file():
            assert (folder / name).read_bytes() == (FIXTURE / name).read_bytes(), name


def test_recording_verifies(base):
    rerun = Path(sys.executable).with_name("rerun")
    if not rerun.exists():
        pytest.skip("no rerun CLI next to this Python")
    done = subprocess.run(
        [str(rerun), "rrd", "verify", str(base / "reports" / NAME / "campaign.rrd")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr


# --------------------------------------------------------------------------------------
# (4) nothing to do, (5) lint
# --------------------------------------------------------------------------------------


def test_unchanged_rerun_plans_nothing(work):
    assert planned(snakemake(work, "-n")) == Counter()
    # every campaign under raw/ (the same folder, found by discovery) is the same DAG
    assert planned(snakemake(work, "-n", campaign=False)) == Counter()


def test_lint_is_clean(work):
    text = ok(snakemake(work, "--lint"))
    assert "Lints for" not in text
    assert "Congratulations, your workflow is in a good condition!" in text


# --------------------------------------------------------------------------------------
# (2) adding iso/calibrated, (3) adding a second sweep of q4
# --------------------------------------------------------------------------------------


def test_adding_iso_calibrated_plans_only_its_assessment_and_the_report(work):
    shutil.copytree(FIXTURE / "iso" / "calibrated", work / CAMPAIGN / "iso" / "calibrated")
    jobs = planned(snakemake(work, "-n"))
    assert jobs == Counter(
        {
            job("ingest", c=NAME, key="iso/calibrated/s01"): 1,
            job("iso", c=NAME, model="calibrated"): 1,
            job("verdict", c=NAME): 1,
            job("report", c=NAME): 1,
            job("rerun", c=NAME): 1,
            job("index"): 1,  # the fleet index shows every campaign's figures
            job("all"): 1,
        }
    )

    nominal_before = (results(work) / "iso" / "nominal.parquet").read_bytes()
    ok(snakemake(work))
    assert (results(work) / "iso" / "nominal.parquet").read_bytes() == nominal_before
    campaign, ident = identify_copy(work)
    sessions = {k: df for k, df in campaign.sessions.items() if k.startswith("iso/calibrated/")}
    table = artifact.read_table(results(work) / "iso" / "calibrated.parquet")
    pd.testing.assert_frame_equal(
        table, assess(ident.world, sessions, "calibrated").reset_index(drop=True), check_dtype=False, rtol=1e-12
    )
    # the calibrated robot is far more accurate than the nominal one
    nominal = artifact.read_table(results(work) / "iso" / "nominal.parquet")
    assert table["APA"].max() < nominal["APA"].max() / 5
    assert planned(snakemake(work, "-n")) == Counter()
    # and the numbers are the fixture's: refactors change no result (the ISO tables to 1e-9; the
    # parameters to what another CPU's rounding may move the end-effector refinement)
    got = fixture_numbers.snapshot(results(work))
    want = json.loads(fixture_numbers.SNAPSHOT.read_text())
    assert (
        fixture_numbers.differences(
            got, want, parameters=fixture_numbers.CROSS_CPU_TOLERANCE, std_relative=fixture_numbers.CROSS_CPU_STD
        )
        == []
    )


def test_second_sweep_reruns_that_mechanism_only(work, base):
    perturbed_sweep(work / CAMPAIGN / "joints" / "m2_q4.tracker.csv", work / CAMPAIGN / "joints")
    jobs = planned(snakemake(work, "-n"))
    assert jobs == Counter(
        {
            job("ingest", c=NAME, key="joints/m2_q4_b"): 1,
            job("axes", c=NAME, key="joints/m2_q4_b"): 1,
            job("joints", c=NAME, m="m2"): 1,
            job("quality", c=NAME): 1,  # the new fits, judged over the campaign
            job("offsets", c=NAME, m="m2"): 1,
            job("assembly", c=NAME, m="m2"): 1,
            job("lengths", c=NAME, m="m2"): 1,
            job("endeffector", c=NAME): 1,
            job("uncertainty", c=NAME): 1,  # the sweeps measure the tracker's noise
            job("validation", c=NAME): 1,  # the hold-out targets against the new model's U
            job("model", c=NAME): 1,
            job("iso_program", c=NAME): 1,
            job("report", c=NAME): 1,
            job("rerun", c=NAME): 1,
            job("index"): 1,  # the fleet index shows every campaign's figures
            job("all"): 1,
        }
    )

    ok(snakemake(work, "all_results"))
    untouched = [
        "world.parquet",
        "iso/nominal.parquet",
        "joints/m1.parquet",
        "offsets/m1.parquet",
        "axes/joints/m2_q4.parquet",
        "ingest/joints/m2_q4.parquet",
    ]
    for name in untouched:
        assert (results(work) / name).read_bytes() == (results(base) / name).read_bytes(), name
    _, ident = identify_copy(work)
    assert "joints/m2_q4_b" in ident.axes
    table = artifact.read_table(results(work) / "model" / "parameters.parquet")
    np.testing.assert_allclose(
        table["identified"].to_numpy(float), ident.parameters["identified"].to_numpy(float), rtol=1e-12, atol=1e-12
    )
    # the direct method's values: m1's and the world's untouched, m2's moved
    ee = "endeffector/parameters.parquet"
    before = artifact.read_table(results(base) / ee).set_index("parameter")
    after = artifact.read_table(results(work) / ee).set_index("parameter")
    m1_or_world = [
        "x_W",
        "y_W",
        "z_W",
        "gamma_W",
        "beta_W",
        "alpha_W",
        "dq2",
        "dq3",
        "y_O1",
        "z_O1",
        "theta_1",
        "l_10",
        "l_11",
        "l_12",
        "l_13",
        "l_14",
    ]
    pd.testing.assert_series_equal(after.loc[m1_or_world, "direct"], before.loc[m1_or_world, "direct"])
    m2 = ["dq4", "dq5", "y_O2", "z_O2", "theta_2", "l_20", "l_21", "l_22", "l_23", "l_24"]
    assert (after.loc[m2, "direct"] != before.loc[m2, "direct"]).any()
    # the extra sweep is one more estimate of A2 and B2 in the joints stage
    est = artifact.read_table(results(work) / "joints" / "m2.estimates.parquet")
    assert "joints/m2_q4_b" in set(est["session"])


def test_a_report_code_edit_reruns_only_the_report(work):
    # the report's own code (not the recording's, not the stylesheet the fleet pages share)
    html = work / "calib" / "report" / "html.py"
    text = html.read_text()
    assert "def render_report(" in text
    html.write_text(text.replace("def render_report(", "# (an edit)\ndef render_report(", 1))
    jobs = planned(snakemake(work, "-n"))
    assert jobs == Counter({job("report", c=NAME): 1, job("all"): 1})
    # and a change to the numerical code re-runs the stages that use it
    model = work / "calib" / "identify" / "parameters.py"
    model.write_text(model.read_text() + "\n# an edit\n")
    assert job("world", c=NAME) in planned(snakemake(work, "-n"))


def test_a_setting_reruns_the_stages_that_read_it(work):
    """A rule's settings are an input file of their own (calib.runtime.settings), not
    Snakemake's params trigger: a new max_chi2 re-runs the joints and what follows them, not
    the ingest, the world frame, the circle fits or the ISO assessment; the settings file of
    an unchanged job keeps its time."""
    settings = work / ".snakemake" / "medrue" / "settings"
    axes_file = settings / "axes" / NAME / "joints" / "m1_q2.json"
    joints_file = settings / "joints" / NAME / "m1.json"
    axes_time = axes_file.stat().st_mtime_ns
    new = json.loads(joints_file.read_text())["max_chi2"] + 10.0
    # (campaign=False: every campaign under raw/, the same DAG; a second --config would replace this one)
    jobs = planned(snakemake(work, "-n", "--config", f"max_chi2={new}", campaign=False))
    assert jobs[job("joints", c=NAME, m="m1")] == 1 and jobs[job("joints", c=NAME, m="m2")] == 1
    assert jobs[job("model", c=NAME)] == 1 and jobs[job("report", c=NAME)] == 1, jobs
    untouched = {"ingest", "world", "axes", "iso"}
    assert not [j for j in jobs if j[0] in untouched], jobs
    assert json.loads(joints_file.read_text())["max_chi2"] == new
    assert axes_file.stat().st_mtime_ns == axes_time
    ok(snakemake(work, "--config", f"max_chi2={new}", campaign=False))
    assert planned(snakemake(work, "-n", "--config", f"max_chi2={new}", campaign=False)) == Counter()


def test_second_tool_session_reruns_the_end_effector_stage_only(work, base):
    tool = work / CAMPAIGN / "tool"
    renoised_copy(tool / "ee1.tracker.csv", tool / "ee2.tracker.csv", seed=11)
    jobs = planned(snakemake(work, "-n"))
    assert jobs == Counter(
        {
            job("ingest", c=NAME, key="tool/ee2"): 1,
            job("endeffector", c=NAME): 1,
            job("uncertainty", c=NAME): 1,
            job("validation", c=NAME): 1,
            job("model", c=NAME): 1,
            job("iso_program", c=NAME): 1,
            job("report", c=NAME): 1,
            job("rerun", c=NAME): 1,
            job("index"): 1,  # the fleet index shows every campaign's figures
            job("all"): 1,
        }
    )
    ok(snakemake(work, "all_results"))
    untouched = [
        "world.parquet",
        "iso/nominal.parquet",
        "joints/m1.parquet",
        "joints/m2.parquet",
        "lengths/m2.parquet",
        "ingest/tool/ee1.parquet",
    ]
    for name in untouched:
        assert (results(work) / name).read_bytes() == (results(base) / name).read_bytes(), name
    residuals = artifact.read_table(results(work) / "endeffector" / "residuals.parquet")
    assert Counter(residuals["session"]) == Counter({"tool/ee1": 80, "tool/ee2": 80})
    _, ident = identify_copy(work)
    table = artifact.read_table(results(work) / "model" / "parameters.parquet")
    np.testing.assert_allclose(
        table["identified"].to_numpy(float), ident.parameters["identified"].to_numpy(float), rtol=0, atol=1e-9
    )
    # twice the shots: the tool group's σ shrink
    before = artifact.read_table(results(base) / "model" / "parameters.parquet").set_index("parameter")
    after = table.set_index("parameter")
    for name in ("d_f1", "smr_y", "dq6", "b_q1"):
        assert after.loc[name, "std"] < before.loc[name, "std"], name


# --------------------------------------------------------------------------------------
# (6) bad input fails with the calib message and leaves no artifact
# --------------------------------------------------------------------------------------


def test_non_number_in_tracker_file_fails_naming_file_and_line(work):
    path = work / CAMPAIGN / "joints" / "m2_q4.tracker.csv"
    lines = path.read_text().splitlines()
    number = next(i for i, line in enumerate(lines, start=1) if line.startswith("7,N2,"))
    fields = lines[number - 1].split(",")
    fields[2] = "12.5O"  # a letter O typed for a zero
    lines[number - 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")

    done = snakemake(work, "all_results")
    assert done.returncode != 0
    message = f"raw/fixture/joints/m2_q4.tracker.csv line {number}: column 'x': not a number: '12.5O'"
    assert message in output_of(done)
    assert message in (work / "logs" / NAME / "ingest" / "joints" / "m2_q4.log").read_text()
    target = results(work) / "ingest" / "joints" / "m2_q4.parquet"
    assert not target.exists()
    assert (
        not (results(work) / "axes" / "joints" / "m2_q4.parquet").exists()
        or (results(work) / "axes" / "joints" / "m2_q4.parquet").stat().st_mtime < path.stat().st_mtime
    )
    assert [p.name for p in results(work).rglob(".*")] == []  # no temporary files anywhere
    # fixing the file makes the run whole again
    lines[number - 1] = lines[number - 1].replace("12.5O", "12.50")
    path.write_text("\n".join(lines) + "\n")
    assert job("ingest", c=NAME, key="joints/m2_q4") in planned(snakemake(work, "-n"))


def test_typo_in_campaign_yaml_names_key_and_file(base, tmp_path):
    folder = tmp_path / "typo"
    shutil.copytree(FIXTURE, folder)
    text = (folder / "campaign.yaml").read_text().replace("smr_diameter:", "smr_diametre:")
    (folder / "campaign.yaml").write_text(text)
    done = snakemake(base, "-n", campaign=folder, cores=1)
    assert done.returncode != 0
    out = output_of(done)
    assert (
        f"{folder.as_posix()}/campaign.yaml: unknown key 'smr_diametre' at top level "
        "(did you mean 'smr_diameter'?)" in out
    )
    assert f"{folder.as_posix()}/campaign.yaml: missing key 'smr_diameter' at top level" in out


def test_a_folder_name_that_cannot_name_the_results_says_what_to_write(base, tmp_path):
    # without name: in campaign.yaml the folder's name is the campaign's; a lab's often is not one
    folder = tmp_path / "Kalibrierung Müller 2026"
    shutil.copytree(FIXTURE, folder)
    lines = (folder / "campaign.yaml").read_text().splitlines(keepends=True)
    (folder / "campaign.yaml").write_text("".join(line for line in lines if not line.startswith("name:")))
    done = snakemake(base, "-n", campaign=folder, cores=1)
    assert done.returncode != 0
    assert (
        f"{folder.as_posix()}/campaign.yaml: its folder's name 'Kalibrierung Müller 2026' (campaign.yaml has no "
        "name:) must be a single folder name (ASCII letters, digits, '.', '_', '-'); it names results/<name>/ and "
        "reports/<name>/. Write name: Kalibrierung-Muller-2026 in campaign.yaml, for instance"
    ) in output_of(done)


def test_typo_in_workflow_config_is_an_error(work):
    done = snakemake(work, "-n", "--config", "min_arc=10", campaign=False)
    assert done.returncode != 0
    out = output_of(done)
    assert "Error validating config file" in out
    assert "Additional properties are not allowed ('min_arc' was unexpected)" in out


# --------------------------------------------------------------------------------------
# Campaigns are a wildcard
# --------------------------------------------------------------------------------------


def test_every_campaign_under_raw_is_processed(work):
    other = work / "raw" / "other"
    shutil.copytree(work / CAMPAIGN, other)
    (other / "campaign.yaml").write_text((other / "campaign.yaml").read_text().replace("name: fixture", "name: other"))
    jobs = planned(snakemake(work, "-n", campaign=False))
    campaigns = Counter(dict(wc).get("c") for rule, wc in jobs.elements())
    assert campaigns == Counter({"other": 38, None: 2})  # every stage of the new campaign, the index, `all`
    assert planned(snakemake(work, "-n")) == Counter()  # the one-folder form still sees only the fixture

    (other / "campaign.yaml").write_text((other / "campaign.yaml").read_text().replace("name: other", "name: fixture"))
    done = snakemake(work, "-n", campaign=False)
    assert done.returncode != 0
    assert "raw/fixture and raw/other are both named 'fixture'" in output_of(done)


def test_a_verdict_stands_only_on_a_run_of_the_current_program(work):
    """The fixture with its after-calibration run, then without its tool session: the calibrated
    model changes (groups 5 and 6 nominal), so the run validated another model: PENDING."""
    shutil.copytree(FIXTURE / "iso" / "calibrated", work / CAMPAIGN / "iso" / "calibrated")
    ok(snakemake(work))
    passed = artifact.read_table(results(work) / "verdict.parquet", "verdict").set_index("metric")
    assert passed.loc["verdict", "state"] == "PASS" and passed.loc["verdict", "rule"] == "guarded"
    shutil.rmtree(work / CAMPAIGN / "tool")
    text = ok(snakemake(work))
    v = artifact.read_table(results(work) / "verdict.parquet", "verdict").set_index("metric")
    assert v.loc["verdict", "state"] == "PENDING"
    assert v.loc["verdict", "reason"].startswith(
        "iso/calibrated/s01: measured with another program than the current iso_program_calibrated.csv"
    )
    assert f"{NAME}: PENDING" in text and "iso/calibrated/s01: measured with another program" in text
    report = (work / "reports" / NAME / "report.html").read_text(encoding="utf-8")
    assert 'class="verdict verdict-pending"' in report and "measured with another program" in report
    # the before-calibration run's export copied in place of the after-calibration one's: no
    # measurement of the calibrated robot, whatever program its log names
    shutil.copytree(FIXTURE / "tool", work / CAMPAIGN / "tool")
    iso = work / CAMPAIGN / "iso"
    shutil.copyfile(iso / "nominal" / "s01.tracker.csv", iso / "calibrated" / "s01.tracker.csv")
    text = ok(snakemake(work))
    v = artifact.read_table(results(work) / "verdict.parquet", "verdict").set_index("metric")
    assert v.loc["verdict", "state"] == "PENDING"
    assert v.loc["verdict", "reason"].startswith("iso/calibrated/s01 holds the shots of iso/nominal/s01, shot for shot")
    assert f"{NAME}: PENDING" in text
