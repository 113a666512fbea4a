"""A stage re-runs when the code it uses changes, and only then.

Every rule has the hash of the code its script uses as a param (calib.runtime.codehash, called by
``stage_code`` in workflow/rules/common.smk). On a copy of the finished fixture project, an
edit of one module plans the stages that use it, and what depends on their outputs, exactly.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from tests.support.workflow import NAME, clone, finished_fixture, job, planned, snakemake

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def base(shared_dir: Path) -> Path:
    """The fixture without iso/calibrated, run to the end (report and recording included)."""
    return finished_fixture(shared_dir)


@pytest.fixture
def work(base: Path, tmp_path: Path) -> Path:
    return clone(base, tmp_path / "project")


def edit(path: Path, before: str | None = None) -> None:
    """Add a comment (CSS, jinja2 or Python) above the line starting with ``before`` (None: at
    the end): the code's text changes, not what it does."""
    comment = {".css": "/* an edit */", ".j2": "{# an edit #}", ".py": "# an edit"}[path.suffix]
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    at = len(lines) if before is None else next(i for i, line in enumerate(lines) if line.startswith(before))
    path.write_text("".join([*lines[:at], comment + "\n", *lines[at:]]), encoding="utf-8")


def report_template(project: Path) -> Path:
    """The campaign report's page template (the fleet pages do not include it)."""
    return project / "calib" / "report" / "templates" / "report.html.j2"


def test_a_report_template_edit_plans_the_report_only(work):
    assert planned(snakemake(work, "-n")) == Counter()
    edit(report_template(work))
    assert planned(snakemake(work, "-n")) == Counter({job("report", c=NAME): 1, job("all"): 1})


def test_a_stylesheet_edit_plans_the_pages_that_inline_it(work):
    # report.css is inlined by the campaign report and by the fleet pages (the index here:
    # the fixture has no robot_serial, so no robot history)
    edit(work / "calib" / "report" / "templates" / "report.css")
    assert planned(snakemake(work, "-n")) == Counter({job("report", c=NAME): 1, job("index"): 1, job("all"): 1})


def test_a_recording_edit_plans_the_recording_only(work):
    edit(work / "calib" / "report" / "recording.py")
    assert planned(snakemake(work, "-n")) == Counter({job("rerun", c=NAME): 1, job("all"): 1})


def test_an_end_effector_edit_plans_its_stage_and_what_depends_on_it(work):
    # the fit of groups 5 and 6 (the stages before it use constants of the module, not the fit)
    edit(work / "calib" / "identify" / "endeffector.py", before="def identify_end_effector(")
    jobs = planned(snakemake(work, "-n"))
    # not ingest, world, axes, joints, offsets, assembly, lengths nor iso: they do not use it
    assert jobs == Counter(
        {
            job("endeffector", c=NAME): 1,
            job("uncertainty", c=NAME): 1,  # its inputs (the end-effector tables) are re-made
            job("validation", c=NAME): 1,  # the hold-out targets against the new model and U
            job("model", c=NAME): 1,  # its input (the end-effector parameters) is re-made
            job("iso_program", c=NAME): 1,
            job("report", c=NAME): 1,
            job("rerun", c=NAME): 1,
            job("all"): 1,
        }
    )
