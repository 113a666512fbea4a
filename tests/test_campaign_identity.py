"""results/<name>/ belongs to one campaign folder: another folder with the same name stops the run.

The first run of a campaign records its folder in results/<name>/campaign_folder.txt
(calib.store.paths.CAMPAIGN_RECORD). A run of another folder with the same ``name:`` (or of the
same folder after a move) stops before any job, naming both folders and the ways out; with
``--config replace_results=<name>`` it removes the old results, reports and logs instead and
makes them again. Each run here makes one ingest job at most (seconds), never the whole campaign.
"""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

import pytest

from calib.store.records import CAMPAIGN_RECORD, recorded_campaign
from tests.support.paths import FIXTURE
from tests.support.workflow import CAMPAIGN, NAME, clone, make_project, ok, output_of, planned, snakemake

pytestmark = pytest.mark.slow

#: one cheap job (the world/nests session every other ingest is registered to)
TARGET = f"results/{NAME}/ingest/world/nests.parquet"


def run(project: Path, *args: str, folder: Path | None = None, replace: str | None = None):
    """snakemake in ``project`` on campaign ``folder`` (an absolute path; default: raw/fixture's)."""
    config = [f"campaign={folder if folder is not None else (project / CAMPAIGN).resolve()}"]
    if replace is not None:
        config.append(f"replace_results={replace}")
    return snakemake(project, *args, "--config", *config, campaign=False)


def record(project: Path) -> Path:
    return project / "results" / NAME / CAMPAIGN_RECORD


def ways_out(new: str) -> str:
    return (
        ". Results of two folders must not mix. Either\n"
        f"  - give {new} its own name: set `name:` in {new}/campaign.yaml, or\n"
        f"  - replace the old results: run with --config replace_results={NAME}, which removes results/{NAME}/, "
        f"reports/{NAME}/ and logs/{NAME}/ and makes them again from {new}"
    )


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A project whose fixture campaign has run once (its world/nests session)."""
    project = make_project(tmp_path_factory.mktemp("identity") / "project")
    ok(run(project, "-n", TARGET))
    assert not (project / "results").exists()  # a dry run writes nothing, the record neither
    ok(run(project, TARGET))
    return project


@pytest.fixture
def project(first_run: Path, tmp_path: Path) -> Path:
    """A copy of :func:`first_run` of its own (the project is at another path: the record,
    relative to it, holds)."""
    return clone(first_run, tmp_path / "project")


@pytest.fixture
def other(tmp_path: Path) -> Path:
    """Another folder with the same name: the fixture without its tool session."""
    folder = shutil.copytree(FIXTURE, tmp_path / "elsewhere" / "fixture", ignore=shutil.ignore_patterns("calibrated"))
    shutil.rmtree(folder / "tool")
    return folder


def test_the_first_run_records_the_campaign_folder(project, tmp_path):
    # (a folder inside the project relative to it: a project copied whole keeps its record)
    assert record(project).read_text(encoding="utf-8") == f"{CAMPAIGN.as_posix()}\n"
    assert recorded_campaign(project / "results" / NAME) == CAMPAIGN.as_posix()
    before = record(project).stat().st_mtime_ns
    ok(run(project, TARGET))  # the same folder again: nothing to say, the record as it was
    assert record(project).stat().st_mtime_ns == before
    assert planned(run(project, "-n", TARGET)) == Counter()
    copy = shutil.copytree(project, tmp_path / "copy" / "project", symlinks=True)
    assert planned(run(copy, "-n", TARGET)) == Counter()


def test_a_folder_outside_the_project_is_recorded_by_its_absolute_path(tmp_path, other):
    project = make_project(tmp_path / "project")
    ok(run(project, TARGET, folder=other))
    assert record(project).read_text(encoding="utf-8") == f"{other.resolve().as_posix()}\n"


def test_another_folder_with_the_same_name_stops_before_any_job(project, other):
    old, new = CAMPAIGN.as_posix(), other.resolve().as_posix()
    made = sorted(p.relative_to(project) for p in (project / "results").rglob("*"))
    for args in (["-n"], []):
        done = run(project, *args, folder=other)
        assert done.returncode != 0
        message = f"results/{NAME}/ was made from the campaign folder {old}, and {new} is another folder named {NAME!r}"
        assert message + ways_out(new) in output_of(done)
        assert "rule ingest" not in output_of(done)
    assert sorted(p.relative_to(project) for p in (project / "results").rglob("*")) == made
    assert record(project).read_text(encoding="utf-8") == f"{old}\n"


def test_replace_results_removes_the_old_results_and_adopts_the_new_folder(project, other):
    old, new = CAMPAIGN.as_posix(), other.resolve().as_posix()
    nests = project / TARGET
    # a dry run says what a run would do and removes nothing
    done = run(project, "-n", TARGET, folder=other, replace=NAME)
    assert (
        f"replace_results={NAME}: a run would remove results/{NAME}/, logs/{NAME}/ (made from {old}) and make "
        "everything again; this dry run lists the jobs as the files are now"
    ) in ok(done)
    assert nests.is_file() and record(project).read_text(encoding="utf-8") == f"{old}\n"

    done = run(project, TARGET, folder=other, replace=NAME)
    assert (
        f"replace_results={NAME}: removed results/{NAME}/, logs/{NAME}/ (made from {old}); making them again from {new}"
    ) in ok(done)
    assert record(project).read_text(encoding="utf-8") == f"{new}\n"
    assert sorted(
        p.relative_to(project / "results" / NAME).as_posix() for p in nests.parents[2].rglob("*.parquet")
    ) == [
        "ingest/world/nests.parquet",
        "ingest/world/nests.station.parquet",
    ]
    # the folders agree now: the option does nothing more, and the old folder is the other one
    ok(run(project, TARGET, folder=other, replace=NAME))
    assert nests.is_file()
    done = run(project, "-n", TARGET)
    assert done.returncode != 0
    # (a folder below the working directory is named relative to it, as in every message)
    assert f"was made from the campaign folder {new}, and raw/fixture is another folder named {NAME!r}" in output_of(
        done
    )


def test_a_moved_folder_is_the_same_situation(project, tmp_path):
    old = (project / CAMPAIGN).resolve()
    moved = tmp_path / "moved" / "fixture"
    moved.parent.mkdir()
    shutil.move(old, moved)
    done = run(project, "-n", TARGET, folder=moved)
    assert done.returncode != 0
    new = moved.resolve().as_posix()
    message = (
        f"results/{NAME}/ was made from the campaign folder {CAMPAIGN.as_posix()}, which is not there any more, and "
        f"{new} is also named {NAME!r}: if it is that folder moved, this is the same situation (its results were "
        "made at the old place)"
    )
    assert message + ways_out(new) in output_of(done)


def test_a_link_to_the_recorded_folder_is_that_folder(project, tmp_path):
    link = tmp_path / "link"
    link.symlink_to(project / CAMPAIGN)
    recorded = record(project).read_text(encoding="utf-8")
    # (snakemake may plan the job again: its input files have other names through the link)
    assert "was made from" not in ok(run(project, TARGET, folder=link))
    assert record(project).read_text(encoding="utf-8") == recorded == f"{CAMPAIGN.as_posix()}\n"


def test_two_folders_under_raw_with_the_same_name_stop_before_any_job(tmp_path):
    project = make_project(tmp_path / "project")
    shutil.copytree(project / CAMPAIGN, project / "raw" / "other")
    done = snakemake(project, "-n", campaign=False)
    assert done.returncode != 0
    assert (
        f"campaigns raw/fixture and raw/other are both named {NAME!r}, and results/{NAME}/ can hold one of them: "
        "set a different `name:` in raw/fixture/campaign.yaml or raw/other/campaign.yaml"
    ) in output_of(done)
    assert not (project / "results").exists()
