"""``medrue compensate``: a targets file through the calibrated robot, with U (docs/CAMPAIGN.md,
"Programs"). The targets file's errors by hand; the program against the calibrated model it was
made from, its U against the budget, and the program run on the fixture's true robot."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calib import artifact
from calib.identify.tool_names import COV_NAMES
from calib.iso.compensate import PROGRAM_COLUMNS, CompensateError, read_targets
from calib.kinematics import smr_positions
from calib.model import load_model
from calib.simulate import make_scenario
from calib.simulate.__main__ import FIXTURE_SEED
from calib.simulate.robot import true_smr_positions
from calib.uncertainty import Budget, parameter_covariance, position_uncertainty
from tests.support.paths import FIXTURE_TRUTH
from tests.support.workflow import NAME, finished_fixture

# --------------------------------------------------------------------------- TARGETS.csv


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x,y,z\n1,2,3\n", "t.csv line 1: missing column(s) pose (expected pose, x, y, z and optionally gamma)"),
        (
            "pose,x,y,z,speed\n1,2,3,4,5\n",
            "t.csv line 1: unknown column(s) 'speed' (expected pose, x, y, z and optionally gamma)",
        ),
        ("pose,x,y,z\n1,2,abc,4\n", "t.csv line 2: column 'y': not a number: 'abc'"),
        ("pose,x,y,z\n1,2,3,4\n2,nan,3,4\n", "t.csv line 3: column 'x': not a finite number: 'nan'"),
        ("pose,x,y,z\n1.5,2,3,4\n", "t.csv line 2: column 'pose': not a whole number: '1.5'"),
        ("pose,x,y,z\n1,2,3,4\n# a comment\n1,5,6,7\n", "t.csv line 4: pose 1 again (first on line 2)"),
        ("pose,x,y,z\n1,2,3\n", "t.csv line 2: 3 fields, the header has 4"),
        ("pose,x,y,z\n", "t.csv: no target (a header row and no data)"),
        ("# only a comment\n", "t.csv: no header row (expected pose, x, y, z)"),
        (
            "pose;x;y;z\n1;2,5;3;4\n",
            "t.csv line 1: missing column(s) pose, x, y, z; unknown column(s) 'pose;x;y;z' (expected pose, x, y, z "
            "and optionally gamma; the fields are separated by ',' (and '.' is the decimal mark))",
        ),
    ],
)
def test_a_bad_targets_file_names_the_line(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "t.csv").write_text(text)
    with pytest.raises(CompensateError) as info:
        read_targets(tmp_path / "t.csv")
    assert str(info.value) == message


def test_a_spreadsheet_s_utf8_targets_with_a_byte_order_mark_and_crlf_are_read(tmp_path: Path) -> None:
    (tmp_path / "t.csv").write_bytes(b"\xef\xbb\xbfpose,x,y,z\r\n1,15,-3.7,106.6\r\n2,100,20,120\r\n")
    t = read_targets(tmp_path / "t.csv")
    assert t.pose.tolist() == [1, 2]
    np.testing.assert_array_equal(t.p_W, [[15.0, -3.7, 106.6], [100.0, 20.0, 120.0]])


def test_targets_keep_their_order_lines_and_gamma(tmp_path: Path) -> None:
    (tmp_path / "t.csv").write_text("# from the CAD\npose,x,y,z,gamma\n7,1.5,-2,3e2,170\n\n3,0,0,0,180.5\n")
    t = read_targets(tmp_path / "t.csv")
    assert t.pose.tolist() == [7, 3] and t.line.tolist() == [3, 5]
    np.testing.assert_array_equal(t.p_W, [[1.5, -2.0, 300.0], [0.0, 0.0, 0.0]])
    assert t.gamma.tolist() == [170.0, 180.5]


# --------------------------------------------------------------------------- the program


def _targets(results: Path, n: int, seed: int, scale: float) -> pd.DataFrame:
    """``n`` reachable targets uniform over ``scale`` × the ISO box (its centre and half-size from
    the budget table's provenance of the campaign: the fixture's campaign.yaml)."""
    from calib.campaign import load_config
    from calib.kinematics import UnreachableError, inverse

    iso = load_config(results.parents[1] / "raw" / NAME)["iso"]
    model = load_model(results / "model" / "calibrated.yaml")
    c, h = np.array(iso["centre"], float), np.array(iso["half_size"], float)
    rng = np.random.default_rng(seed)
    rows: list[np.ndarray] = []
    while len(rows) < n:
        p = c + rng.uniform(-1, 1, 3) * h * scale
        try:
            inverse(model, p, float(iso["gamma"]))
        except UnreachableError:
            continue
        rows.append(p)
    p_W = np.array(rows)
    return pd.DataFrame({"pose": np.arange(1, n + 1), "x": p_W[:, 0], "y": p_W[:, 1], "z": p_W[:, 2]})


def _medrue(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "calib.runtime.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def project(shared_dir: Path) -> Path:
    return finished_fixture(shared_dir)


@pytest.fixture(scope="module")
def made(project: Path, tmp_path_factory) -> tuple[pd.DataFrame, pd.DataFrame, list[str], subprocess.CompletedProcess]:
    """60 targets over twice the ISO box through ``medrue compensate``: (targets, program, the
    program's comment lines, the command's result)."""
    folder = tmp_path_factory.mktemp("compensate")
    targets = _targets(project / "results" / NAME, 60, 15, 2.0)
    targets.to_csv(folder / "targets.csv", index=False, float_format="%.4f")
    done = _medrue("compensate", str(project / "results" / NAME), "targets.csv", "-o", "program.csv", cwd=folder)
    text = (folder / "program.csv").read_text()
    comments = [line for line in text.splitlines() if line.startswith("#")]
    program = pd.read_csv(folder / "program.csv", comment="#")
    return pd.read_csv(folder / "targets.csv"), program, comments, done


@pytest.mark.slow
def test_the_program_file_is_the_spec_s(project: Path, made) -> None:
    targets, program, comments, done = made
    assert done.returncode == 0, done.stderr
    assert tuple(program.columns) == PROGRAM_COLUMNS and program["pose"].tolist() == targets["pose"].tolist()
    model_file = project / "results" / NAME / "model" / "calibrated.yaml"
    assert f"# calibrated model: {model_file.as_posix()} sha256 {artifact.file_sha256(model_file)}" in comments
    assert re.fullmatch(r"60 targets: U \d+\.\d – \d+\.\d µm \(median \d+\.\d µm\)", done.stdout.splitlines()[0])


@pytest.mark.slow
def test_the_commands_reach_the_targets_in_the_calibrated_model(project: Path, made) -> None:
    targets, program, _, _ = made
    model = load_model(project / "results" / NAME / "model" / "calibrated.yaml")
    np.testing.assert_allclose(program[["cmd_x", "cmd_y", "cmd_z"]], targets[["x", "y", "z"]], atol=1e-4)
    q = program[[f"q{j}" for j in range(1, 7)]].to_numpy(dtype=float)
    # q1 carries the backlash compensation: half the lost motion against the direction of the move
    s = np.sign(np.diff(np.concatenate([[float(model.home["q1"])], q[:, 0]])))
    q_ik = q.copy()
    q_ik[:, 0] -= 0.5 * model["b_q1"] * s
    p_W = smr_positions(model, q_ik, world=True)
    np.testing.assert_allclose(p_W, targets[["x", "y", "z"]], atol=2e-4)


@pytest.mark.slow
def test_u_is_the_budget_s_and_larger_outside_the_measured_volume(project: Path, made) -> None:
    targets, program, comments, _ = made
    results = project / "results" / NAME
    model = load_model(results / "model" / "calibrated.yaml")
    names, cov = parameter_covariance(artifact.read_table(results / "endeffector" / "parameters.parquet"), COV_NAMES)
    budget = Budget.from_table(artifact.read_table(results / "uncertainty" / "budget.parquet", "budget"), names, cov)
    q = program[[f"q{j}" for j in range(1, 7)]].to_numpy(dtype=float)
    s = np.sign(np.diff(np.concatenate([[float(model.home["q1"])], q[:, 0]])))
    q_ik = q.copy()
    q_ik[:, 0] -= 0.5 * model["b_q1"] * s
    U, extrapolated = position_uncertainty(budget, model, q_ik, targets[["x", "y", "z"]].to_numpy(), s)
    np.testing.assert_allclose(program["U"], U, atol=1e-4)
    # twice the ISO box: some targets lie outside the tool poses' box, and are named
    out = program["pose"][extrapolated].tolist()
    assert 0 < len(out) < len(program)
    assert comments[-1] == "# extrapolated (outside the volume the campaign measured; their U is larger): pose " + (
        ", ".join(map(str, out))
    )
    assert np.median(U[extrapolated]) > np.median(U[~extrapolated])


@pytest.mark.slow
def test_the_program_run_on_the_true_robot_lands_within_u(made) -> None:
    targets, program, _, _ = made
    truth = load_model(FIXTURE_TRUTH)
    scenario = make_scenario(truth, FIXTURE_SEED)
    q = program[[f"q{j}" for j in range(1, 7)]].to_numpy(dtype=float)
    p_true = true_smr_positions(scenario, q, np.random.default_rng(31), float(truth.home["q1"]))
    error = np.linalg.norm(p_true - targets[["x", "y", "z"]].to_numpy(), axis=1)
    within = error <= program["U"].to_numpy()
    # 95 % expected: at 60 targets, 52 or fewer happens with chance < 1 %
    missed = (np.round(1e3 * error[~within], 1), np.round(1e3 * program["U"][~within], 1))
    assert within.sum() >= 53, (within.sum(), missed)
    assert np.median(program["U"]) <= 2 * np.percentile(error, 95)


@pytest.mark.slow
def test_an_unreachable_target_writes_nothing(project: Path, tmp_path: Path) -> None:
    (tmp_path / "targets.csv").write_text("pose,x,y,z\n1,0,0,150\n2,0,0,5000\n")
    (tmp_path / "program.csv").write_text("an older program\n")
    done = _medrue("compensate", str(project / "results" / NAME), "targets.csv", "-o", "program.csv", cwd=tmp_path)
    assert done.returncode == 1 and done.stdout == ""
    assert re.fullmatch(
        r"medrue compensate: targets\.csv line 3: pose 2: target \[0\.0, 0\.0, 5000\.0\] mm \(Φ_W, gamma \d+°\) "
        r"cannot be reached by the calibrated robot: .+\n",
        done.stderr,
    ), done.stderr
    assert (tmp_path / "program.csv").read_text() == "an older program\n"


@pytest.mark.slow
def test_a_results_folder_without_a_budget_is_refused(project: Path, tmp_path: Path) -> None:
    (tmp_path / "targets.csv").write_text("pose,x,y,z\n1,0,0,150\n")
    done = _medrue("compensate", str(tmp_path), "targets.csv", "-o", "program.csv", cwd=tmp_path)
    assert done.returncode == 1 and not (tmp_path / "program.csv").exists()
    assert done.stderr == (
        f"medrue compensate: {tmp_path}: no model/calibrated.yaml (the calibrated model: run the calibration "
        "workflow on the campaign first)\n"
    )
