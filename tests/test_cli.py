"""The ``medrue`` command line (calib.runtime.cli) and the workflow locator (calib.workflow_files).

In-process (``calib.runtime.cli.main([...])`` with capsys), and the console script that scripts/env.sh
installs. No full workflow run here (tests/test_workflow.py runs the workflow): only the runs
that `medrue check` is compared with, which stop before any job or after one ingest job.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from calib import workflow_files
from calib.artifact import write_table
from calib.model import load_model
from calib.runtime import cli
from tests.support.corpus import BY_ID, make_case
from tests.support.workflow import make_project, snakemake

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "raw" / "fixture"
#: the console script scripts/env.sh installs (next to this python, or on PATH)
MEDRUE = shutil.which("medrue", path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]))


def _checksums(folder: Path) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def broken(tmp_path, monkeypatch):
    """A copy of the fixture with a non-number in a tracker file and an unknown key in campaign.yaml;
    the working directory is tmp_path, so the folder is named ``broken``."""
    folder = tmp_path / "broken"
    shutil.copytree(FIXTURE, folder)
    tracker = folder / "joints" / "m2_q4.tracker.csv"
    lines = tracker.read_text(encoding="utf-8").splitlines(keepends=True)
    row = next(i for i, line in enumerate(lines) if line.startswith("1,N1,"))
    fields = lines[row].split(",")
    fields[2] = "12.5abc"  # x
    lines[row] = ",".join(fields)
    tracker.write_text("".join(lines), encoding="utf-8")
    config = folder / "campaign.yaml"
    config.write_text(config.read_text(encoding="utf-8") + "colour: blue\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    return folder, row + 1


def test_check_lists_every_problem_and_writes_nothing(broken, capsys):
    folder, line = broken
    before = _checksums(folder)
    assert cli.main(["check", "broken"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert any(o.startswith("broken/campaign.yaml: ") and "colour" in o for o in out), out
    assert any(o.startswith(f"broken/joints/m2_q4.tracker.csv line {line}: ") and "12.5abc" in o for o in out), out
    assert all(o.startswith("broken/") for o in out), out
    assert "Traceback" not in "\n".join(out)
    assert _checksums(folder) == before
    assert sorted(p.name for p in folder.parent.iterdir()) == ["broken"]  # no results/, reports/, logs/


def test_check_clean_fixture(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["check", str(FIXTURE)]) == 0
    assert capsys.readouterr().out.strip() == f"{FIXTURE.as_posix()}: no problems found"
    assert list(tmp_path.iterdir()) == []


def test_check_not_a_campaign(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    assert cli.main(["check", "empty"]) == 1
    assert capsys.readouterr().out.startswith("empty: not a campaign folder")
    assert cli.main(["check", "missing"]) == 1
    assert capsys.readouterr().out.strip() == "missing: no such folder"
    # the likely mistakes: campaign.yaml given for its folder, a folder of campaigns given for one
    shutil.copytree(FIXTURE, tmp_path / "raw" / "a")
    assert cli.main(["check", "raw/a/campaign.yaml"]) == 1
    assert capsys.readouterr().out.strip() == (
        "raw/a/campaign.yaml: the campaign's campaign.yaml, not its folder: give the folder, 'raw/a'"
    )
    assert cli.main(["check", "raw"]) == 1
    assert capsys.readouterr().out.strip() == (
        "raw: not a campaign folder (no campaign.yaml), but it holds campaign folders: 'a'; give those (say raw/a)"
    )


def test_provenance_of_an_artifact(tmp_path, capsys):
    source = tmp_path / "in.csv"
    source.write_text("a\n1\n", encoding="utf-8")
    path = write_table(
        pd.DataFrame({"x": [1.0, 2.0]}),
        tmp_path / "t.parquet",
        stage="unit-test",
        inputs=[source],
        params={"k": 1},
        units={"x": "mm"},
    )
    assert cli.main(["provenance", str(path)]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["stage"] == "unit-test"
    assert len(record["inputs"]) == 1
    ((name, digest),) = record["inputs"].items()
    assert name.endswith("in.csv")
    assert digest == hashlib.sha256(source.read_bytes()).hexdigest()


def test_provenance_of_a_plain_file(tmp_path, capsys):
    plain = tmp_path / "plain.csv"
    plain.write_text("a,b\n1,2\n", encoding="utf-8")
    assert cli.main(["provenance", str(plain)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "not a calib artifact" in captured.err and "plain.csv" in captured.err
    assert cli.main(["provenance", str(tmp_path / "none.parquet")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_simulate_truth(tmp_path):
    out = tmp_path / "truth.yaml"
    assert cli.main(["simulate", "truth", "--seed", "3", "--out", str(out)]) == 0
    model = load_model(out)
    nominal = load_model(ROOT / "raw" / "nominal.yaml")
    assert set(model.values) == set(nominal.values)
    assert model.values != nominal.values  # a random robot, not the nominal one


def test_workflow_found_in_the_source_tree():
    assert workflow_files.workflow_root() == ROOT
    assert workflow_files.snakefile() == ROOT / "Snakefile"
    assert workflow_files.configfile() == ROOT / "config" / "config.yaml"
    assert workflow_files.workflow_profile() == ROOT / "profiles" / "default"
    setup_py = (ROOT / "setup.py").read_text(encoding="utf-8")
    for name in workflow_files.WORKFLOW_FILES:  # what the wheel's build step (setup.py) copies
        assert (ROOT / name).exists(), name
        assert f'"{name}"' in setup_py, name


def test_snakemake_command(tmp_path):
    cmd = cli.snakemake_command(tmp_path, "raw/x", "2", ["-n"])
    assert cmd[:3] == [sys.executable, "-m", "snakemake"]
    assert cmd[cmd.index("--snakefile") + 1] == str(ROOT / "Snakefile")
    assert cmd[cmd.index("--directory") + 1] == str(tmp_path)
    assert cmd[cmd.index("--workflow-profile") + 1] == str(ROOT / "profiles" / "default")
    assert cmd[cmd.index("--logger") + 1] == "medrue"
    assert cmd[cmd.index("--configfile") + 1] == str(ROOT / "config" / "config.yaml")  # none in tmp_path
    assert cmd[cmd.index("--config") + 1] == "campaign=raw/x"
    assert cmd[-1] == "-n"
    # a working directory with its own settings uses them
    assert "--configfile" not in cli.snakemake_command(ROOT, None, "all", [])


def test_run_splits_snakemake_args(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(cli, "_run_snakemake", lambda cmd, cwd: calls.append(cmd) or (3 if len(calls) == 2 else 0))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "a", "b", "c", "--cores", "2", "--", "-n", "--quiet"]) == 3
    assert len(calls) == 2  # stops at the first that fails
    assert [c[c.index("--config") + 1] for c in calls] == ["campaign=a", "campaign=b"]
    assert all(c[c.index("--cores") + 1] == "2" and c[-2:] == ["-n", "--quiet"] for c in calls)


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in ("run", "check", "simulate", "provenance"):
        assert command in out


def test_console_script(tmp_path):
    assert MEDRUE is not None, "no medrue command: scripts/env.sh installs it (pip install --no-deps -e .)"
    done = subprocess.run(
        [MEDRUE, "check", str(FIXTURE)], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"{FIXTURE.as_posix()}: no problems found\n"


# --------------------------------------------------------------------------------------
# medrue check says what a run says
# --------------------------------------------------------------------------------------

#: bad folders of the corpus (tests/support/corpus.py), one of each kind of problem
CHECK_CASES = [
    "yaml-unknown-key",  # a typo in campaign.yaml
    "layout-tracker-without-robot",  # a missing robot file
    "layout-unknown-folder",
    "csv-non-number",  # a non-number in a tracker file (found by the ingest job)
    "csv-wrong-delimiter",  # (ingest job too)
    "model-outside",  # a model path outside the folder
]


def problem_lines(text: str, folder: Path) -> list[str]:
    """The lines of ``text`` that give a problem of ``folder`` (``<folder>/<file>…: …`` or
    ``<folder>: …``), without surrounding blanks, each once, in order."""
    prefix = folder.as_posix()
    lines = (line.strip() for line in text.splitlines())
    return list(dict.fromkeys(line for line in lines if line.startswith((f"{prefix}/", f"{prefix}:"))))


@pytest.fixture(scope="module")
def check_project(tmp_path_factory) -> Path:
    """A project to run the workflow on the bad folders in (outputs land there)."""
    return make_project(tmp_path_factory.mktemp("check") / "project")


@pytest.mark.slow
@pytest.mark.parametrize("case_id", [*CHECK_CASES, "no-campaign-yaml"])
def test_check_prints_the_problems_a_run_prints(case_id, check_project, tmp_path, monkeypatch, capsys):
    if case_id == "no-campaign-yaml":
        folder = tmp_path / case_id
        folder.mkdir()
        (folder / "notes.txt").write_text("not a campaign\n", encoding="utf-8")
        target: list[str] = []
    else:
        case = BY_ID[case_id]
        folder = make_case(case, tmp_path / "cases")
        target = case.target  # the session's ingest job, or nothing beyond the DAG
    done = snakemake(check_project, *target, campaign=folder, cores=1, timeout=300)
    assert done.returncode != 0
    ran = problem_lines(done.stdout + done.stderr, folder)
    assert ran, done.stdout[-3000:] + done.stderr[-3000:]

    monkeypatch.chdir(check_project)  # the folder is outside it: both name it by its absolute path
    assert cli.main(["check", str(folder)]) == 1
    out = capsys.readouterr().out
    assert problem_lines(out, folder) == out.splitlines() == ran


# --------------------------------------------------------------------------------------
# the terminal of `medrue run`
# --------------------------------------------------------------------------------------

#: what Snakemake prints around a failed job that a user has no use for
INTERNALS = ('File "', "RuleException", "WorkflowError", "Error in rule", "message: None", "    input:", "jobid:")


@pytest.mark.slow
def test_a_failed_run_prints_the_message_not_snakemakes_internals(broken, tmp_path):
    folder, line = broken
    (folder / "campaign.yaml").write_text(
        (folder / "campaign.yaml").read_text(encoding="utf-8").replace("colour: blue\n", ""), encoding="utf-8"
    )
    workdir = tmp_path / "empty"
    workdir.mkdir()
    done = subprocess.run([MEDRUE, "run", str(folder)], cwd=workdir, capture_output=True, text=True, timeout=600)
    lines = (done.stdout + done.stderr).splitlines()
    text = "\n".join(lines)
    assert done.returncode == 1, text
    assert len(lines) <= 25, text
    assert f"error: {folder}/joints/m2_q4.tracker.csv line {line}: column 'x': not a number: '12.5abc'" in lines, text
    assert "failed: ingest  fixture  joints/m2_q4 (log: logs/fixture/ingest/joints/m2_q4.log)" in lines, text
    assert "fixture: FAILED at ingest (joints/m2_q4)"  # (campaign.yaml names it) in lines, text
    assert not [x for x in lines if any(i in x for i in INTERNALS)], text


@pytest.mark.slow
def test_a_run_with_nothing_to_do_repeats_the_verdict(shared_dir, tmp_path):
    from tests.support.workflow import CAMPAIGN, clone, finished_fixture

    project = clone(finished_fixture(shared_dir), tmp_path / "project")
    done = subprocess.run(
        [MEDRUE, "run", str((project / CAMPAIGN).resolve())], cwd=project, capture_output=True, text=True, timeout=600
    )
    lines = (done.stdout + done.stderr).splitlines()
    assert done.returncode == 0, lines
    assert "Nothing to be done (all requested files are present and up to date)." in lines, lines
    verdict = [x for x in lines if x.startswith("fixture: ")]
    assert len(verdict) == 1 and verdict[0].startswith("fixture: PENDING  max APA ")  # (no iso/calibrated), lines
    assert "  report     reports/fixture/report.html" in lines, lines


@pytest.mark.parametrize("command", [[], ["run"], ["check"], ["compensate"], ["plan"], ["provenance"]])
def test_every_command_s_help_reads_as_written(command: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    # argparse %-formats an argument's help, not a description: a '%%' there is printed as is
    from calib.runtime.cli import build_parser

    with pytest.raises(SystemExit) as done:
        build_parser().parse_args([*command, "--help"])
    text = capsys.readouterr().out
    assert done.value.code == 0 and "usage: medrue" in text
    assert "%%" not in text, text
